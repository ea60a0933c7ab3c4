//! Behaviour the thesis states: tension-only tendons (section 4.3), the slant / bend /
//! collapse of Fig. 4.8 and the stiffness-directed slant of Fig. 4.9; bad input refused.

use reconf_origami::geometry::alternating_stack;
use reconf_sim::{Payload, Sim, SimConfig, SimError};

mod common;
use common::settle_at;

fn settled(n: usize, s: &[f64], d: [f64; 3], gravity: bool) -> Sim {
    let mut config = SimConfig::new(alternating_stack(n, 0.05).expect("stack"));
    config.gravity = gravity;
    let mut sim = Sim::new(config).expect("sim");
    sim.reset(s).expect("reset");
    assert!(settle_at(&mut sim, d));
    sim
}

#[test]
fn slack_tendons_carry_no_tension_and_never_push() {
    let sim = settled(1, &[1.0; 3], [6e-3, 0.0, 0.0], false);
    let st = sim.state();
    assert!(st.tensions_n[0] > 70.0, "the pulled tendon holds the SVJ's buckling load: {}", st.tensions_n[0]);
    // The unpulled sides stay straight, at their rope limits: their tendons are at their
    // commanded (rest) lengths and carry nothing (within the limit's 1e-9 m tolerance).
    assert!(st.tensions_n[1] < 1e-3 && st.tensions_n[2] < 1e-3, "{:?}", st.tensions_n);
    // Releasing: the command goes back to zero and the tendon goes slack.
    let mut sim = sim;
    sim.set_command([0.0; 3]).expect("command");
    for _ in 0..30 {
        sim.control_step().expect("stable");
        assert!(sim.state().tensions_n.iter().all(|t| *t >= 0.0));
    }
    assert!(sim.state().tensions_n[0] < 1.0, "released tendon still pulls {}", sim.state().tensions_n[0]);
}

#[test]
fn one_two_three_tendons_slant_bend_and_collapse_a_module() {
    // Fig. 4.8: equal stiffness 1 N·m/rad.
    let rest_z = settled(1, &[1.0; 3], [0.0; 3], false).state().end_effector_m.z;
    let slant = settled(1, &[1.0; 3], [8e-3, 0.0, 0.0], false);
    let bend = settled(1, &[1.0; 3], [8e-3, 8e-3, 0.0], false);
    let collapse = settled(1, &[1.0; 3], [8e-3, 8e-3, 8e-3], false);
    let tilt = |s: &Sim| s.state().modules[0].pose.rotation[(2, 2)].acos();
    let (ps, pb, pc) = (slant.state().end_effector_m, bend.state().end_effector_m, collapse.state().end_effector_m);
    assert!(tilt(&slant) > 0.05 && tilt(&bend) > 0.05, "slant and bend tilt the top plate");
    assert!(tilt(&collapse) < 1e-3, "collapse stays level: {}", tilt(&collapse));
    assert!((pc.x.hypot(pc.y)) < 1e-4 && pc.z < rest_z - 2e-3, "collapse moves straight down: {pc:?} from {rest_z}");
    // Bend tilts about the side between the two pulled tendons: away from slant's direction.
    assert!(ps.xy().normalize().dot(&pb.xy().normalize()) < 0.95);
}

#[test]
fn stiffness_decides_which_module_slants() {
    // Fig. 4.9: S1 / S2 on the first joints of the bottom / top module, tendon 1 pulled.
    let tilt_of = |s1: f64, s2: f64| {
        let s = [s1, 1.0, 1.0, s2, 1.0, 1.0];
        let sim = settled(2, &s, [10e-3, 0.0, 0.0], false);
        let m = &sim.state().modules;
        let bottom = m[0].pose.rotation[(2, 2)].acos();
        let top = (m[0].pose.rotation.transpose() * m[1].pose.rotation)[(2, 2)].acos();
        (bottom, top)
    };
    let (b1, t1) = tilt_of(2.5, 0.5);
    let (b2, t2) = tilt_of(0.5, 2.5);
    let (b3, t3) = tilt_of(1.0, 1.0);
    assert!(t1 > 3.0 * b1, "S1 = 2.5, S2 = 0.5: the top module slants ({b1}, {t1})");
    assert!(b2 > 3.0 * t2, "S1 = 0.5, S2 = 2.5: the bottom module slants ({b2}, {t2})");
    assert!((b3 - t3).abs() < 0.3 * b3.max(t3), "equal stiffness: about equal slants ({b3}, {t3})");
}

#[test]
fn a_payload_under_gravity_bends_a_soft_stack_and_stays_bounded() {
    let mut config = SimConfig::new(alternating_stack(2, 0.05).expect("stack"));
    config.payload = Some(Payload::THESIS);
    let mut sim = Sim::new(config).expect("sim");
    sim.reset(&[0.4; 6]).expect("reset");
    let z0 = sim.state().end_effector_m.z;
    for _ in 0..50 {
        sim.control_step().expect("stable");
    }
    let st = sim.state();
    assert!(st.end_effector_m.z <= z0 + 1e-6, "the payload cannot lift the stack");
    assert!(st.link_drift_m < 1e-4, "verticals hold: {} m", st.link_drift_m);
}

#[test]
fn bad_input_is_an_error_not_a_panic() {
    let mut sim = Sim::new(SimConfig::new(alternating_stack(2, 0.05).expect("stack"))).expect("sim");
    assert!(matches!(sim.reset(&[1.0; 5]), Err(SimError::InvalidParameter(_))));
    assert!(matches!(sim.reset(&[1.0, 1.0, 1.0, 1.0, 1.0, f64::NAN]), Err(SimError::InvalidParameter(_))));
    assert!(matches!(sim.reset(&[-1.0; 6]), Err(SimError::InvalidParameter(_))));
    assert!(matches!(sim.set_command([-1e-3, 0.0, 0.0]), Err(SimError::InvalidParameter(_))));
    assert!(matches!(sim.set_command([1.0, 0.0, 0.0]), Err(SimError::InvalidParameter(_))));
    let mut config = SimConfig::new(alternating_stack(1, 0.05).expect("stack"));
    config.masses[0].plate_mass_kg = 0.0;
    assert!(matches!(Sim::new(config), Err(SimError::InvalidParameter(_))));
    assert!(matches!(Sim::new(SimConfig::new(Vec::new())), Err(SimError::InvalidParameter(_))));
}

#[test]
fn a_sim_can_move_to_another_thread() {
    fn assert_send<T: Send>() {}
    assert_send::<Sim>();
}

#[test]
fn settles_under_gravity_too() {
    // The bodies keep a small reported velocity under gravity once the poses stop changing;
    // settling is judged on the motion.
    let sim = settled(2, &[2.5, 1.0, 1.0, 0.5, 1.0, 1.0], [10e-3, 0.0, 0.0], true);
    assert!(sim.state().max_motion_m_s < 1e-5);
}

#[test]
fn the_mjcf_peer_model_has_the_thesis_topology() {
    let config = SimConfig::new(alternating_stack(2, 0.0).expect("stack"));
    let xml = reconf_sim::mjcf::mjcf(&config, &[1.0; 6], &reconf_sim::mjcf::MjcfOptions::default()).expect("mjcf");
    // Per module: 3 verticals, 3 diagonals of 2 halves, 1 plate; 5 loop closures.
    assert_eq!(xml.matches("<body ").count(), 2 * 10);
    assert_eq!(xml.matches("<body ").count(), xml.matches("</body>").count());
    assert_eq!(xml.matches("<connect ").count(), 2 * 5);
    assert_eq!(xml.matches("<spatial ").count(), 3);
    // Tension only: the actuators' force range ends at zero.
    assert_eq!(xml.matches("forcerange=\"-400 0\"").count(), 3);
    assert!(matches!(
        reconf_sim::mjcf::mjcf(&config, &[1.0; 5], &reconf_sim::mjcf::MjcfOptions::default()),
        Err(SimError::InvalidParameter(_))
    ));
}

#[test]
fn a_cylinder_in_the_way_deflects_the_stack_and_is_not_passed_through() {
    use reconf_origami::collision::{DEFAULT_LINK_RADIUS, Obstacle, part_distances};
    let post =
        Obstacle::Cylinder { centre: [-0.030, 0.0, 0.100], radius: 0.010, half_height: 0.030, euler_xyz: [0.0; 3] };
    let modules = alternating_stack(2, 0.05).expect("stack");
    let run = |with_post: bool| {
        let mut config = SimConfig::new(modules.clone());
        config.gravity = false;
        if with_post {
            config.obstacles.push(post);
        }
        let mut sim = Sim::new(config).expect("sim");
        sim.reset(&[1.0; 6]).expect("reset");
        assert!(settle_at(&mut sim, [30e-3, 0.0, 0.0]));
        sim
    };
    let free = run(false);
    // Unobstructed, the stack passes through where the post would be.
    let through = part_distances(&modules, &free.state().shapes, &[post], DEFAULT_LINK_RADIUS).expect("distances");
    assert!(through.iter().any(|d| d.distance <= 0.0));
    let held = run(true);
    assert!(held.state().contacts > 0, "the stack leans on the post");
    let moved = (held.state().end_effector_m - free.state().end_effector_m).norm();
    assert!(moved > 2e-3, "the post deflects the top by {moved} m");
    // With it, nothing sinks into the post by more than the contact solver's slop.
    let d = part_distances(&modules, &held.state().shapes, &[post], DEFAULT_LINK_RADIUS).expect("distances");
    let deepest = d.iter().map(|p| p.distance).fold(f64::INFINITY, f64::min);
    assert!(deepest > -0.5e-3, "penetration {deepest} m");
}

#[test]
fn command_limits_are_the_minimum_energy_models_reach() {
    let modules = alternating_stack(3, 0.05).expect("stack");
    let sim = Sim::new(SimConfig::new(modules.clone())).expect("sim");
    let reach = reconf_origami::ThreeTendonSolver::try_new(modules).expect("solver").reach();
    for i in 0..3 {
        assert!((sim.command_limit()[i] - reach[i]).abs() < 1e-9, "{:?} vs {reach:?}", sim.command_limit());
    }
}

#[test]
fn a_payload_can_be_mounted_per_run() {
    let run = |build_with: bool, mount: Option<Option<Payload>>| {
        let mut config = SimConfig::new(alternating_stack(2, 0.05).expect("stack"));
        config.payload = build_with.then_some(Payload::THESIS);
        let mut sim = Sim::new(config).expect("sim");
        if let Some(p) = mount {
            sim.set_payload(p).expect("payload");
        }
        sim.reset(&[0.5; 6]).expect("reset");
        for _ in 0..30 {
            sim.set_command([3e-3, 1e-3, 0.0]).expect("command");
            sim.control_step().expect("stable");
        }
        sim.state().end_effector_m
    };
    let built = run(true, None);
    let mounted = run(false, Some(Some(Payload::THESIS)));
    assert!((built - mounted).norm() < 1e-9, "{built:?} vs {mounted:?}");
    let bare = run(false, None);
    let removed = run(true, Some(None));
    assert!((bare - removed).norm() < 1e-9, "{bare:?} vs {removed:?}");
    assert!((built - bare).norm() > 1e-4, "the payload weighs the stack down");
    let mut sim = Sim::new(SimConfig::new(alternating_stack(1, 0.05).expect("stack"))).expect("sim");
    assert!(sim.set_payload(Some(Payload { mass_kg: -1.0, ..Payload::THESIS })).is_err());
}
