//! The reach environments against their definitions: reward terms, termination, seeding, the
//! batch against single environments, the design range, and the physics task's goal.

#![allow(clippy::unwrap_used)] // tests: a failed unwrap is a failed test

use reconf_envs::env::TaskConfig;
use reconf_envs::{Batch, DesignDistribution, Env, EnvError, KinematicReachConfig, PhysicsReachConfig};

fn kinematic(c: KinematicReachConfig) -> Env {
    Env::new(TaskConfig::Kinematic(c)).unwrap()
}

fn physics(c: PhysicsReachConfig) -> Env {
    Env::new(TaskConfig::Physics(c)).unwrap()
}

/// A deterministic pseudo-random action stream (no RNG crate needed in the test).
fn action(k: usize, i: usize) -> [f64; 3] {
    let f = |j: usize| (((k * 7919 + i * 104_729 + j * 15_485_863) % 2001) as f64 / 1000.0) - 1.0;
    [f(0), f(1), f(2)]
}

#[test]
fn kinematic_reward_is_eq_4_13_and_a_collision_ends_the_episode() {
    let mut env = kinematic(KinematicReachConfig::default());
    let mut obs = vec![0.0; env.observation_len()];
    assert_eq!(obs.len(), 39);
    assert!(matches!(env.step(&[0.0; 3], &mut obs), Err(EnvError::NotReset)));
    env.reset(Some(1), None, None, &mut obs).unwrap();
    // At rest: no displacement, the straight arm's end effector 5 modules up.
    assert_eq!(&obs[..3], &[0.0; 3]);
    assert!(obs[33].abs() < 1e-6 && obs[35] > 200.0, "{:?}", &obs[33..36]);
    assert_eq!(&obs[36..], &[-50.0, 0.0, 50.0]);
    let r = env.step(&[0.2, 0.0, 0.0], &mut obs).unwrap();
    assert!((obs[0] - 1.0).abs() < 1e-9, "a = 0.2 pulls 1 mm: {}", obs[0]);
    let d = r.distance_mm;
    assert!((r.terms[2] - 20.0 / (0.2 + d)).abs() < 1e-12);
    assert_eq!(r.terms[0], 0.0);
    assert_eq!(r.terms[1], 0.0);
    assert!((r.reward - r.terms.iter().sum::<f64>()).abs() < 1e-15);
    assert!(!r.terminated && !r.truncated && !r.collision);
    // All three tendons in: the plates twist until one reaches x = -25 mm (circumradius 26 mm).
    let mut ended = None;
    for k in 0..150 {
        let r = env.step(&[1.0, 1.0, 1.0], &mut obs).unwrap();
        if r.terminated || r.truncated {
            ended = Some((k, r));
            break;
        }
    }
    let (_, r) = ended.expect("the episode ends");
    assert!(r.collision && r.terminated && !r.truncated, "{r:?}");
    assert_eq!(r.terms[0], -10.0);
    assert!(r.contact.is_some());
    assert!(matches!(env.step(&[0.0; 3], &mut obs), Err(EnvError::NotReset)));
}

#[test]
fn a_blocked_collision_undoes_the_step_and_the_episode_goes_on() {
    let pull = [1.0, 1.0, 1.0];
    let mut ends = kinematic(KinematicReachConfig::default());
    let blocked = KinematicReachConfig { block_on_collision: true, ..Default::default() };
    let mut blocks = kinematic(blocked);
    let (mut o1, mut o2) = (vec![0.0; ends.observation_len()], vec![0.0; blocks.observation_len()]);
    ends.reset(Some(1), None, None, &mut o1).unwrap();
    blocks.reset(Some(1), None, None, &mut o2).unwrap();
    // The same steps as the terminating env up to its collision (all three tendons in: a
    // plate corner reaches the wall at x = -25 mm).
    let mut k = 0;
    loop {
        let before = o2.clone();
        let r1 = ends.step(&pull, &mut o1).unwrap();
        let r2 = blocks.step(&pull, &mut o2).unwrap();
        k += 1;
        assert!(k < 150, "no collision");
        if !r1.collision {
            assert_eq!(o1, o2, "step {k}");
            assert!(!r2.collision && !r2.terminated);
            continue;
        }
        assert!(r1.terminated);
        assert!(r2.collision && !r2.terminated && !r2.truncated && !r2.success, "{r2:?}");
        assert_eq!(r2.terms[0], -10.0);
        assert!(r2.contact.is_some());
        // Undone: the observation is the state before the step, and the reward's distance is
        // measured there.
        assert_eq!(o2, before, "step {k}");
        let d: f64 = (0..3).map(|i| (before[33 + i] - before[36 + i]).powi(2)).sum::<f64>().sqrt();
        assert!((r2.distance_mm - d).abs() < 1e-6 && (r2.terms[2] - 20.0 / (0.2 + d)).abs() < 1e-9, "{r2:?}");
        break;
    }
    // Pressing on stays put; releasing moves again, collision-free.
    let at = o2.clone();
    let r = blocks.step(&pull, &mut o2).unwrap();
    assert!(r.collision && !r.terminated && o2 == at, "{r:?}");
    let r = blocks.step(&[-1.0, -1.0, -1.0], &mut o2).unwrap();
    assert!(!r.collision && !r.terminated && o2[0] < at[0] - 4.9, "{r:?}");
}

#[test]
fn kinematic_step_limit_truncates() {
    let mut env = kinematic(KinematicReachConfig { obstacle_1: false, max_steps: 5, ..Default::default() });
    let mut obs = vec![0.0; env.observation_len()];
    env.reset(Some(0), None, None, &mut obs).unwrap();
    for k in 0..5 {
        let r = env.step(&[0.0; 3], &mut obs).unwrap();
        assert_eq!(r.truncated, k == 4);
        assert!(!r.terminated);
    }
}

#[test]
fn bad_calls_and_settings_are_refused_by_name() {
    let mut env = kinematic(KinematicReachConfig::default());
    let mut obs = vec![0.0; env.observation_len()];
    let e = env.reset(None, Some(&[3.0; 15]), None, &mut obs).unwrap_err().to_string();
    assert!(e.contains("stiffness[0]") && e.contains("[0.4, 2.5]"), "{e}");
    assert!(env.reset(None, Some(&[1.0; 6]), None, &mut obs).unwrap_err().to_string().contains("15 SVJs"));
    env.reset(None, None, None, &mut obs).unwrap();
    assert!(env.step(&[f64::NAN, 0.0, 0.0], &mut obs).is_err());
    assert!(env.step(&[0.0, 0.0], &mut obs).is_err());
    assert!(env.step(&[0.0; 3], &mut [0.0; 3]).is_err());
    assert!(Env::new(TaskConfig::Kinematic(KinematicReachConfig { modules: 0, ..Default::default() })).is_err());
    assert!(Env::new(TaskConfig::Physics(PhysicsReachConfig { max_delta_mm: -1.0, ..Default::default() })).is_err());
    let json = r#"{"task": "physics", "modules": 2, "paylod": true}"#;
    let err = serde_json::from_str::<TaskConfig>(json).unwrap_err().to_string();
    assert!(err.contains("paylod"), "{err}");
    assert!(env.set_design(DesignDistribution::fixed(&[1.0; 6]).unwrap()).is_err());
}

#[test]
fn seeding_is_reproducible_and_the_batch_equals_single_envs() {
    let config =
        TaskConfig::Kinematic(KinematicReachConfig { goal_radius_mm: 8.0, max_steps: 20, ..Default::default() });
    let design = DesignDistribution::new(vec![1.2; 15], vec![0.4; 15], vec![0.05; 45]).unwrap();
    let n = 3;
    let mut batch = Batch::new(&config, n).unwrap();
    batch.set_design(&design).unwrap();
    batch.reset(Some(40)).unwrap();
    let mut singles: Vec<Env> = (0..n).map(|_| Env::new(config.clone()).unwrap()).collect();
    let mut obs: Vec<Vec<f64>> = vec![vec![0.0; singles[0].observation_len()]; n];
    for (i, e) in singles.iter_mut().enumerate() {
        e.set_design(design.clone()).unwrap();
        e.reset(Some(40 + i as u64), None, None, &mut obs[i]).unwrap();
        assert_eq!(obs[i], batch.slots()[i].obs);
    }
    // Different seeds draw different goals and designs.
    assert_ne!(batch.slots()[0].env.goal_mm(), batch.slots()[1].env.goal_mm());
    assert_ne!(batch.slots()[0].env.stiffness(), batch.slots()[1].env.stiffness());
    let mut episodes = 0;
    for k in 0..70 {
        let actions: Vec<f64> = (0..n).flat_map(|i| action(k, i)).collect();
        batch.step(&actions).unwrap();
        for (i, e) in singles.iter_mut().enumerate() {
            let r = e.step(&actions[3 * i..3 * i + 3], &mut obs[i]).unwrap();
            let s = &batch.slots()[i];
            assert_eq!(r, s.result, "env {i} step {k}");
            if r.terminated || r.truncated {
                episodes += 1;
                assert!(s.done);
                assert_eq!(s.final_obs, obs[i]);
                assert_eq!(s.end.ret, e.episode().ret);
                assert_eq!(s.end.design_raw, e.design_raw());
                e.reset(None, None, None, &mut obs[i]).unwrap();
            }
            assert_eq!(obs[i], s.obs, "env {i} step {k}");
        }
    }
    assert!(episodes >= n * 3, "{episodes} episodes");
}

#[test]
fn physics_goal_is_reached_by_some_designs_and_not_others() {
    // The bottom-soft design reaches the default goal (-50, 0, 70) mm when the desired lengths
    // are driven to the quasi-static solution; the uniform one cannot get there (11 mm short
    // in the quasi-static model).
    let kin = |s: &[f64]| {
        let mut solver = reconf_origami::ThreeTendonSolver::try_new(
            reconf_origami::geometry::alternating_stack(2, reconf_origami::geometry::DEFAULT_TUBE_STIFFNESS).unwrap(),
        )
        .unwrap();
        let fixed = reconf_origami::ReachOptions { fixed_stiffness: Some(s.to_vec()), starts: 8, ..Default::default() };
        solver.closest_reach([-0.05, 0.0, 0.07], &fixed).unwrap()
    };
    for (s, reachable) in [([0.5, 0.5, 0.5, 2.5, 2.5, 2.5], true), ([1.0; 6], false)] {
        let design = kin(&s);
        let mut env = physics(PhysicsReachConfig::default());
        let mut obs = vec![0.0; env.observation_len()];
        env.reset(Some(0), Some(&s), None, &mut obs).unwrap();
        let rest = [obs[0], obs[1], obs[2]];
        let mut last = None;
        for _ in 0..250 {
            let a: Vec<f64> =
                (0..3).map(|i| (rest[i] - design.displacements[i] * 1e3 - obs[i]).clamp(-1.0, 1.0)).collect();
            let r = env.step(&a, &mut obs).unwrap();
            let end = r.terminated || r.truncated;
            last = Some(r);
            if end {
                break;
            }
        }
        let r = last.unwrap();
        assert!(r.error.is_none());
        if reachable {
            assert!(r.terminated && r.success && r.terms[3] == 400.0, "{r:?}");
            assert!(r.distance_mm < 2.0);
        } else {
            assert!(r.truncated && !r.success && r.distance_mm > 5.0, "{r:?}");
        }
    }
}

#[test]
fn physics_reward_terms_follow_eqs_4_14_to_4_17() {
    let mut env = physics(PhysicsReachConfig { goal_mm: Some([0.0, 0.0, 95.0]), ..Default::default() });
    let mut obs = vec![0.0; env.observation_len()];
    env.reset(Some(0), None, None, &mut obs).unwrap();
    assert_eq!(obs.len(), 21);
    let d0 = ((obs[3] - 0.0f64).powi(2) + obs[4].powi(2) + (obs[5] - 95.0).powi(2)).sqrt() * 1e-3;
    let r = env.step(&[1.0, 1.0, 1.0], &mut obs).unwrap();
    let d1 = r.distance_mm * 1e-3;
    assert!((r.terms[0] - 15.0 * (d0 - d1)).abs() < 1e-9, "{r:?}");
    assert!((r.terms[1] - 2.0 / (1.0 + 1000.0 * d1)).abs() < 1e-12);
    assert_eq!(r.terms[4], -0.1);
    // Within the 10 mm braking zone the speed is penalised.
    assert!(d1 < 0.01 && r.terms[2] <= 0.0);
    assert!((r.reward - r.terms.iter().sum::<f64>()).abs() < 1e-12);
    // The desired lengths moved by 1 mm each.
    assert!(obs[..3].iter().all(|l| l.is_finite()));
}

/// One jump to displacements `d_mm` (the step limit raised so that one step gets there).
fn jump(modules: usize, s: &[f64], d_mm: [f64; 3], base_plane: bool) -> reconf_envs::StepResult {
    let mut env = kinematic(KinematicReachConfig {
        modules,
        obstacle_1: false,
        base_plane,
        max_step_mm: 200.0,
        ..Default::default()
    });
    let mut obs = vec![0.0; env.observation_len()];
    env.reset(Some(0), Some(s), None, &mut obs).unwrap();
    env.step(&d_mm.map(|d| d / 200.0), &mut obs).unwrap()
}

#[test]
fn a_folded_stack_through_its_own_base_or_into_itself_is_a_collision() {
    // Two modules, the bottom one soft: this fold puts the top plate below z = 0 (the
    // quasi-static model alone lets it pass through the fixture).
    let r = jump(2, &[0.4, 0.4, 0.4, 2.5, 2.5, 2.5], [96.0, 11.84, 75.09], true);
    assert!(r.collision && r.terminated, "{r:?}");
    assert!(r.contact.as_deref().unwrap().contains("BasePlane"), "{r:?}");
    // Three modules folded onto themselves: the top plate meets the base plate.
    let s = [2.5, 0.4, 0.4, 0.4, 0.4, 0.4, 0.4, 0.4, 2.5];
    let r = jump(3, &s, [115.6, 16.35, 141.89], false);
    assert!(r.collision, "{r:?}");
    assert!(r.contact.as_deref().unwrap().contains("SelfPart"), "{r:?}");
    // A gentle slant collides with nothing.
    let r = jump(3, &[1.0; 9], [10.0, 0.0, 0.0], true);
    assert!(!r.collision, "{r:?}");
}
