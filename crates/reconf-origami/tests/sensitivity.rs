//! Sensitivities of the equilibrium against finite differences of re-solved equilibria, on
//! random (S, D) for N in {1, 2, 5}, with and without tube stiffness, with all tendons taut and
//! with one slack. Tolerance 5e-4 of the column's largest entry (the re-solves' own accuracy
//! over the difference step; the worst seen is about 1e-4).

use reconf_origami::geometry::alternating_stack;
use reconf_origami::{Method, ThreeTendonSolver};

mod common;
use common::Rng;

#[test]
fn sensitivities_match_finite_differences() {
    let mut rng = Rng(7);
    let mut checked = 0;
    let mut worst: f64 = 0.0;
    for n in [1usize, 2, 5] {
        for tube in [0.0, 0.05] {
            let mut solver = ThreeTendonSolver::try_new(alternating_stack(n, tube).expect("stack")).expect("solver");
            let reach = solver.reach();
            for pattern in [[true, true, true], [true, true, false]] {
                for _ in 0..3 {
                    let s: Vec<f64> = (0..3 * n).map(|_| rng.uniform(0.4, 2.5)).collect();
                    let d = [0, 1, 2].map(|i| if pattern[i] { rng.uniform(0.05, 0.6) * reach[i] } else { 0.0 });
                    let sol = solver.solve(&s, d, None, Method::Auto).expect("solve");
                    let sens = match solver.sensitivity(&s, &sol) {
                        Ok(x) => x,
                        // A random point at a plate contact is skipped (not handled there).
                        Err(reconf_origami::OrigamiError::InvalidInput { name: "solution", .. }) => continue,
                        Err(e) => panic!("{e}"),
                    };
                    let np = sens.n_params;
                    for p in 0..np {
                        let (h, mut sp, mut sm, mut dp, mut dm) = if p < 3 * n {
                            (1e-5 * s[p], s.clone(), s.clone(), d, d)
                        } else {
                            (1e-6, s.clone(), s.clone(), d, d)
                        };
                        if p < 3 * n {
                            sp[p] += h;
                            sm[p] -= h;
                        } else {
                            if !pattern[p - 3 * n] {
                                continue; // a slack tendon's displacement has a one-sided effect
                            }
                            dp[p - 3 * n] += h;
                            dm[p - 3 * n] -= h;
                        }
                        let plus = solver.solve(&sp, dp, Some(sol.shapes()), Method::Auto).expect("plus");
                        let minus = solver.solve(&sm, dm, Some(sol.shapes()), Method::Auto).expect("minus");
                        let col = |m: &[f64], r: usize| m[r * np + p];
                        let scale_b = (0..3 * n).map(|r| col(&sens.diagonals, r).abs()).fold(1e-9, f64::max);
                        for r in 0..3 * n {
                            let fd = (plus.diagonals[r] - minus.diagonals[r]) / (2.0 * h);
                            let an = col(&sens.diagonals, r);
                            if scale_b > 1e-4 {
                                worst = worst.max((fd - an).abs() / scale_b);
                            }
                            assert!(
                                (fd - an).abs() < 5e-4 * scale_b + 1e-7,
                                "N {n} tube {tube} p {p} row {r}: fd {fd} vs {an} (scale {scale_b})"
                            );
                        }
                        let scale_e = (0..3).map(|r| col(&sens.end_effector, r).abs()).fold(1e-9, f64::max);
                        for r in 0..3 {
                            let fd = (plus.end_effector[r] - minus.end_effector[r]) / (2.0 * h);
                            let an = col(&sens.end_effector, r);
                            assert!((fd - an).abs() < 5e-4 * scale_e + 1e-7, "ee N {n} p {p} row {r}: fd {fd} vs {an}");
                        }
                        for r in 0..3 {
                            if !sens.taut[r] {
                                continue;
                            }
                            let fd = (plus.tensions[r] - minus.tensions[r]) / (2.0 * h);
                            let an = col(&sens.tensions, r);
                            let scale_t = (0..3).map(|q| col(&sens.tensions, q).abs()).fold(1e-6, f64::max);
                            assert!(
                                (fd - an).abs() < 2e-3 * scale_t + 1e-6,
                                "tension N {n} p {p} row {r}: fd {fd} vs {an}"
                            );
                        }
                        checked += 1;
                    }
                }
            }
        }
    }
    assert!(checked > 100, "{checked} columns checked");
    println!("{checked} columns, worst relative error of dB/dp {worst:.1e}");
}

/// A folded facet is held at its bound: its row is zero, and the other diagonal on that side
/// takes the whole of the tendon's change.
#[test]
fn a_folded_facet_holds_still() {
    let mut solver = ThreeTendonSolver::try_new(alternating_stack(2, 0.05).expect("stack")).expect("solver");
    let reach = solver.reach();
    let s = [0.4, 1.0, 1.0, 2.5, 1.0, 1.0];
    let d = [0.7 * reach[0], 0.0, 0.0];
    let sol = solver.solve(&s, d, None, Method::Auto).expect("solve");
    let sens = solver.sensitivity(&s, &sol).expect("sensitivity");
    assert!(!sens.moving[0] && sens.moving[3], "{:?} {:?}", sens.moving, sol.diagonals);
    let np = sens.n_params;
    let dd0 = 3 * 2; // column of D_1
    assert_eq!(sens.diagonals[dd0], 0.0);
    assert!((sens.diagonals[3 * np + dd0] + 1.0).abs() < 1e-9, "{}", sens.diagonals[3 * np + dd0]);
    let h = 1e-6;
    let plus = solver.solve(&s, [d[0] + h, 0.0, 0.0], Some(sol.shapes()), Method::Auto).expect("plus");
    let minus = solver.solve(&s, [d[0] - h, 0.0, 0.0], Some(sol.shapes()), Method::Auto).expect("minus");
    for r in 0..3 {
        let fd = (plus.end_effector[r] - minus.end_effector[r]) / (2.0 * h);
        let an = sens.end_effector[r * np + dd0];
        assert!((fd - an).abs() < 1e-4 * an.abs().max(1e-3), "{r}: {fd} vs {an}");
    }
}

/// At rest nothing moves: every derivative is zero (and nothing panics).
#[test]
fn the_rest_shape_has_zero_sensitivities() {
    let mut solver = ThreeTendonSolver::try_new(alternating_stack(2, 0.05).expect("stack")).expect("solver");
    let s = [1.0; 6];
    let sol = solver.solve(&s, [0.0; 3], None, Method::Auto).expect("rest");
    let sens = solver.sensitivity(&s, &sol).expect("sensitivity");
    assert!(sens.end_effector.iter().chain(&sens.diagonals).all(|v| *v == 0.0));
    assert_eq!(sens.taut, [false; 3]);
}
