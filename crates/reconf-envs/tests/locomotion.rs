//! The quadruped's locomotion as a task of `Env`: designs drawn per entry within their bounds
//! and refused by name, seeded episodes, truncation at the step limit, the reward as the sum
//! of its terms, and the batch against single environments.

#![allow(clippy::unwrap_used)] // tests: a failed unwrap is a failed test

use reconf_envs::{Batch, Env, StepResult, TaskConfig, TaskKind};
use reconf_robot::LocomotionConfig;
use reconf_robot::locomotion::{DESIGN_BOUNDS, DESIGN_NAMES, HAND_WALK_DESIGN, OBSERVATION_LEN, hand_walk_action};

fn config(max_steps: usize) -> TaskConfig {
    TaskConfig::Locomotion(LocomotionConfig { max_steps, ..Default::default() })
}

/// The hand walking pattern at step `k` of a 1.8 s cycle, with a nudge per environment `i`.
fn action(k: usize, i: usize) -> Vec<f64> {
    let mut a = hand_walk_action(k as f64 * 0.1, HAND_WALK_DESIGN[5]).to_vec();
    a[i % 4] *= 0.5;
    a
}

/// An episode of `steps` steps from `reset(seed)`: the observations and results.
fn play(env: &mut Env, seed: u64, steps: usize) -> (Vec<Vec<f64>>, Vec<StepResult>) {
    let mut obs = vec![0.0; env.observation_len()];
    env.reset(Some(seed), None, None, &mut obs).unwrap();
    let mut seen = vec![obs.clone()];
    let mut results = Vec::new();
    for k in 0..steps {
        results.push(env.step(&action(k, 0), &mut obs).unwrap());
        seen.push(obs.clone());
    }
    (seen, results)
}

#[test]
fn the_locomotion_env_draws_seeded_designs_truncates_and_sums_its_terms() {
    let mut env = Env::new(config(4)).unwrap();
    assert_eq!(env.kind(), TaskKind::Locomotion);
    assert_eq!((env.observation_len(), env.action_len(), env.design_len()), (OBSERVATION_LEN, 4, 7));
    assert_eq!(env.design_space().names().iter().map(String::as_str).collect::<Vec<_>>(), DESIGN_NAMES);
    assert_eq!(env.design_space().bounds(), DESIGN_BOUNDS);
    assert_eq!(env.default_design(), HAND_WALK_DESIGN);
    assert_eq!(env.term_names(), ["forward", "energy", "fall", "heading"]);
    let spread: Vec<f64> = DESIGN_BOUNDS.iter().map(|[lo, hi]| 0.1 * (hi - lo)).collect();
    let design = env.design_distribution(HAND_WALK_DESIGN.to_vec(), spread, vec![0.0; 21]).unwrap();
    env.set_design(design).unwrap();

    let (obs_a, steps_a) = play(&mut env, 7, 4);
    let drawn = env.stiffness().to_vec();
    assert_ne!(drawn, HAND_WALK_DESIGN, "a spread draws another design");
    for (v, [lo, hi]) in drawn.iter().zip(DESIGN_BOUNDS) {
        assert!((lo..=hi).contains(v), "{v} outside [{lo}, {hi}]");
    }
    // The observation ends with the design it runs.
    assert_eq!(&obs_a[0][OBSERVATION_LEN - 7..], drawn);
    // The same seed: the same design and episode; the next unseeded reset draws anew.
    let (obs_b, steps_b) = play(&mut env, 7, 4);
    assert_eq!((obs_a, &steps_a), (obs_b, &steps_b));
    assert_eq!(env.stiffness(), drawn);
    let mut obs = vec![0.0; OBSERVATION_LEN];
    env.reset(None, None, None, &mut obs).unwrap();
    assert_ne!(env.stiffness(), drawn);

    for (k, r) in steps_a.iter().enumerate() {
        assert!((r.reward - r.terms.iter().sum::<f64>()).abs() < 1e-12, "{r:?}");
        assert!(r.error.is_none() && !r.terminated && r.forward_mm.is_finite(), "{r:?}");
        // Truncated at the step limit, where surviving counts as success.
        assert_eq!(r.truncated, k == 3);
        assert_eq!(r.success, k == 3);
    }
    let episode = env.episode();
    assert_eq!(episode.length, 0, "the unseeded reset started another");
    assert_eq!(env.goal_mm(), [0.0; 3]);
}

#[test]
fn bad_designs_goals_and_actions_are_refused_by_name() {
    let mut env = Env::new(config(3)).unwrap();
    let mut obs = vec![0.0; OBSERVATION_LEN];
    let mut bad = HAND_WALK_DESIGN;
    bad[4] = 50.0;
    let e = env.reset(None, Some(&bad), None, &mut obs).unwrap_err().to_string();
    assert!(e.contains("displacement_mm") && e.contains("[2, 8]"), "{e}");
    let e = env.reset(None, Some(&HAND_WALK_DESIGN[..6]), None, &mut obs).unwrap_err().to_string();
    assert!(e.contains("give 7") && e.contains("motor_speed_mm_s"), "{e}");
    let e = env.design_distribution(bad.to_vec(), vec![0.0; 7], vec![0.0; 21]).unwrap_err().to_string();
    assert!(e.contains("displacement_mm"), "{e}");
    let gain = env.design_distribution(HAND_WALK_DESIGN.to_vec(), vec![0.0; 7], vec![0.1; 21]).unwrap();
    assert!(env.set_design(gain).unwrap_err().to_string().contains("no goal"));
    // A stiffness distribution of the reach tasks is not this task's design.
    let reach = reconf_envs::DesignDistribution::new(vec![1.0; 7], vec![0.0; 7], vec![0.0; 21]).unwrap();
    assert!(env.set_design(reach).is_err());
    assert!(env.reset(None, None, Some([0.0, 0.0, 1.0]), &mut obs).unwrap_err().to_string().contains("no goal"));
    env.reset(None, Some(&HAND_WALK_DESIGN), None, &mut obs).unwrap();
    assert!(env.step(&[0.0; 3], &mut obs).is_err());
    assert!(env.step(&[f64::NAN, 0.0, 0.0, 0.0], &mut obs).is_err());
    let json = r#"{"task": "locomotion", "max_stepz": 3}"#;
    let e = serde_json::from_str::<TaskConfig>(json).unwrap_err().to_string();
    assert!(e.contains("max_stepz"), "{e}");
    let e = Env::new(config(0)).unwrap_err();
    assert!(matches!(e, reconf_envs::EnvError::Robot(reconf_robot::RobotError::Invalid(_))), "{e:?}");
}

#[test]
fn the_locomotion_batch_equals_single_envs() {
    let (n, seed) = (2, 30);
    let config = config(3);
    let spread: Vec<f64> = DESIGN_BOUNDS.iter().map(|[lo, hi]| 0.2 * (hi - lo)).collect();
    let mut batch = Batch::new(&config, n).unwrap();
    let design = batch.slots()[0].env.design_distribution(HAND_WALK_DESIGN.to_vec(), spread, vec![0.0; 21]).unwrap();
    batch.set_design(&design).unwrap();
    batch.reset(Some(seed)).unwrap();
    let mut singles: Vec<Env> = (0..n).map(|_| Env::new(config.clone()).unwrap()).collect();
    let mut obs = vec![vec![0.0; OBSERVATION_LEN]; n];
    for (i, e) in singles.iter_mut().enumerate() {
        e.set_design(design.clone()).unwrap();
        e.reset(Some(seed + i as u64), None, None, &mut obs[i]).unwrap();
        assert_eq!(obs[i], batch.slots()[i].obs);
    }
    let mut ends = 0;
    for k in 0..5 {
        let actions: Vec<f64> = (0..n).flat_map(|i| action(k, i)).collect();
        batch.step(&actions).unwrap();
        for (i, e) in singles.iter_mut().enumerate() {
            let r = e.step(&actions[4 * i..4 * i + 4], &mut obs[i]).unwrap();
            let s = &batch.slots()[i];
            assert_eq!(r, s.result, "env {i} step {k}");
            if r.truncated {
                ends += 1;
                assert!(s.done && s.final_obs == obs[i]);
                assert_eq!((s.end.ret, s.end.length), (e.episode().ret, 3));
                assert_eq!(s.end.final_forward_mm, r.forward_mm);
                assert_eq!(s.end.stiffness, e.stiffness());
                e.reset(None, None, None, &mut obs[i]).unwrap();
            }
            assert_eq!(obs[i], s.obs, "env {i} step {k}");
        }
    }
    assert_eq!(ends, n);
}
