//! The thesis's chapter-3 numbers against the shipped calibration (`thesis-forward`).
//!
//! Tolerances: printed barriers are rounded to 0.1 mJ (error up to 0.05 mJ) and the fitted
//! L_e, L_in carry about 0.05 / 0.1 mm of uncertainty, so a reproduced barrier must lie
//! within 0.06 mJ and the symmetric threshold within 0.05 mm of the printed value.

#![allow(clippy::unwrap_used)] // test helpers: a failed unwrap is a failed test

use reconf_bistable::calibration::{Param, calibrate, published};
use reconf_bistable::phase::symmetric_threshold_lc;
use reconf_bistable::units::{deg_to_rad, j_to_mj, m_to_mm, rad_to_deg};
use reconf_bistable::{BistableModule, Class, Preset, Tuning, inverse, series, solve};
use serde_json::Value;

const BARRIER_TOL_MJ: f64 = 0.06;

fn data() -> Value {
    serde_json::from_str(include_str!("data/published.json")).unwrap()
}

fn barriers(theta_in_deg: f64, lc_mm: f64) -> (f64, f64) {
    let eq = solve(&BistableModule::default(), Tuning::from_deg_mm(theta_in_deg, lc_mm)).unwrap();
    assert!(eq.class.is_bistable(), "({theta_in_deg}, {lc_mm}) should be bistable, is {:?}", eq.class);
    let (l, r) = eq.barriers();
    (j_to_mj(l.unwrap()), j_to_mj(r.unwrap()))
}

#[test]
fn printed_constants_are_the_defaults() {
    let d = data();
    let m = BistableModule::default();
    let c = &d["constants"];
    assert!((m.k_b * 1e3 - c["k_b_mJ"].as_f64().unwrap()).abs() < 1e-12);
    assert!((m.k_t * 1e3 - c["k_t_mJ"].as_f64().unwrap()).abs() < 1e-12);
    assert!((m.k_s / 1e3 - c["k_s_mJ_per_mm2"].as_f64().unwrap()).abs() < 1e-12);
    assert_eq!(m.n_beams, 2);
    assert!(
        (m_to_mm(m.tuning_box.l_c_min) - 8.0).abs() < 1e-12 && (m_to_mm(m.tuning_box.l_c_max) - 40.0).abs() < 1e-12
    );
    assert!((rad_to_deg(m.bend_max) - 160.0).abs() < 1e-12);
}

#[test]
fn forward_barriers_of_sections_3_4_1_and_3_4_3() {
    let d = data();
    let mut checked = 0;
    for case in d["forward_model_cases"].as_array().unwrap() {
        let (t, l) = (case["theta_in_deg"].as_f64().unwrap(), case["L_c_mm"].as_f64().unwrap());
        if t == 90.0 && l == 8.0 {
            continue; // 161.2 mJ: not reproduced, see below
        }
        let (el, er) = barriers(t, l);
        if let Some(want) = case["E_bar_l_mJ"].as_f64() {
            assert!((el - want).abs() < BARRIER_TOL_MJ, "{}: E_l {el:.3} vs {want}", case["where"]);
            checked += 1;
        }
        if let Some(want) = case["E_bar_r_mJ"].as_f64() {
            assert!((er - want).abs() < BARRIER_TOL_MJ, "{}: E_r {er:.3} vs {want}", case["where"]);
            checked += 1;
        }
    }
    assert_eq!(checked, 5);
}

#[test]
fn symmetric_threshold_is_36_1_mm() {
    let d = data();
    let want = d["phase_diagram_model"]["sb_only_at_theta_in_0_and_L_c_below_mm"].as_f64().unwrap();
    let m = BistableModule::default();
    let got = m_to_mm(symmetric_threshold_lc(&m));
    assert!((got - want).abs() < 0.05, "{got} vs {want}");
    // the closed form agrees with the forward solve on either side of it
    let below = solve(&m, Tuning { theta_in: 0.0, l_c: symmetric_threshold_lc(&m) - 1e-6 }).unwrap();
    let above = solve(&m, Tuning { theta_in: 0.0, l_c: symmetric_threshold_lc(&m) + 1e-6 }).unwrap();
    assert_eq!(below.class, Class::SymmetricBistable);
    assert_eq!(above.class, Class::Monostable);
    // "if L_c is too large (e.g. 48 mm) the spring is always slack": slack from L_t + 2L_e - L_in on
    let always_slack_mm = m_to_mm(m.l_t + 2.0 * m.l_e - m.l_in);
    assert!(always_slack_mm < d["phase_diagram_model"]["always_slack_L_c_mm"].as_f64().unwrap());
}

#[test]
fn calibration_reproduces_the_shipped_preset() {
    let fit = calibrate(&Preset::ThesisRound.module(), &[Param::LEMm, Param::LInMm], &published::forward()).unwrap();
    let shipped = Preset::ThesisForward.module();
    assert!((fit.module.l_e - shipped.l_e).abs() < 1e-6, "{}", fit.module.l_e);
    assert!((fit.module.l_in - shipped.l_in).abs() < 1e-6, "{}", fit.module.l_in);
    assert_eq!(fit.dof, 4);
    // consistent with rounding: every residual within 2 sigma, chi2 plausible for 4 dof
    assert!(fit.residuals.iter().all(|r| r.normalized.abs() < 2.0), "{:?}", fit.residuals);
    assert!(fit.chi2 < 13.3, "chi2 {}", fit.chi2); // 99th percentile of chi2(4)
    assert!(fit.parameters.iter().all(|p| p.std_dev > 0.0 && p.std_dev < 0.5));
}

#[test]
fn kicker_halves_its_barrier() {
    // 3.4.1: (-pi/4, 10 mm) -> (-pi/8, 18 mm) roughly halves E_l
    let (a, _) = barriers(-45.0, 10.0);
    let (b, _) = barriers(-22.5, 18.0);
    assert!((a / b - 77.2 / 35.0).abs() < 0.01, "{a} / {b}");
}

#[test]
fn arm_shapes_c_d_e_with_the_printed_tunings() {
    // 3.4.2: module 1 (-88.4 deg, 13.4 mm), module 2 (0 deg, 21.2 mm), both left, right cable
    // pulls: module 2 has the smaller left barrier and goes first (C -> D -> E).
    let m = BistableModule::default();
    let seq = series::predict(
        [(&m, Tuning::from_deg_mm(-88.4, 13.4)), (&m, Tuning::from_deg_mm(0.0, 21.2))],
        series::Well::Left,
    )
    .unwrap();
    assert_eq!(seq.first_by_barrier, 2);
    assert_eq!(seq.first_by_moment, 2);
    assert_eq!(seq.shapes, "C -> D -> E");
}

#[test]
fn crawler_forward_module_switches_while_the_other_holds() {
    // 3.4.3: both barriers of (-30 deg, 25 mm) are far below E_l of (-90 deg, 15 mm)
    let (el2, er2) = barriers(-30.0, 25.0);
    let (el1, _) = barriers(-90.0, 15.0);
    assert!(el2 < el1 / 3.0 && er2 < el1 / 3.0);
}

/// Documented mismatches: these pin what the shipped calibration gives where the thesis
/// prints something else, so a change of model or preset shows up here and in the docs.
#[test]
fn documented_mismatches_with_the_printed_inverse_results() {
    let m = BistableModule::default();
    // 3.4.3 backward crawl: printed 161.2 mJ
    let (_, er) = barriers(90.0, 8.0);
    assert!((er - 120.27).abs() < 0.05, "{er}");
    // 3.3.2 Fig. 3.8: printed (-57.39 deg, 27.11 mm)
    let sol = inverse::for_resting_angles(&m, deg_to_rad(-90.0), deg_to_rad(60.0)).unwrap();
    assert_eq!(sol.len(), 1);
    assert!((rad_to_deg(sol[0].tuning.theta_in) + 36.57).abs() < 0.01);
    assert!((m_to_mm(sol[0].tuning.l_c) - 23.31).abs() < 0.01);
    // 3.4.2 arm module 2: printed (0 deg, 21.2 mm)
    let sol = inverse::for_resting_angles(&m, deg_to_rad(-90.0), deg_to_rad(90.0)).unwrap();
    assert!(rad_to_deg(sol[0].tuning.theta_in).abs() < 1e-9);
    assert!((m_to_mm(sol[0].tuning.l_c) - 19.60).abs() < 0.01);
    // 3.4.2 monostable -40 deg with a released cable: printed theta_in = -62.2 deg. With the
    // cable released theta_in = theta (k_t + k_b) / k_b exactly; any taut cable moves it toward 0.
    let sol = inverse::for_single_angle(&m, deg_to_rad(-40.0), f64::INFINITY).unwrap();
    assert!((rad_to_deg(sol.tuning.theta_in) - (-40.0 * (1.620 + 8.296) / 8.296)).abs() < 1e-9);
    assert_eq!(sol.equilibria.class, Class::Monostable);
}
