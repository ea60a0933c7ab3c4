//! The core of `reconf/QuadrupedLocomotion-v0`: the hand-tuned walking gait played as a
//! policy walks, episodes restart alike from the prepared robot, and bad input is refused.

use reconf_robot::locomotion::{
    DESIGN_BOUNDS, HAND_WALK_DESIGN, OBSERVATION_LEN, TERM_NAMES, check_design, hand_walk_action,
};
use reconf_robot::{Locomotion, LocomotionConfig};

fn play(task: &mut Locomotion, design: &[f64], steps: usize) -> (Vec<f64>, f64, [f64; 4]) {
    task.start(design).expect("start");
    let mut obs = vec![0.0; OBSERVATION_LEN];
    let mut sums = [0.0; 4];
    let mut forward = 0.0;
    for _ in 0..steps {
        let a = hand_walk_action(task.time_s(), design[5]);
        let s = task.advance(a).expect("step");
        assert!(!s.fallen, "the hand gait does not fall");
        for (t, v) in sums.iter_mut().zip(s.terms) {
            *t += v;
        }
        forward = s.forward_mm;
    }
    task.observe(&mut obs).expect("observe");
    (obs, forward, sums)
}

#[test]
fn the_hand_gait_walks_and_episodes_restart_alike() {
    let mut task = Locomotion::new(LocomotionConfig::default()).expect("task");
    assert_eq!(Locomotion::observation_names().len(), OBSERVATION_LEN);
    assert_eq!(TERM_NAMES.len(), 4);
    // Two cycles of the hand gait at 1.8 s: the walking sequencer's pattern moves it forward.
    let (obs_a, forward, sums) = play(&mut task, &HAND_WALK_DESIGN, 36);
    assert!(forward > 15.0, "two hand-gait cycles walk {forward:.1} mm");
    assert!((sums[0] - forward).abs() < 1e-6, "the forward term adds up to the travel");
    assert!(sums[1] < 0.0 && sums[1] > -10.0, "energy term {}", sums[1]);
    assert_eq!(sums[2], 0.0);
    assert_eq!(sums[3], 0.0, "no heading penalty by default");
    // The observation carries the design at its end.
    assert_eq!(&obs_a[OBSERVATION_LEN - 7..], &HAND_WALK_DESIGN);
    // The same design and actions again: the same episode.
    let (obs_b, forward_b, _) = play(&mut task, &HAND_WALK_DESIGN, 36);
    assert_eq!(obs_a, obs_b);
    assert_eq!(forward, forward_b);
    // A stiffer moving joint is another robot.
    let mut stiff = HAND_WALK_DESIGN;
    stiff[..4].fill(0.4);
    let (obs_c, _, _) = play(&mut task, &stiff, 36);
    assert_ne!(obs_a[..22], obs_c[..22]);
}

#[test]
fn a_residual_on_the_hand_gait_starts_from_walking() {
    use reconf_robot::BaseGait;
    let config = LocomotionConfig { base_gait: BaseGait::HandWalk, ..Default::default() };
    let mut task = Locomotion::new(config).expect("task");
    task.start(&HAND_WALK_DESIGN).expect("start");
    let mut forward = 0.0;
    for _ in 0..36 {
        forward = task.advance([0.0; 4]).expect("step").forward_mm;
    }
    assert!(forward > 15.0, "zero residual walks like the hand gait: {forward:.1} mm");
}

#[test]
fn bad_designs_actions_and_settings_are_refused() {
    assert!(check_design(&HAND_WALK_DESIGN).is_ok());
    assert!(check_design(&HAND_WALK_DESIGN[..6]).is_err());
    for j in 0..7 {
        let mut d = HAND_WALK_DESIGN;
        d[j] = DESIGN_BOUNDS[j][1] * 1.5;
        let e = check_design(&d).expect_err("out of range").to_string();
        assert!(e.contains("range"), "{e}");
        d[j] = f64::NAN;
        assert!(check_design(&d).is_err());
    }
    for c in [
        LocomotionConfig { max_steps: 0, ..Default::default() },
        LocomotionConfig { fall_tilt_deg: 95.0, ..Default::default() },
        LocomotionConfig { energy_per_j: -1.0, ..Default::default() },
        LocomotionConfig { heading_per_rad: f64::NAN, ..Default::default() },
        LocomotionConfig { robot_toml: Some("[legs]\nsoft_stiffness_nm_per_rad = 9\n".into()), ..Default::default() },
    ] {
        assert!(Locomotion::new(c).is_err());
    }
    let mut task = Locomotion::new(LocomotionConfig::default()).expect("task");
    assert!(task.advance([f64::NAN, 0.0, 0.0, 0.0]).is_err());
    let mut obs = vec![0.0; 3];
    assert!(task.observe(&mut obs).is_err());
}
