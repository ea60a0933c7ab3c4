//! Quasi-static agreement with the minimum-energy model: with gravity off, a settled
//! simulation is an equilibrium of the same energy (Eq. 2.10) under the same tendon
//! lengths, so it must match `ThreeTendonSolver` (the `solve-shape --tendons three` model).
//!
//! Tolerance: 0.1 mm on the end effector and 0.1 % on the energy (the aim). What is
//! left is the settling threshold (plates slower than 0.01 mm/s, taut tendons within
//! 0.1 um of their commands); the worst case seen is printed (`--nocapture`).

use reconf_origami::geometry::alternating_stack;
use reconf_origami::{Method, ThreeTendonSolver};
use reconf_sim::{Sim, SimConfig};

mod common;
use common::{Rng, settle_at};

#[test]
fn settled_shapes_match_the_minimum_energy_model() {
    let mut rng = Rng(0x5EED_0042);
    let mut worst_mm: f64 = 0.0;
    let mut worst_energy: f64 = 0.0;
    let mut cases = 0;
    for &n in &[1usize, 2, 4, 5] {
        for tube in [0.0, 0.05] {
            let modules = alternating_stack(n, tube).expect("stack");
            let mut config = SimConfig::new(modules.clone());
            config.gravity = false;
            let mut sim = Sim::new(config).expect("sim");
            let mut solver = ThreeTendonSolver::try_new(modules).expect("solver");
            for _ in 0..2 {
                let s: Vec<f64> = (0..3 * n).map(|_| 0.4 + 2.1 * rng.uniform()).collect();
                // Moderate pulls (up to 3 mm per module on the first tendon), clear of contact.
                let d =
                    [3e-3 * n as f64 * rng.uniform(), 2e-3 * n as f64 * rng.uniform(), 1e-3 * n as f64 * rng.uniform()]
                        .map(|x| (x * 1e4).round() / 1e4);
                sim.reset(&s).expect("reset");
                assert!(settle_at(&mut sim, d), "n {n} tube {tube} S {s:?} D {d:?}: did not settle");
                let sol = solver.solve(&s, d, None, Method::Auto).expect("solve");
                let st = sim.state();
                let ee = st.end_effector_m;
                let err_mm = ((ee.x - sol.end_effector[0]).powi(2)
                    + (ee.y - sol.end_effector[1]).powi(2)
                    + (ee.z - sol.end_effector[2]).powi(2))
                .sqrt()
                    * 1e3;
                let err_energy = (st.energy_j - sol.energy).abs() / sol.energy.max(1e-9);
                println!("n {n} tube {tube} D {d:?}: {err_mm:.2e} mm, energy {err_energy:.2e}");
                assert!(err_mm < 0.1, "n {n} tube {tube} S {s:?} D {d:?}: end effector off by {err_mm} mm");
                assert!(err_energy < 1e-3, "n {n} tube {tube} S {s:?} D {d:?}: energy off by {err_energy}");
                for i in 0..3 {
                    if !sol.slack[i] {
                        let dt = (st.tensions_n[i] - sol.tensions[i]).abs();
                        assert!(
                            dt < 0.01 * sol.tensions[i].max(1.0),
                            "tension {i}: {} vs {}",
                            st.tensions_n[i],
                            sol.tensions[i]
                        );
                    }
                }
                worst_mm = worst_mm.max(err_mm);
                worst_energy = worst_energy.max(err_energy);
                cases += 1;
            }
        }
    }
    println!("{cases} cases: worst end effector {worst_mm:.2e} mm, worst energy {worst_energy:.2e}");
}

/// The central tendon with binary SVJs (chapter 2): a settled state matches
/// `CentralTendonSolver` for the same soft/rigid pattern and displacement.
#[test]
fn central_tendon_with_binary_svjs_matches_the_chapter_2_model() {
    use reconf_origami::central::{CentralTendonSolver, SvjStates};
    use reconf_sim::Routing;
    // Soft SVJs of 0.1 N·m/rad: with 1 N·m/rad the central tendon needs over 700 N for
    // a millimetre (its lever on the diagonals is small near rest). Pulls short of plate
    // contact: the simulation's plates are full triangles, the chapter 2 model's contact is
    // the point-joint one (a slant stops near D = 3.5 mm here, at 4 mm there).
    let k = 0.1;
    for (soft, d) in [([true, false, false], 2e-3), ([true, true, false], 2e-3), ([true, true, true], 1.5e-3)] {
        let modules = alternating_stack(1, 0.05).expect("stack");
        let mut config = SimConfig::new(modules.clone());
        config.gravity = false;
        config.routing = Routing::Central;
        let mut sim = Sim::new(config).expect("sim");
        sim.reset(&[k; 3]).expect("reset");
        for (i, s) in soft.iter().enumerate() {
            sim.set_rigid(0, i, !s).expect("svj");
        }
        assert!(settle_at(&mut sim, [d, 0.0, 0.0]), "{soft:?}: did not settle");
        let mut solver =
            CentralTendonSolver::try_with_stiffness(modules, vec![SvjStates(soft)], vec![[k; 3]]).expect("solver");
        let sol = solver.solve(d, None).expect("solve");
        let want = sol.modules[0].top_in_base.translation;
        let got = sim.state().end_effector_m;
        let err_mm = (got - want).norm() * 1e3;
        println!("central {soft:?} D {d}: {err_mm:.2e} mm, tension {} vs {}", sim.state().tensions_n[0], sol.tension);
        assert!(err_mm < 0.1, "{soft:?}: end effector {got:?} vs {want:?}");
        assert!((sim.state().energy_j - sol.energy).abs() < 1e-3 * sol.energy);
        assert!((sim.state().tensions_n[0] - sol.tension).abs() < 0.01 * sol.tension);
    }
}
