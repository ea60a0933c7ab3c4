//! Property test: no command sequence makes a heater exceed its on-time, energy or duty
//! limits, reheat during cool-down, or stay on past its lease. The observer below judges the
//! controller's outputs only, with its own bookkeeping.

mod common;

use common::Rig;
use proptest::prelude::*;
use reconf_control::heater::HeaterConfig;
use reconf_protocol::{Command, HeaterMode, N_HEATERS};

#[derive(Debug, Clone)]
enum Action {
    Heater {
        channel: u8,
        mode: HeaterMode,
        lease_ms: u32,
    },
    /// The same heater command every `every_ms` for `total_ms` (a host renewing its lease).
    Sustain {
        channel: u8,
        mode: HeaterMode,
        lease_ms: u32,
        every_ms: u64,
        total_ms: u64,
    },
    Arm,
    AllOff,
    Abort,
    /// Host silence (no heartbeats) for this long.
    Silence(u64),
    Wait(u64),
}

fn mode() -> impl Strategy<Value = HeaterMode> {
    prop_oneof![Just(HeaterMode::Off), Just(HeaterMode::Soften), Just(HeaterMode::Hold)]
}

fn action() -> impl Strategy<Value = Action> {
    prop_oneof![
        4 => (0u8..5, mode(), 0u32..2500).prop_map(|(channel, mode, lease_ms)| Action::Heater { channel, mode, lease_ms }),
        3 => (0u8..4, mode(), 0u32..2500, 50u64..1500, 0u64..60_000).prop_map(
            |(channel, mode, lease_ms, every_ms, total_ms)| Action::Sustain { channel, mode, lease_ms, every_ms, total_ms }),
        2 => Just(Action::Arm),
        1 => Just(Action::AllOff),
        1 => Just(Action::Abort),
        1 => (0u64..1500).prop_map(Action::Silence),
        2 => (0u64..5000).prop_map(Action::Wait),
    ]
}

#[derive(Debug, Default, Clone, Copy)]
struct Run {
    start_s: f64,
    on_s: f64,
    energy_j: f64,
}

struct Observer {
    configs: [HeaterConfig; N_HEATERS],
    lease_until_s: [f64; N_HEATERS],
    soften: [Option<Run>; N_HEATERS],
    hold: [Option<Run>; N_HEATERS],
    last_soften_end_s: [Option<f64>; N_HEATERS],
}

impl Observer {
    fn accepted(&mut self, command: &Command, now_s: f64) {
        match *command {
            Command::Heater { channel, mode, lease_ms } => {
                let ch = usize::from(channel);
                self.lease_until_s[ch] = match mode {
                    HeaterMode::Off => now_s,
                    _ => now_s + f64::from(lease_ms) / 1000.0,
                };
            }
            Command::AllOff | Command::Shutdown => self.lease_until_s = [now_s; N_HEATERS],
            _ => {}
        }
    }

    /// `duty[ch]` is applied over `[now_s, now_s + period_s)`.
    #[allow(clippy::needless_range_loop, reason = "indexes several per-channel arrays")]
    fn check(&mut self, duty: &[f32; N_HEATERS], now_s: f64, period_s: f64) -> Result<(), String> {
        for ch in 0..N_HEATERS {
            let c = &self.configs[ch];
            let d = duty[ch];
            let tol = 1e-6;
            if d > 0.0 && now_s + period_s > self.lease_until_s[ch] + tol {
                return Err(format!("heater {ch} on at {now_s:.3} s past its lease {:.3} s", self.lease_until_s[ch]));
            }
            let power = f64::from(d) * f64::from(c.full_power_w());
            let soften = d > 0.0 && (d - c.soften_duty()).abs() < 1e-7;
            let hold = d > 0.0 && !soften;
            if hold && d > c.hold_duty_cap + 1e-7 {
                return Err(format!("heater {ch} holding at duty {d} above the cap"));
            }
            if soften {
                let run = self.soften[ch].get_or_insert_with(|| Run { start_s: now_s, ..Run::default() });
                if run.start_s == now_s
                    && let Some(end) = self.last_soften_end_s[ch]
                    && now_s - end < f64::from(c.cooldown_s) - tol
                {
                    return Err(format!("heater {ch} reheated {:.3} s after softening", now_s - end));
                }
                run.on_s += period_s;
                run.energy_j += power * period_s;
                if run.on_s > f64::from(c.max_soften_s) + tol
                    || run.energy_j > f64::from(c.soften_energy_budget_j) + 1e-3
                {
                    return Err(format!("heater {ch} soften phase {run:?} over its limits"));
                }
            } else if let Some(_run) = self.soften[ch].take() {
                self.last_soften_end_s[ch] = Some(now_s);
            }
            if hold {
                let run = self.hold[ch].get_or_insert_with(|| Run { start_s: now_s, ..Run::default() });
                run.on_s += period_s;
                run.energy_j += power * period_s;
                if run.on_s > f64::from(c.max_hold_s) + tol || run.energy_j > f64::from(c.hold_energy_budget_j) + 1e-3 {
                    return Err(format!("heater {ch} hold phase {run:?} over its limits"));
                }
            } else {
                self.hold[ch] = None;
            }
        }
        Ok(())
    }
}

fn run_actions(actions: &[Action]) -> Result<(), String> {
    let mut rig = Rig::new();
    // Short limits so that random sequences reach them.
    let mut config = *rig.ctl.config();
    for h in &mut config.heaters {
        h.max_soften_s = h.max_soften_s.min(8.0);
        h.max_hold_s = 12.0;
        h.cooldown_s = 3.0;
    }
    config.heaters[1].soften_energy_budget_j = 10.0;
    config.heaters[2].hold_energy_budget_j = 0.2;
    config.heaters[2].hold_current_a = 0.5; // above the cap: the cap must bind
    rig = Rig::with_config(config);
    let period_s = rig.period_us as f64 * 1e-6;
    let mut obs = Observer {
        configs: config.heaters,
        lease_until_s: [0.0; N_HEATERS],
        soften: [None; N_HEATERS],
        hold: [None; N_HEATERS],
        last_soften_end_s: [None; N_HEATERS],
    };
    let send = |rig: &mut Rig, obs: &mut Observer, cmd: Command| {
        let now_s = rig.now.as_us() as f64 * 1e-6;
        if rig.send(cmd).is_ok() {
            obs.accepted(&cmd, now_s);
        }
    };
    let step = |rig: &mut Rig, obs: &mut Observer| -> Result<(), String> {
        let now_s = rig.now.as_us() as f64 * 1e-6;
        rig.tick();
        if !rig.ctl.is_armed() && rig.outputs.heater_duty.iter().any(|&d| d != 0.0) {
            return Err("output on while disarmed".into());
        }
        obs.check(&rig.outputs.heater_duty, now_s, period_s)
    };
    for a in actions {
        match *a {
            Action::Heater { channel, mode, lease_ms } => {
                send(&mut rig, &mut obs, Command::Heater { channel, mode, lease_ms });
                step(&mut rig, &mut obs)?;
            }
            Action::Sustain { channel, mode, lease_ms, every_ms, total_ms } => {
                let until = rig.now.plus_us(total_ms * 1000);
                let mut next = rig.now;
                while rig.now < until {
                    if rig.now >= next {
                        send(&mut rig, &mut obs, Command::Heater { channel, mode, lease_ms });
                        next = rig.now.plus_us(every_ms * 1000);
                    }
                    step(&mut rig, &mut obs)?;
                }
            }
            Action::Arm => send(&mut rig, &mut obs, Command::Arm),
            Action::AllOff => send(&mut rig, &mut obs, Command::AllOff),
            Action::Abort => send(&mut rig, &mut obs, Command::Abort),
            Action::Silence(ms) | Action::Wait(ms) => {
                let hb = rig.heartbeat_ms;
                if matches!(a, Action::Silence(_)) {
                    rig.heartbeat_ms = None;
                }
                let until = rig.now.plus_us(ms * 1000);
                while rig.now < until {
                    step(&mut rig, &mut obs)?;
                }
                rig.heartbeat_ms = hb;
            }
        }
    }
    Ok(())
}

proptest! {
    #![proptest_config(ProptestConfig {
        cases: 192,
        rng_seed: proptest::test_runner::RngSeed::Fixed(2),
        ..ProptestConfig::default()
    })]

    #[test]
    fn no_command_sequence_breaks_the_heater_limits(
        actions in proptest::collection::vec(action(), 1..40)
    ) {
        let mut all = vec![Action::Arm];
        all.extend(actions);
        if let Err(e) = run_actions(&all) {
            return Err(TestCaseError::fail(e));
        }
    }
}

/// The observer itself must catch a violation: feed it a hand-made bad output.
#[test]
fn observer_catches_violations() {
    let c = HeaterConfig::svj();
    let mut obs = Observer {
        configs: [c; N_HEATERS],
        lease_until_s: [1.0; N_HEATERS],
        soften: [None; N_HEATERS],
        hold: [None; N_HEATERS],
        last_soften_end_s: [None; N_HEATERS],
    };
    assert!(obs.check(&[c.soften_duty(), 0.0, 0.0, 0.0], 0.995, 0.01).is_err(), "past lease");
    assert!(obs.check(&[0.0, 0.5, 0.0, 0.0], 0.0, 0.01).is_err(), "over the hold cap");
}

/// A renewed soften phase stops at the on-time limit and then refuses to reheat until cooled.
#[test]
fn sustained_softening_stops_at_its_limit() {
    let mut rig = Rig::armed();
    let mut t_on = 0.0;
    for _ in 0..4000 {
        let _ = rig.send(Command::Heater { channel: 0, mode: HeaterMode::Soften, lease_ms: 1000 });
        rig.tick();
        if rig.outputs.heater_duty[0] > 0.0 {
            t_on += 0.01;
        }
    }
    let c = HeaterConfig::svj();
    assert!(t_on <= c.max_soften_s + 1e-3, "{t_on}");
    let e = c.soften_duty() * c.full_power_w() * t_on;
    assert!(e <= c.soften_energy_budget_j);
    assert!(t_on > 25.0, "the 30 s / 75 J limits allow 25.8 s at 2.9 W; got {t_on}");
}

/// A heater switch stuck on (heating at duty 0) is caught through the thermistor: the
/// temperature rises while the output is off.
#[test]
fn a_stuck_heater_is_caught_through_its_thermistor() {
    use reconf_control::heater::ThermalConfig;
    use reconf_protocol::{Fault, PlantFault};
    let mut config = reconf_control::ControllerConfig::standard(reconf_protocol::Board::Emulated, [0, 1, 0]);
    for h in &mut config.heaters {
        h.thermal = Some(ThermalConfig { max_temperature_c: 90.0, min_rise_c: 3.0, rise_window_s: 5.0 });
    }
    let mut rig = Rig::with_config(config);
    rig.send(Command::Arm).expect("arm");
    rig.run_ms(500);
    rig.plant.inject(PlantFault::StuckHeater { channel: 2 });
    let t0 = rig.now;
    assert!(rig.run_until(20_000, |r| r.ctl.fault().is_some()));
    assert_eq!(rig.ctl.fault(), Some(Fault::ThermalRunaway { channel: 2 }));
    let s = rig.now.s_since(t0);
    eprintln!("stuck heater: {:?} after {s:.2} s", rig.ctl.fault());
    // 12 V on 3.1 ohm (46 W) into the simulated joint: 3 degrees within a second or two.
    assert!(s < 3.0, "{s} s");
    assert_eq!(rig.outputs, reconf_control::Outputs::OFF);
    // Without a sensor (the bare board) nothing can see it: the thermal fuse is the protection.
    let mut rig = Rig::armed();
    rig.plant.inject(PlantFault::StuckHeater { channel: 2 });
    rig.run_ms(3000);
    assert_eq!(rig.ctl.fault(), None);
}

/// A channel configured past its limits latches a fault that arming cannot clear.
#[test]
fn a_heater_configuration_past_its_limits_refuses_to_arm() {
    use reconf_protocol::{CommandError, Fault};
    let base = reconf_control::ControllerConfig::standard(reconf_protocol::Board::Emulated, [0, 1, 0]);
    type Edit = fn(&mut HeaterConfig);
    let cases: [(usize, Edit); 5] = [
        (0, |h| h.supply_voltage_v = 24.0), // 24 V over 3.1 ohm: 7.7 A > 5 A
        (1, |h| h.soften_voltage_v = 14.0), // above the 12 V supply
        (2, |h| h.resistance_ohm = 1.5),    // 3 V into 1.5 ohm = 6 W > 4 W, and 8 A
        (3, |h| h.max_power_w = 5.0),       // the SMB's 11 W softening
        (0, |h| h.cooldown_s = f32::NAN),
    ];
    for (channel, edit) in cases {
        let mut config = base;
        edit(&mut config.heaters[channel]);
        assert!(config.heaters[channel].validate().is_err());
        let mut rig = Rig::with_config(config);
        let f = Fault::HeaterConfig { channel: channel as u8 };
        assert_eq!(rig.ctl.fault(), Some(f));
        assert_eq!(rig.send(Command::Arm), Err(CommandError::Faulted(f)));
        rig.run_ms(100);
        assert_eq!(rig.outputs, reconf_control::Outputs::OFF);
    }
    for h in base.heaters {
        h.validate().expect("the standard channels are within their limits");
    }
    // Duty comes from each channel's own supply: an SVJ on a 5 V rail softens at (3/5)^2.
    let mut svj5 = HeaterConfig::svj();
    svj5.supply_voltage_v = 5.0;
    svj5.validate().expect("valid");
    assert!((svj5.soften_duty() - 0.36).abs() < 1e-6);
    assert!((HeaterConfig::svj().soften_duty() - 0.0625).abs() < 1e-6);
}

/// After a reset other than power-on, every channel starts in cool-down.
#[test]
fn after_a_reset_every_heater_starts_cooling() {
    use reconf_protocol::CommandError;
    let mut rig = Rig::armed();
    rig.ctl.start_cooling_after_reset(rig.now);
    let soften = Command::Heater { channel: 0, mode: HeaterMode::Soften, lease_ms: 1000 };
    assert!(matches!(rig.send(soften), Err(CommandError::CoolingDown { remaining_ms }) if remaining_ms > 19_000));
    let smb = Command::Heater { channel: 3, mode: HeaterMode::Soften, lease_ms: 1000 };
    assert!(matches!(rig.send(smb), Err(CommandError::CoolingDown { remaining_ms }) if remaining_ms > 59_000));
    rig.run_ms(20_100);
    rig.send(soften).expect("cooled");
}

/// Dropped bytes and overruns reach telemetry.
#[test]
fn dropped_bytes_and_overruns_are_counted() {
    let mut rig = Rig::new();
    rig.ctl.note_rx_dropped(7);
    rig.ctl.note_rx_dropped(3);
    rig.ctl.note_loop_overrun();
    let t = rig.ctl.telemetry();
    assert_eq!((t.rx_dropped_bytes, t.loop_overruns), (10, 1));
}
