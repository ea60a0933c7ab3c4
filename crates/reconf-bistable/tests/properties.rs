//! Property tests of the forward and inverse solvers (fixed seeds via proptest's defaults).

#![allow(clippy::unwrap_used)] // test helpers: a failed unwrap is a failed test

use proptest::prelude::*;
use reconf_bistable::phase::{boundary_at, phase_grid};
use reconf_bistable::units::{deg_to_rad, mm_to_m};
use reconf_bistable::{BistableModule, Class, EnergyLandscape, Kind, SpringProfile, Tuning, feasible, inverse, solve};

fn module() -> BistableModule {
    BistableModule::default()
}

fn tuning() -> impl Strategy<Value = Tuning> {
    (-179.9f64..179.9, 8.0f64..40.0).prop_map(|(t, l)| Tuning::from_deg_mm(t, l))
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 200, ..ProptestConfig::default() })]

    #[test]
    fn slope_vanishes_at_every_stationary_point(t in tuning()) {
        let m = module();
        let eq = solve(&m, t).unwrap();
        let land = EnergyLandscape::new(m, t);
        prop_assert!(!eq.stationary().is_empty());
        for p in eq.stationary() {
            prop_assert!(land.slope(p.theta).abs() < 1e-12, "U' = {} at {}", land.slope(p.theta), p.theta);
            match p.kind {
                Kind::Minimum => prop_assert!(land.curvature(p.theta) >= 0.0),
                Kind::Maximum => prop_assert!(land.curvature(p.theta) <= 0.0),
                Kind::Inflection => {}
            }
        }
        // minima and maxima alternate
        for w in eq.stationary().windows(2) {
            prop_assert!(w[0].kind != w[1].kind);
        }
    }

    #[test]
    fn no_stationary_point_is_missed(t in tuning()) {
        // every sign change of U' on a fine grid lies next to a reported stationary point
        let m = module();
        let eq = solve(&m, t).unwrap();
        let land = EnergyLandscape::new(m, t);
        let n = 4000;
        let step = (m.bend_max - m.bend_min) / n as f64;
        let mut prev = land.slope(m.bend_min);
        for i in 1..=n {
            let th = m.bend_min + step * i as f64;
            let s = land.slope(th);
            if (prev < 0.0) != (s < 0.0) {
                prop_assert!(eq.stationary().iter().any(|p| (p.theta - th).abs() <= step * 1.0001), "missed root near {th}");
            }
            prev = s;
        }
    }

    #[test]
    fn classification_without_roots_agrees_with_the_full_solve(t in tuning()) {
        let m = module();
        let profile = SpringProfile::new(&m, t.l_c).unwrap();
        prop_assert_eq!(profile.classify(t.theta_in), profile.solve(t.theta_in).class);
    }

    #[test]
    fn symmetric_module_has_an_even_landscape(lc in 8.0f64..40.0, th in 0.0f64..2.7) {
        let m = module();
        let t = Tuning { theta_in: 0.0, l_c: mm_to_m(lc) };
        let land = EnergyLandscape::new(m, t);
        prop_assert!((land.energy(th) - land.energy(-th)).abs() <= 1e-15 * land.energy(th).max(1e-3));
        let eq = solve(&m, t).unwrap();
        let pts = eq.stationary();
        for (a, b) in pts.iter().zip(pts.iter().rev()) {
            prop_assert!((a.theta + b.theta).abs() < 1e-10);
        }
        if let (Some(l), Some(r)) = eq.barriers() {
            prop_assert!((l - r).abs() < 1e-12);
        }
    }

    #[test]
    fn inverse_of_forward_angles_returns_the_tuning(t in tuning()) {
        let m = module();
        let eq = solve(&m, t).unwrap();
        if let Some((l, r)) = eq.bistable_angles() {
            let sols = inverse::for_resting_angles(&m, l, r).unwrap();
            prop_assert!(sols.iter().any(|s| (s.tuning.theta_in - t.theta_in).abs() < 1e-8 && (s.tuning.l_c - t.l_c).abs() < 1e-9),
                "{:?} not among {:?}", t, sols.iter().map(|s| s.tuning).collect::<Vec<_>>());
            for s in &sols {
                let (l2, r2) = s.equilibria.bistable_angles().unwrap();
                prop_assert!((l2 - l).abs() < 1e-7 && (r2 - r).abs() < 1e-7);
            }
        }
    }

    #[test]
    fn single_angle_inverse_makes_that_angle_a_well(t in tuning()) {
        let m = module();
        let eq = solve(&m, t).unwrap();
        for theta in eq.resting_angles() {
            let sol = inverse::for_single_angle(&m, theta, t.l_c).unwrap();
            prop_assert!((sol.tuning.theta_in - t.theta_in).abs() < 1e-9);
        }
    }
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 12, ..ProptestConfig::default() })]

    #[test]
    fn inverse_of_forward_barriers_returns_the_barriers(t in tuning()) {
        let m = module();
        let eq = solve(&m, t).unwrap();
        if let (true, (Some(l), Some(r))) = (eq.class.is_bistable(), eq.barriers()) {
            prop_assume!(l > 1e-4 && r > 1e-4); // away from the boundary's degenerate corner
            let sols = inverse::for_barriers(&m, l, r).unwrap();
            prop_assert!(!sols.is_empty());
            for s in &sols {
                let (l2, r2) = s.equilibria.barriers();
                prop_assert!((l2.unwrap() - l).abs() < 1e-9 && (r2.unwrap() - r).abs() < 1e-9);
            }
        }
    }
}

#[test]
fn the_boundary_separates_bistable_from_monostable() {
    let m = module();
    for lc_mm in [8.0, 12.0, 20.0, 30.0, 36.0] {
        let p = boundary_at(&m, mm_to_m(lc_mm)).unwrap().unwrap();
        let inside = solve(&m, Tuning { theta_in: p.theta_in_abs * (1.0 - 1e-6), l_c: p.l_c }).unwrap();
        let outside = solve(&m, Tuning { theta_in: p.theta_in_abs * (1.0 + 1e-6), l_c: p.l_c }).unwrap();
        assert!(inside.class.is_bistable(), "{lc_mm}: {:?}", inside.class);
        assert_eq!(outside.class, Class::Monostable, "{lc_mm}");
        // the merged point: U' and U'' vanish together there
        let land = EnergyLandscape::new(m, Tuning { theta_in: p.theta_in_abs, l_c: p.l_c });
        assert!(land.slope(-p.theta_fold).abs() < 1e-12 && land.curvature(-p.theta_fold).abs() < 1e-9);
        let on = solve(&m, Tuning { theta_in: p.theta_in_abs, l_c: p.l_c }).unwrap();
        assert_eq!(on.class, Class::Degenerate);
    }
}

#[test]
fn sb_cells_lie_on_the_theta_in_zero_column_only() {
    let m = module();
    let grid = phase_grid(&m, 201, 161, |_| {}).unwrap();
    for j in 0..grid.l_c.len() {
        for i in 0..grid.theta_in.len() {
            let c = grid.class_at(i, j);
            if c == Class::SymmetricBistable {
                assert_eq!(i, 100);
            }
            // mirror symmetry of the diagram (SB <-> SB, AB <-> AB)
            assert_eq!(c, grid.class_at(200 - i, j), "cell {i},{j}");
        }
        let sb = grid.class_at(100, j) == Class::SymmetricBistable;
        assert_eq!(sb, grid.l_c[j] < reconf_bistable::phase::symmetric_threshold_lc(&m));
    }
}

#[test]
fn boundary_curves_4_and_5_have_one_zero_barrier() {
    let regions = feasible::feasible_regions(&module(), 20).unwrap();
    let c4 = &regions.curves[3];
    let c5 = &regions.curves[4];
    assert!(!c4.points.is_empty() && !c5.points.is_empty());
    assert!(c4.points.iter().all(|p| p.barrier_right.unwrap() < 1e-6 && p.barrier_left.unwrap() > 0.0));
    assert!(c5.points.iter().all(|p| p.barrier_left.unwrap() < 1e-6 && p.barrier_right.unwrap() > 0.0));
    // curve 6 is symmetric
    assert!(regions.curves[5].points.iter().all(|p| (p.theta_l.unwrap() + p.theta_r.unwrap()).abs() < 1e-9));
}

#[test]
fn infeasible_targets_say_why_and_give_the_nearest() {
    let m = module();
    match inverse::for_resting_angles(&m, deg_to_rad(10.0), deg_to_rad(20.0)) {
        Err(reconf_bistable::BistableError::Infeasible { reason, nearest }) => {
            assert!(reason.contains("outside the feasible region"), "{reason}");
            let n = nearest.unwrap();
            let eq = solve(&m, n.tuning).unwrap();
            assert!(eq.class.is_bistable());
        }
        other => panic!("{other:?}"),
    }
    assert!(matches!(
        inverse::for_barriers(&m, 0.5, 0.5),
        Err(reconf_bistable::BistableError::Infeasible { nearest: Some(_), .. })
    ));
}

#[test]
fn bad_input_is_an_error_not_a_panic() {
    let m = module();
    assert!(solve(&m, Tuning { theta_in: f64::NAN, l_c: 0.02 }).is_err());
    assert!(solve(&m, Tuning::from_deg_mm(0.0, 50.0)).is_err());
    assert!(solve(&m, Tuning::from_deg_mm(200.0, 20.0)).is_err());
    let mut bad = m;
    bad.k_s = -1.0;
    assert!(bad.validate().is_err());
    bad = m;
    bad.tuning_box.l_c_min = 0.05;
    assert!(bad.validate().is_err(), "inverted range");
    assert!(inverse::for_resting_angles(&m, 0.5, -0.5).is_err());
    assert!(inverse::for_barriers(&m, -1.0, 0.01).is_err());
    assert!(reconf_bistable::ModuleSpec::from_toml("k_b_mj = \"x\"").is_err());
    assert!(reconf_bistable::ModuleSpec::from_toml("unknown_key = 1").is_err());
    let mut spec = reconf_bistable::ModuleSpec::default();
    assert!(spec.set("l_e_mm=abc").is_err());
    assert!(spec.set("nope=1").is_err());
    spec.set("lc_min_mm=45").unwrap();
    assert!(spec.build().is_err());
}

#[test]
fn module_files_use_unit_named_keys() {
    let spec = reconf_bistable::ModuleSpec::from_toml(
        "preset = \"thesis-round\"\nl_e_mm = 21.5\nn_beams = 3\nbend_max_deg = 150\n",
    )
    .unwrap();
    let m = spec.build().unwrap();
    assert!((m.l_e - 0.0215).abs() < 1e-15 && m.n_beams == 3 && (m.bend_max - deg_to_rad(150.0)).abs() < 1e-15);
    assert!((m.l_in - 0.032).abs() < 1e-15);
}
