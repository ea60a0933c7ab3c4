//! Gaits (thesis section 2.4.3) and the bistable tuning procedure (section 3.2.1) on the
//! simulated plant.

mod common;

use common::Rig;
use reconf_control::controller::SMB_HEATER;
use reconf_control::sequencer::cycle_s;
use reconf_protocol::{
    Command, CommandError, Gait, GaitParams, HeaterState, SequencerState, TuneParams, TuneStep, legs, motor,
};

fn targets(rig: &Rig) -> [f32; 5] {
    core::array::from_fn(|i| rig.ctl.motors()[i].telemetry().target_m)
}

#[test]
fn walking_alternates_the_diagonal_pairs() {
    let mut rig = Rig::armed();
    let d = 0.008;
    rig.send(Command::Gait(GaitParams {
        gait: Gait::Walk,
        cycles: 2,
        displacement_m: d,
        body_displacement_m: 0.0,
        speed_m_s: 0.0186,
        legs: legs::ALL,
    }))
    .expect("start");
    assert_eq!(rig.send(Command::MotorMove { channel: 0, position_m: 0.01, speed_m_s: 0.01 }), Err(CommandError::Busy));
    rig.run_ms(200);
    assert_eq!(targets(&rig), [0.0, d, d, 0.0, 0.0], "FR + RL swing first");
    // Mid-swing the pair is pulling in.
    assert!(rig.ctl.motors()[motor::FR as usize].position_m() > 0.002);
    rig.run_ms(450);
    assert_eq!(targets(&rig), [0.0, 0.0, 0.0, 0.0, 0.0], "FR + RL released");
    rig.run_ms(450);
    assert_eq!(targets(&rig), [d, 0.0, 0.0, d, 0.0], "FL + RR swing");
    assert!(matches!(rig.ctl.telemetry().sequencer, SequencerState::Gait { gait: Gait::Walk, cycle: 0, phase: 2 }));
    let left = (2.0 * cycle_s(Gait::Walk) * 1000.0) as u64 - 1100 + 30;
    rig.run_ms(left);
    assert_eq!(rig.ctl.telemetry().sequencer, SequencerState::Finished);
    assert!((cycle_s(Gait::Walk) - 1.8).abs() < 1e-6);
}

#[test]
fn crawling_bends_all_legs_and_inching_starts_with_body_and_rear_legs() {
    let mut rig = Rig::armed();
    rig.send(Command::Gait(GaitParams {
        gait: Gait::Crawl,
        cycles: 1,
        displacement_m: 0.03,
        body_displacement_m: 0.0,
        speed_m_s: 0.0423,
        legs: legs::ALL,
    }))
    .expect("start");
    rig.run_ms(100);
    assert_eq!(targets(&rig), [0.03, 0.03, 0.03, 0.03, 0.0]);
    rig.run_ms(800);
    assert_eq!(targets(&rig), [0.0; 5]);
    assert!((cycle_s(Gait::Crawl) - 1.8).abs() < 1e-6);
    rig.run_ms(1000);
    assert_eq!(rig.ctl.telemetry().sequencer, SequencerState::Finished);

    let inch = |body_displacement_m| {
        Command::Gait(GaitParams {
            gait: Gait::Inch,
            cycles: 1,
            displacement_m: 0.02,
            body_displacement_m,
            speed_m_s: 0.02,
            legs: legs::ALL,
        })
    };
    // Inching pulls the body motor: it needs its own displacement, and a sane one.
    for bad in [0.0, -0.01, f32::NAN, 1.0] {
        assert_eq!(rig.send(inch(bad)), Err(CommandError::OutOfRange), "body displacement {bad}");
    }
    rig.send(inch(0.045)).expect("start");
    rig.run_ms(100);
    assert_eq!(targets(&rig), [0.0, 0.0, 0.02, 0.02, 0.045], "rear legs collapse, the body contracts further");
    rig.run_ms(2900);
    assert_eq!(targets(&rig), [0.0, 0.0, 0.0, 0.0, 0.045], "rear legs released at t = 2.9 s");
    rig.run_ms(1200);
    assert_eq!(targets(&rig), [0.02, 0.02, 0.0, 0.0, 0.0], "front legs in, body released at 4.1 s");
}

#[test]
fn a_leg_mask_moves_one_side_only_and_the_body_always() {
    let mut rig = Rig::armed();
    let d = 0.01;
    rig.send(Command::Gait(GaitParams {
        gait: Gait::Crawl,
        cycles: 1,
        displacement_m: d,
        body_displacement_m: 0.0,
        speed_m_s: 0.0423,
        legs: legs::LEFT,
    }))
    .expect("start");
    rig.run_ms(100);
    assert_eq!(targets(&rig), [d, 0.0, d, 0.0, 0.0], "only FL and RL bend");
    rig.run_ms(1800);
    assert_eq!(rig.ctl.telemetry().sequencer, SequencerState::Finished);

    rig.send(Command::Gait(GaitParams {
        gait: Gait::Inch,
        cycles: 1,
        displacement_m: d,
        body_displacement_m: d,
        speed_m_s: 0.02,
        legs: legs::RIGHT,
    }))
    .expect("start");
    rig.run_ms(100);
    assert_eq!(targets(&rig), [0.0, 0.0, 0.0, d, d], "RR and the body; RL is masked");
    for mask in [0, 0b1_0000, 0xff] {
        rig.send(Command::Abort).expect("abort");
        let r = rig.send(Command::Gait(GaitParams {
            gait: Gait::Walk,
            cycles: 1,
            displacement_m: d,
            body_displacement_m: 0.0,
            speed_m_s: 0.02,
            legs: mask,
        }));
        assert_eq!(r, Err(CommandError::OutOfRange), "mask {mask:#b}");
    }
}

#[test]
fn bad_gait_parameters_are_refused() {
    let mut rig = Rig::armed();
    for (cycles, d, v) in [(0, 0.01, 0.02), (1, 0.5, 0.02), (1, 0.01, 0.0), (1, -0.01, 0.02), (1, f32::NAN, 0.02)] {
        let r = rig.send(Command::Gait(GaitParams {
            gait: Gait::Walk,
            cycles,
            displacement_m: d,
            body_displacement_m: 0.0,
            speed_m_s: v,
            legs: legs::ALL,
        }));
        assert_eq!(r, Err(CommandError::OutOfRange));
    }
    // A walk ignores the body's displacement, but not garbage in it.
    for body in [f32::NAN, -0.01] {
        let walk = Command::Gait(GaitParams {
            gait: Gait::Walk,
            cycles: 1,
            displacement_m: 0.01,
            body_displacement_m: body,
            speed_m_s: 0.02,
            legs: legs::ALL,
        });
        assert_eq!(rig.send(walk), Err(CommandError::OutOfRange), "body displacement {body}");
    }
}

/// The crawler's second module (section 3.4.3): -30 deg, 25 mm, with short heating for a test.
fn crawler_tuning() -> TuneParams {
    TuneParams {
        theta_in_rad: (-30.0_f32).to_radians(),
        lc_m: 0.025,
        heater_channel: SMB_HEATER,
        heat_s: 2.0,
        hold_s: 1.5,
    }
}

#[test]
fn the_host_keeps_joints_soft_during_a_gait_but_not_during_tuning() {
    use reconf_protocol::HeaterMode;
    let mut rig = Rig::armed();
    rig.send(Command::Heater { channel: 2, mode: HeaterMode::Soften, lease_ms: 1000 }).expect("soften");
    rig.run_ms(100);
    rig.send(Command::Gait(GaitParams {
        gait: Gait::Walk,
        cycles: 1,
        displacement_m: 0.005,
        body_displacement_m: 0.0,
        speed_m_s: 0.0186,
        legs: legs::ALL,
    }))
    .expect("start");
    // Section 2.4.3 holds the moving joint soft with a small current while the legs move.
    rig.send(Command::Heater { channel: 2, mode: HeaterMode::Hold, lease_ms: 1000 }).expect("hold during a gait");
    rig.run_ms(100);
    assert!(rig.ctl.heaters()[2].is_on());
    rig.send(Command::Abort).expect("abort");
    let params = crawler_tuning();
    rig.send(Command::TuneBistable(params)).expect("start tuning");
    assert_eq!(
        rig.send(Command::Heater { channel: 0, mode: HeaterMode::Soften, lease_ms: 1000 }),
        Err(CommandError::Busy),
        "the tuning procedure owns the heaters"
    );
}

#[test]
fn tuning_runs_the_procedure_in_order() {
    let mut rig = Rig::armed();
    let params = crawler_tuning();
    rig.send(Command::TuneBistable(params)).expect("start");
    let mut seen = Vec::new();
    let mut heat_energy = 0.0;
    let mut heater_on_outside_heat = false;
    let finished = rig.run_until(60_000, |r| {
        let t = r.ctl.clone().telemetry();
        if let SequencerState::Tuning(step) = t.sequencer {
            if seen.last() != Some(&step) {
                seen.push(step);
            }
            let duty = r.outputs.heater_duty[SMB_HEATER as usize];
            if step == TuneStep::Heat {
                heat_energy += duty * r.ctl.heaters()[SMB_HEATER as usize].config().full_power_w() * 0.01;
            } else if duty > 0.0 {
                heater_on_outside_heat = true;
            }
        }
        t.sequencer == SequencerState::Finished
    });
    assert!(finished, "tuning did not finish: {seen:?}");
    assert_eq!(
        seen,
        [
            TuneStep::SlackSpring,
            TuneStep::Bend,
            TuneStep::Heat,
            TuneStep::HoldCooling,
            TuneStep::Release,
            TuneStep::SetCableLength
        ]
    );
    assert!(!heater_on_outside_heat);
    // 10 V over 9 ohm for 2 s: 22.2 J.
    assert!((heat_energy - 22.2).abs() < 0.5, "{heat_energy}");
    let m3 = rig.ctl.motors()[motor::M3 as usize].position_m();
    assert!((m3 - (0.048 - 0.025)).abs() < 0.0005, "M3 at {m3}");
    let m1 = rig.ctl.motors()[motor::M1 as usize].position_m();
    assert!(m1.abs() < 0.0005, "bend cable released, M1 at {m1}");
    assert_eq!(rig.ctl.heaters()[SMB_HEATER as usize].telemetry().state, HeaterState::Cooling);
    // The thesis's numbers: 200 s heating fits the SMB channel's limit; 10 V / 9 ohm for 200 s
    // is about 2.2 kJ.
    let smb = rig.ctl.heaters()[SMB_HEATER as usize].config();
    assert!(smb.max_soften_s >= 200.0);
    assert!((smb.soften_duty() * smb.full_power_w() * 200.0 - 2222.2).abs() < 1.0);
}

#[test]
fn tuning_parameters_are_checked() {
    let mut rig = Rig::armed();
    let ok = TuneParams { theta_in_rad: 0.5, lc_m: 0.02, heater_channel: SMB_HEATER, heat_s: 200.0, hold_s: 320.0 };
    for bad in [
        TuneParams { theta_in_rad: 170.0_f32.to_radians(), ..ok },
        TuneParams { lc_m: 0.005, ..ok },
        TuneParams { lc_m: 0.041, ..ok },
        TuneParams { heat_s: 400.0, ..ok },
        TuneParams { heat_s: 0.0, ..ok },
        TuneParams { hold_s: -1.0, ..ok },
        TuneParams { heater_channel: 9, ..ok },
    ] {
        assert_eq!(rig.send(Command::TuneBistable(bad)), Err(CommandError::OutOfRange), "{bad:?}");
    }
    rig.send(Command::TuneBistable(ok)).expect("thesis values are accepted");
    rig.run_ms(500);
    rig.send(Command::Abort).expect("abort");
    rig.tick();
    assert_eq!(rig.ctl.telemetry().sequencer, SequencerState::Aborted);
}
