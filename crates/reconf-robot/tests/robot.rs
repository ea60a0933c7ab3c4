//! The robot in the simulation: the file's checks, the layout found on the kinematic model,
//! and short gait runs through the controller without instability or a plate through the
//! ground.

use reconf_protocol::Gait;
use reconf_robot::gait::{GaitSettings, default_body_displacement_m, default_displacement_m, default_speed_m_s};
use reconf_robot::{GaitRun, Layout, Robot, RobotError, RobotFile, run_gait};

#[test]
fn the_robot_file_refuses_bad_values_and_unknown_keys_by_name() {
    let e = RobotFile::from_toml("[legs]\nsoft_stiffness_nm_per_rad = -1\n").expect_err("negative stiffness");
    assert!(e.to_string().contains("legs.soft_stiffness_nm_per_rad"), "{e}");
    let e = RobotFile::from_toml("[body]\nmass = 1\n").expect_err("unknown key");
    assert!(e.to_string().contains("mass"), "{e}");
    let file = RobotFile::default();
    let back = RobotFile::from_toml(&file.to_toml()).expect("round trip");
    assert_eq!(back, file);
}

#[test]
fn the_layout_bends_module_1_outward_by_the_asked_angle() {
    let file = RobotFile::default();
    let settings = GaitSettings {
        walk_displacement_m: default_displacement_m(Gait::Walk),
        crawl_displacement_m: default_displacement_m(Gait::Crawl),
    };
    let layout = Layout::new(&file, &settings).expect("layout");
    // Module 1 bends by 90 deg within its reach with two soft SVJs (about 17 mm of tendon).
    assert!((0.010..0.025).contains(&layout.bend_displacement_m), "{}", layout.bend_displacement_m);
    // Legs of one side are alike (front and rear); the right legs are the left ones' mirror
    // image, so their turn differs.
    assert_eq!(layout.leg_yaw_rad[0], layout.leg_yaw_rad[2]);
    assert_eq!(layout.leg_yaw_rad[1], layout.leg_yaw_rad[3]);
    assert_ne!(layout.leg_yaw_rad[0], layout.leg_yaw_rad[1]);
    for pair in layout.crawl_pair {
        assert_ne!(pair[0], pair[1]);
    }
}

fn check_run(gait: Gait, cycles: u16) -> (reconf_robot::GaitReport, reconf_robot::gait::Runner) {
    let file = RobotFile::default();
    let run = GaitRun {
        gait,
        cycles,
        speed_m_s: default_speed_m_s(gait),
        displacement_m: default_displacement_m(gait),
        body_displacement_m: default_body_displacement_m(gait),
        legs: reconf_protocol::legs::ALL,
    };
    let (report, runner) = run_gait(&file, &run).unwrap_or_else(|e| panic!("{gait:?}: {e}"));
    assert_eq!(report.cycles.len(), usize::from(cycles));
    let cycle = f64::from(reconf_control::sequencer::cycle_s(gait));
    for c in &report.cycles {
        assert!((c.cycle_s - cycle).abs() < 0.011, "{gait:?}: cycle {} s", c.cycle_s);
        for v in [c.distance_mm, c.speed_mm_s, c.lateral_drift_mm, c.heading_change_deg] {
            assert!(v.is_finite());
        }
        assert!(c.motor_energy_j > 0.0, "{gait:?}: the motors pulled");
        // Every held joint has its own wire at the 0.1 A hold current (31 mW over 3.1 ohm):
        // module 2's forward joint on each leg walking, its two bend joints crawling, module
        // 4's three joints and the central body's twelve inching.
        let held = match gait {
            Gait::Walk => 4,
            Gait::Crawl => 8,
            Gait::Inch => 12 + 12,
        };
        let expected = 0.1 * 0.1 * 3.1 * f64::from(held) * c.cycle_s;
        assert!(
            (c.heater_energy_j - expected).abs() < 0.02 * expected,
            "{gait:?}: the held joints took {} J, {expected} J expected",
            c.heater_energy_j
        );
    }
    // No plate through the ground (a plate body's origin is its top surface).
    assert!(report.lowest_plate_mm > -1.0, "{gait:?}: lowest plate {} mm", report.lowest_plate_mm);
    assert!(report.setup_s > 20.0, "{gait:?}: the set-up waits for the joints to soften");
    assert!(runner.robot().time_s() > report.overall.cycle_s);
    (report, runner)
}

#[test]
fn walking_runs_through_the_controller_without_instability() {
    check_run(Gait::Walk, 2);
}

#[test]
fn crawling_runs_through_the_controller_without_instability() {
    check_run(Gait::Crawl, 2);
}

#[test]
fn bad_gait_settings_are_refused() {
    let file = RobotFile::default();
    let run = GaitRun {
        gait: Gait::Walk,
        cycles: 0,
        speed_m_s: 0.0186,
        displacement_m: 0.005,
        body_displacement_m: 0.0,
        legs: reconf_protocol::legs::ALL,
    };
    assert!(matches!(run_gait(&file, &run), Err(RobotError::Invalid(_))));
    let run = GaitRun {
        gait: Gait::Walk,
        cycles: 1,
        speed_m_s: 0.5,
        displacement_m: 0.005,
        body_displacement_m: 0.0,
        legs: reconf_protocol::legs::ALL,
    };
    assert!(matches!(run_gait(&file, &run), Err(RobotError::Invalid(_))));
    // Inching pulls the body: it needs a body displacement, within the motor's travel.
    for body in [0.0, 0.07, f64::NAN] {
        let run = GaitRun { gait: Gait::Inch, cycles: 1, speed_m_s: 0.025, body_displacement_m: body, ..run };
        let e = run_gait(&file, &run).expect_err("refused");
        assert!(e.to_string().contains("body displacement"), "{e}");
    }
}

/// Inching (section 2.4.3): the set-up collapses module 4, sets the robot between the
/// thesis's walls (450 mm apart) and releases it, so its legs press them; one cycle moves it
/// forward (about 48 mm per cycle here, the thesis about 60) and straight.
#[test]
fn inching_between_the_walls_moves_forward() {
    let (report, runner) = check_run(Gait::Inch, 1);
    let walls = runner.robot().walls().expect("the set-up placed the walls");
    assert!((walls.gap_m - 0.45).abs() < 1e-12);
    let c = &report.overall;
    assert!(c.distance_mm > 25.0, "inching moved {:.1} mm", c.distance_mm);
    assert!(c.lateral_drift_mm.abs() < 10.0 && c.heading_change_deg.abs() < 5.0, "{c:?}");
    // The released feet press the walls and none goes through one (the feet are the tips'
    // outer faces; the soft contacts let a pressed face in by a few millimetres).
    let offsets = runner.robot().feet_m().map(|f| walls.offset_m([f[0], f[1]]).abs() - 0.5 * walls.gap_m);
    assert!(offsets.iter().all(|d| (-0.01..0.005).contains(d)), "feet from the walls: {offsets:?} m");
}

#[test]
fn walls_are_refused_where_the_robot_does_not_fit_and_placed_once() {
    let mut narrow = RobotFile::default();
    narrow.contact.wall_gap_mm = 100.0;
    let mut robot = Robot::new(narrow, [0.0; 4]).expect("robot");
    let e = robot.place_walls().expect_err("a 110 mm body between walls 100 mm apart");
    assert!(e.to_string().contains("spans"), "{e}");
    assert!(!robot.has_walls());
    let mut robot = Robot::new(RobotFile::default(), [0.0; 4]).expect("robot");
    let w = robot.place_walls().expect("standing, the robot fits");
    assert!(w.offset_m(w.centre_m).abs() < 1e-12 && (w.left()[1] - 1.0).abs() < 1e-9, "{w:?}");
    assert!(robot.place_walls().is_err(), "placed twice");
}

/// 100 cycles of each gait (several minutes): `cargo test --release -p reconf-robot -- --ignored`.
#[test]
#[ignore = "long: 100 cycles of each gait"]
fn a_hundred_cycles_of_each_gait() {
    for gait in [Gait::Walk, Gait::Crawl, Gait::Inch] {
        let started = std::time::Instant::now();
        let (report, _) = check_run(gait, 100);
        let per_cycle = report.overall.distance_mm / 100.0;
        eprintln!("{gait:?}: 100 cycles in {:.1} s, {per_cycle:.1} mm per cycle", started.elapsed().as_secs_f64());
    }
}

/// The shared calibration (docs/robot-simulation.md): walking and crawling at the thesis's
/// motor speeds come within the 30 % of the thesis's speeds (28.1 and 21.3 mm/s).
/// Checked here within 50 %, since the contact-rich gaits shift by some percent with the
/// solver's rounding.
#[test]
fn walking_and_crawling_move_forward_near_the_thesis_speeds() {
    let file = RobotFile::default();
    for (gait, thesis_mm_s) in [(Gait::Walk, 28.1), (Gait::Crawl, 21.3)] {
        let run = GaitRun {
            gait,
            cycles: 4,
            speed_m_s: default_speed_m_s(gait),
            displacement_m: default_displacement_m(gait),
            body_displacement_m: default_body_displacement_m(gait),
            legs: reconf_protocol::legs::ALL,
        };
        let (report, _) = run_gait(&file, &run).unwrap_or_else(|e| panic!("{gait:?}: {e}"));
        let speed = report.overall.speed_mm_s;
        assert!(
            (0.5 * thesis_mm_s..1.5 * thesis_mm_s).contains(&speed),
            "{gait:?}: {speed:.1} mm/s against the thesis's {thesis_mm_s}"
        );
        assert!(
            report.overall.lateral_drift_mm.abs() < 20.0,
            "{gait:?}: drift {:.1} mm",
            report.overall.lateral_drift_mm
        );
    }
}

/// Crawling on one side only (the thesis's way of turning, section 2.4.3): the masked legs'
/// tendons stay put and the robot turns, each side the other way. The simulated robot turns
/// away from the actuated side, like a tracked vehicle; the thesis reports the opposite
/// (docs/robot-simulation.md).
#[test]
fn crawling_on_one_side_turns_the_robot() {
    use reconf_protocol::legs;
    let file = RobotFile::default();
    let mut turns = Vec::new();
    for mask in [legs::LEFT, legs::RIGHT] {
        let run = GaitRun {
            gait: Gait::Crawl,
            cycles: 1,
            speed_m_s: default_speed_m_s(Gait::Crawl),
            displacement_m: default_displacement_m(Gait::Crawl),
            body_displacement_m: 0.0,
            legs: mask,
        };
        let (report, runner) = run_gait(&file, &run).unwrap_or_else(|e| panic!("{mask:#b}: {e}"));
        for leg in 0..4 {
            // The range the winding swept during the gait (the set-up bent module 1 with the
            // same tendon, so the absolute winding does not start at 0).
            let w = runner.samples.iter().map(|s| s.tendons_m[leg]);
            let pulled = w.clone().fold(f64::MIN, f64::max) - w.fold(f64::MAX, f64::min);
            let actuated = mask & (1 << leg) != 0;
            assert_eq!(pulled > 0.5 * run.displacement_m, actuated, "leg {leg}: pulled {:.2} mm", pulled * 1e3);
        }
        assert!(report.overall.distance_mm > 5.0, "{mask:#b}: {:.1} mm", report.overall.distance_mm);
        turns.push(report.overall.heading_change_deg);
    }
    assert!(turns[0] < -2.0 && turns[1] > 2.0, "left legs {:.1} deg, right legs {:.1} deg", turns[0], turns[1]);
}
