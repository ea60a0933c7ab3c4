//! Symmetry, energy, KKT, slack and bad-input tests, plus property tests.
#![allow(clippy::needless_range_loop)]

use proptest::prelude::*;
use reconf_origami::central::{CentralTendonSolver, FinalShapeTable, SvjStates};
use reconf_origami::geometry::mirror_diagonal_index;
use reconf_origami::{
    Chirality, Method, ModuleGeometry, ModuleGeometrySpec, OrigamiError, SolvePath, ThreeTendonSolver, TopFrame,
};

use reconf_units::M_PER_MM;
const K: f64 = 1.0; // N·m/rad

#[test]
fn cw_and_ccw_modules_mirror() {
    let ccw = ModuleGeometry::table21(Chirality::Ccw);
    let cw = ModuleGeometry::table21(Chirality::Cw);
    for index in 1..8 {
        let soft = SvjStates::from_index(index);
        let mut mirrored = [false; 3];
        for i in 0..3 {
            mirrored[mirror_diagonal_index(i)] = soft.0[i];
        }
        let mut a = CentralTendonSolver::try_new(vec![ccw.clone()], vec![soft], K).expect("solver");
        let mut b = CentralTendonSolver::try_new(vec![cw.clone()], vec![SvjStates(mirrored)], K).expect("solver");
        let sa = a.solve(3.0 * M_PER_MM, None).expect("ccw");
        let sb = b.solve(3.0 * M_PER_MM, None).expect("cw");
        let (ea, eb) = (sa.modules[0].euler_xyz, sb.modules[0].euler_xyz);
        let (da, db) = (sa.modules[0].d, sb.modules[0].d);
        assert!(
            (ea[0] + eb[0]).abs() < 1e-6 && (ea[1] - eb[1]).abs() < 1e-6 && (ea[2] + eb[2]).abs() < 1e-6,
            "{index}: {ea:?} {eb:?}"
        );
        assert!((da[0] - db[0]).abs() < 1e-9 && (da[1] + db[1]).abs() < 1e-9 && (da[2] - db[2]).abs() < 1e-9);
        assert!((sa.energy - sb.energy).abs() <= 1e-9 * sa.energy.max(1e-12));
    }
    // The mirrored CCW geometry is the CW preset.
    let m = ccw.try_mirrored().expect("mirror");
    assert_eq!(m.chirality(), Chirality::Cw);
    for i in 0..3 {
        assert!((m.diagonal_rest_lengths()[i] - cw.diagonal_rest_lengths()[i]).abs() < 1e-15);
    }
}

#[test]
fn cw_plus_ccw_pair_collapses_without_net_rotation() {
    let pair = vec![ModuleGeometry::table21(Chirality::Cw), ModuleGeometry::table21(Chirality::Ccw)];
    // Final shapes (Fig. 2.6): both modules collapsed.
    let table = FinalShapeTable::try_new(&pair, K).expect("table");
    assert_eq!(table.len(), 64);
    let both = table.iter().find(|s| s.states[0] == 7 && s.states[1] == 7).expect("shape");
    assert!((both.pose.rotation - nalgebra::Matrix3::identity()).abs().max() < 1e-6, "{:?}", both.pose.rotation);
    assert!(
        both.pose.translation.x.abs() < 1e-8 && both.pose.translation.y.abs() < 1e-8,
        "{:?}",
        both.pose.translation
    );
    let single = table.iter().find(|s| s.states[0] == 7 && s.states[1] == 0).expect("shape");
    assert!(single.pose.euler_xyz()[2].abs() > 1.5, "one collapsed module does rotate");
    // Along the way: the same pull on each module of the pair cancels the rotation too.
    for d in [4.0, 12.0] {
        let mut rot = nalgebra::Matrix3::<f64>::identity();
        for g in &pair {
            let mut s = CentralTendonSolver::try_new(vec![g.clone()], vec![SvjStates([true; 3])], K).expect("solver");
            rot *= s.solve(d * M_PER_MM, None).expect("solve").end_pose().rotation;
        }
        assert!((rot - nalgebra::Matrix3::identity()).abs().max() < 1e-6, "{rot:?}");
    }
}

#[test]
fn energy_is_zero_at_rest_and_never_negative() {
    let g = ModuleGeometry::table21(Chirality::Ccw);
    let rest = g.rest_shape();
    assert_eq!(reconf_origami::energy::module_energy(&g, &[K; 3], &rest), 0.0);
    let mut solver = CentralTendonSolver::try_new(vec![g], vec![SvjStates([true, true, false])], K).expect("solver");
    let traj = solver.sweep(1.0 * M_PER_MM, Some(10.0 * M_PER_MM)).expect("sweep");
    let mut last = 0.0;
    for p in &traj.points {
        assert!(p.energy >= 0.0);
        assert!(p.energy >= last - 1e-15, "energy grows with the pull");
        last = p.energy;
        assert!(p.convergence.kkt_residual < 1e-7);
    }
}

fn chain(n: usize, tube: f64) -> Vec<ModuleGeometry> {
    reconf_origami::geometry::alternating_stack(n, tube).expect("geometry")
}

#[test]
fn slack_tendons_leave_the_rest_shape() {
    let mut solver = ThreeTendonSolver::try_new(chain(3, 0.05)).expect("solver");
    let s = vec![K; 9];
    let sol = solver.solve(&s, [0.0, -2.0 * M_PER_MM, -0.5 * M_PER_MM], None, Method::Auto).expect("solve");
    assert_eq!(sol.slack, [true; 3]);
    assert!(sol.energy.abs() < 1e-15);
    let rest = ModuleGeometry::table21(Chirality::Cw).diagonal_rest_lengths()[0];
    assert!(sol.diagonals.iter().all(|b| (b - rest).abs() < 1e-12));
    // One tendon pulled: the other two stay slack, pulled one carries tension.
    let sol = solver.solve(&s, [5.0 * M_PER_MM, 0.0, 0.0], None, Method::Auto).expect("solve");
    assert!(!sol.slack[0] && sol.tensions[0] > 0.0);
    assert!(sol.slack[1] && sol.slack[2], "{:?}", sol.tensions);
    let used: f64 = (0..3).map(|m| sol.diagonals[3 * m]).sum();
    assert!((3.0 * rest - used - 5.0 * M_PER_MM).abs() < 1e-9);
}

#[test]
fn sqp_matches_the_exact_separable_solution_without_tubes() {
    for n in [1, 2, 5, 8] {
        let mut solver = ThreeTendonSolver::try_new(chain(n, 0.0)).expect("solver");
        let s: Vec<f64> = (0..3 * n).map(|i| K * (0.4 + 0.37 * (i % 5) as f64)).collect();
        let d = [6.0 * M_PER_MM, 1.5 * M_PER_MM, -M_PER_MM];
        let exact = solver.solve(&s, d, None, Method::Separable).expect("separable");
        let sqp = solver.solve(&s, d, None, Method::Sqp).expect("sqp");
        for (a, b) in exact.diagonals.iter().zip(&sqp.diagonals) {
            assert!((a - b).abs() < 1e-7 * M_PER_MM.max(*a), "n={n}: {a} vs {b}");
        }
        assert!((exact.energy - sqp.energy).abs() <= 1e-7 * exact.energy);
        assert_eq!(exact.slack, sqp.slack);
        for t in 0..3 {
            assert!(
                (exact.tensions[t] - sqp.tensions[t]).abs() <= 1e-5 * exact.tensions[t] + 1e-9,
                "{:?} {:?}",
                exact.tensions,
                sqp.tensions
            );
        }
        // Equal marginal energy on every moving diagonal of the pulled side.
        let rest = solver.modules()[0].diagonal_rest_lengths()[0];
        for m in 0..n {
            let b = exact.diagonals[3 * m];
            if b < rest * (1.0 - 1e-9) {
                let x = b / rest;
                let marginal = -2.0 * s[3 * m] * reconf_origami::energy::acos_squared(x).1 / rest;
                assert!((marginal - exact.tensions[0]).abs() < 1e-9 * exact.tensions[0]);
            }
        }
        assert!(sqp.convergence.kkt_residual < 1e-7 && exact.convergence.kkt_residual < 1e-9);
    }
}

/// Independent check of the KKT conditions of a three-tendon solution with tube stiffness:
/// the total energy (Eq. 4.12, evaluated from scratch by forward kinematics) has the
/// derivative `-tension` along every moving diagonal, and no straight diagonal could lower it
/// by bending against its tendon's tension.
#[test]
fn sqp_solution_satisfies_kkt_by_finite_differences() {
    for (method, path) in [(Method::Sqp, SolvePath::Sqp), (Method::Newton, SolvePath::Newton)] {
        for d in [[9.0 * M_PER_MM, 4.0 * M_PER_MM, 1.0 * M_PER_MM], [14.0 * M_PER_MM, 11.0 * M_PER_MM, 3.0 * M_PER_MM]]
        {
            check_kkt_by_finite_differences(method, path, d);
        }
    }
}

fn check_kkt_by_finite_differences(method: Method, path: SolvePath, d: [f64; 3]) {
    let modules = chain(3, 0.2);
    let mut solver = ThreeTendonSolver::try_new(modules.clone()).expect("solver");
    let s: Vec<f64> = (0..9).map(|i| K * (0.5 + 0.21 * i as f64)).collect();
    let sol = solver.solve(&s, d, None, method).expect("solve");
    assert_eq!(sol.convergence.path, path);
    let total_energy = |b: &[f64]| -> f64 {
        (0..3)
            .map(|m| {
                let bm = [b[3 * m], b[3 * m + 1], b[3 * m + 2]];
                let shape = modules[m].try_shape(&bm, &sol.shapes()[m]).expect("fk");
                let k = [s[3 * m], s[3 * m + 1], s[3 * m + 2]];
                reconf_origami::energy::module_energy(&modules[m], &k, &shape)
            })
            .sum()
    };
    let rest = modules[0].diagonal_rest_lengths()[0];
    let h = 1e-6 * M_PER_MM;
    let mut moving = 0;
    for (v, b) in sol.diagonals.iter().enumerate() {
        let side = v % 3;
        let derivative = if *b < rest * (1.0 - 1e-6) {
            moving += 1;
            let mut plus = sol.diagonals.clone();
            let mut minus = sol.diagonals.clone();
            plus[v] += h;
            minus[v] -= h;
            (total_energy(&plus) - total_energy(&minus)) / (2.0 * h)
        } else {
            // Straight: only shortening is possible; it must not pay less than the tension.
            let mut minus = sol.diagonals.clone();
            minus[v] -= h;
            let slope = (total_energy(&sol.diagonals) - total_energy(&minus)) / h;
            assert!(
                slope <= -sol.tensions[side] + 1e-4 * sol.tensions[side].max(1e-3),
                "{v}: {slope} vs {:?}",
                sol.tensions
            );
            continue;
        };
        let scale = sol.tensions[side].max(4.0 * s[v] / rest);
        assert!(
            (derivative + sol.tensions[side]).abs() < 1e-4 * scale,
            "{v}: dE/db = {derivative}, tension {:?}",
            sol.tensions
        );
    }
    assert!(moving >= 3, "the test needs moving diagonals");
    assert!(sol.convergence.kkt_residual < 1e-7);
}

#[test]
fn bad_input_is_an_error_not_a_panic() {
    let mut solver = ThreeTendonSolver::try_new(chain(2, 0.05)).expect("solver");
    let good = vec![K; 6];
    let mut neg = good.clone();
    neg[2] = -1.0;
    assert!(matches!(solver.solve(&neg, [0.0; 3], None, Method::Auto), Err(OrigamiError::InvalidInput { .. })));
    let mut zero = good.clone();
    zero[0] = 0.0;
    assert!(matches!(solver.solve(&zero, [0.0; 3], None, Method::Auto), Err(OrigamiError::InvalidInput { .. })));
    assert!(matches!(
        solver.solve(&good, [f64::NAN, 0.0, 0.0], None, Method::Auto),
        Err(OrigamiError::InvalidInput { .. })
    ));
    assert!(matches!(solver.solve(&good[..5], [0.0; 3], None, Method::Auto), Err(OrigamiError::WrongLength { .. })));
    assert!(matches!(
        solver.solve(&good, [0.0, 200.0 * M_PER_MM, 0.0], None, Method::Auto),
        Err(OrigamiError::BeyondReach { tendon: 1, .. })
    ));
    // Impossible geometry.
    let mut spec = ModuleGeometrySpec::table21(Chirality::Ccw, TopFrame::default());
    spec.bottom_joints = [[0.0, 0.0, 0.0], [0.01, 0.0, 0.0], [0.02, 0.0, 0.0]];
    assert!(matches!(ModuleGeometry::try_new(&spec), Err(OrigamiError::ImpossibleGeometry(_))));
    let mut spec = ModuleGeometrySpec::table21(Chirality::Ccw, TopFrame::default());
    spec.rest_translation = [0.0, 0.0, -0.01];
    assert!(ModuleGeometry::try_new(&spec).is_err());
    spec.rest_translation = [0.0, 0.0, f64::NAN];
    assert!(matches!(ModuleGeometry::try_new(&spec), Err(OrigamiError::InvalidInput { .. })));
    let mut spec = ModuleGeometrySpec::table21(Chirality::Ccw, TopFrame::default());
    spec.plate_circumradius = 0.0;
    assert!(ModuleGeometry::try_new(&spec).is_err());
    // Central tendon: stiffness <= 0, pull beyond reach, rigid module pulled.
    let g = ModuleGeometry::table21(Chirality::Ccw);
    assert!(CentralTendonSolver::try_new(vec![g.clone()], vec![SvjStates([true; 3])], 0.0).is_err());
    let mut c = CentralTendonSolver::try_new(vec![g.clone()], vec![SvjStates([true; 3])], K).expect("solver");
    assert!(matches!(c.solve(50.0 * M_PER_MM, None), Err(OrigamiError::BeyondReach { .. })));
    let mut rigid = CentralTendonSolver::try_new(vec![g.clone()], vec![SvjStates([false; 3])], K).expect("solver");
    assert!(matches!(rigid.solve(1.0 * M_PER_MM, None), Err(OrigamiError::BeyondReach { .. })));
    // Forward kinematics outside the closure range.
    assert!(matches!(
        g.try_shape(&[0.1 * M_PER_MM, 52.0 * M_PER_MM, 52.0 * M_PER_MM], &g.rest_shape()),
        Err(OrigamiError::NoPose { .. })
    ));
    assert!(g.try_shape(&[f64::NAN, 52.0 * M_PER_MM, 52.0 * M_PER_MM], &g.rest_shape()).is_err());
}

#[test]
fn forward_kinematics_round_trips_and_keeps_link_lengths() {
    let g = ModuleGeometry::table21(Chirality::Cw);
    let shape = g.try_shape(&[45.0 * M_PER_MM, 50.0 * M_PER_MM, 40.0 * M_PER_MM], &g.rest_shape()).expect("fk");
    for i in 0..3 {
        let q = shape.pose.transform_point(&g.top_joints()[i]);
        assert!((q - shape.top_joints[i]).norm() < 1e-12);
        assert!(((q - g.bottom_joints()[i]).norm() - g.vertical_lengths()[i]).abs() < 1e-12);
        let (pb, qt) = g.diagonal_ends(i);
        let b = (shape.top_joints[qt] - g.bottom_joints()[pb]).norm();
        assert!((b - shape.diagonals[i]).abs() < 1e-12);
    }
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 12, ..ProptestConfig::default() })]

    #[test]
    fn three_tendon_solutions_satisfy_the_kkt_conditions(
        s in proptest::collection::vec(0.4f64..2.5, 6),
        d in proptest::collection::vec(-3.0f64..12.0, 3),
        tube in prop_oneof![Just(0.0), Just(0.05)],
    ) {
        let mut solver = ThreeTendonSolver::try_new(chain(2, tube)).expect("solver");
        let stiffness: Vec<f64> = s.iter().map(|v| v * K).collect();
        let d = [d[0] * M_PER_MM, d[1] * M_PER_MM, d[2] * M_PER_MM];
        let sol = solver.solve(&stiffness, d, None, Method::Auto).expect("solve");
        let expected = if tube > 0.0 { SolvePath::Newton } else { SolvePath::Separable };
        prop_assert_eq!(sol.convergence.path, expected);
        prop_assert!(sol.energy >= 0.0);
        prop_assert!(sol.convergence.kkt_residual < 1e-7);
        let rest = solver.modules()[0].diagonal_rest_lengths()[0];
        for side in 0..3 {
            let used: f64 = (0..2).map(|m| sol.diagonals[3 * m + side]).sum();
            // Eq. 4.11 holds; a taut tendon meets it with equality.
            prop_assert!(used <= 2.0 * rest - d[side] + 1e-9 * rest);
            if !sol.slack[side] {
                prop_assert!((used - (2.0 * rest - d[side])).abs() < 1e-8 * rest);
            }
            if d[side] > 1e-6 {
                prop_assert!(!sol.slack[side]);
            }
            prop_assert!(sol.tensions[side] >= -1e-9);
        }
        for b in &sol.diagonals {
            prop_assert!(*b <= rest * (1.0 + 1e-12) && *b > 0.0);
        }
        // The fast path agrees with the clarabel SQP.
        if tube > 0.0 {
            let sqp = solver.solve(&stiffness, d, None, Method::Sqp).expect("sqp");
            prop_assert_eq!(sqp.convergence.path, SolvePath::Sqp);
            for (a, b) in sol.diagonals.iter().zip(&sqp.diagonals) {
                prop_assert!((a - b).abs() < 1e-6 * rest, "{} vs {}", a, b);
            }
            prop_assert!((sol.energy - sqp.energy).abs() <= 1e-7 * sqp.energy.max(1e-12));
            prop_assert_eq!(sol.slack, sqp.slack);
        }
        // Warm start from the solution reproduces it.
        let again = solver.solve(&stiffness, d, Some(sol.shapes()), Method::Auto).expect("warm");
        for (a, b) in sol.diagonals.iter().zip(&again.diagonals) {
            prop_assert!((a - b).abs() < 1e-8 * rest);
        }
    }
}

/// A facet folded shut (a diagonal at its lower bound): the fast path either certifies its
/// own solution or hands the problem to the clarabel SQP (today the folded facet's kinematics
/// is too close to singular for it), and says so; either way the result is the SQP's.
#[test]
fn fast_path_at_a_folded_facet_agrees_with_the_sqp() {
    let mut solver = ThreeTendonSolver::try_new(chain(2, 0.05)).expect("solver");
    let s = vec![0.2 * K, K, K, 20.0 * K, K, K];
    let reach = solver.reach();
    let d = [0.55 * reach[0], 2.0 * M_PER_MM, 0.0];
    let fast = solver.solve(&s, d, None, Method::Auto).expect("auto");
    match fast.convergence.path {
        SolvePath::Newton => assert_eq!(fast.method, Method::Newton),
        SolvePath::SqpAfterNewton => assert_eq!(fast.method, Method::Sqp),
        other => panic!("unexpected path {other:?}"),
    }
    assert!(fast.convergence.kkt_residual < 1e-7);
    let sqp = solver.solve(&s, d, None, Method::Sqp).expect("sqp");
    assert_eq!(sqp.convergence.path, SolvePath::Sqp);
    let rest = solver.modules()[0].diagonal_rest_lengths()[0];
    assert!(fast.diagonals[0] < 0.05 * rest, "the soft diagonal folds: {:?}", fast.diagonals);
    for (a, b) in fast.diagonals.iter().zip(&sqp.diagonals) {
        assert!((a - b).abs() < 1e-6 * rest, "{a} vs {b}");
    }
    assert!((fast.energy - sqp.energy).abs() <= 1e-7 * sqp.energy);
}
