//! `reconf-cli hw --simulate --inject FAULT`: every injected wiring fault trips its named
//! fault, turns every output off and ends the command non-zero naming it; without a zero the
//! controller refuses absolute moves.

use std::process::Command;
use std::time::Instant;

fn hw(args: &[&str]) -> (i32, String, String, f64) {
    let started = Instant::now();
    let out = Command::new(env!("CARGO_BIN_EXE_reconf-cli")).arg("hw").args(args).output().expect("runs");
    (
        out.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
        started.elapsed().as_secs_f64(),
    )
}

#[test]
fn each_injected_fault_trips_by_name() {
    for (inject, command, named) in [
        ("inverted-motor:1", vec!["pull", "--motor", "1", "--to-mm", "20"], "position-limit on motor 1"),
        ("inverted-encoder:2", vec!["pull", "--motor", "2", "--to-mm", "20"], "position-limit on motor 2"),
        ("dead-encoder:0", vec!["pull", "--motor", "0", "--to-mm", "20"], "no-encoder-counts on motor 0"),
        ("stuck-heater:1", vec!["heat", "off", "--heater", "1"], "thermal-runaway on heater 1"),
        ("lost-host", vec!["pull", "--motor", "3", "--to-mm", "20"], "host-silence"),
        // Without a channel: the one the command drives.
        ("dead-encoder", vec!["pull", "--motor", "3", "--to-mm", "20"], "no-encoder-counts on motor 3"),
        ("inverted-motor", vec!["pull", "--motor", "2", "--to-mm", "20"], "position-limit on motor 2"),
        ("stuck-heater", vec!["heat", "off", "--heater", "2"], "thermal-runaway on heater 2"),
    ] {
        let mut args = vec!["--simulate", "--zero-here", "--inject", inject];
        args.extend(command);
        let (code, _, err, secs) = hw(&args);
        assert_eq!(code, 1, "{inject}: {err}");
        assert!(err.contains(named) && err.contains("every output is off"), "{inject}: {err}");
        assert!(err.contains("controller: emulator build (simulated on this host)"), "says what it talks to: {err}");
        assert!(secs < 10.0, "{inject}: {secs} s");
    }
}

#[test]
fn moves_without_a_zero_are_refused_and_bad_injections_are_invalid() {
    let (code, _, err, _) = hw(&["--simulate", "pull", "--motor", "0", "--to-mm", "5"]);
    assert_eq!(code, 1);
    assert!(err.contains("zero is unknown") && err.contains("--zero-here"), "{err}");
    let (code, out, err, _) =
        hw(&["--simulate", "--zero-here", "--format", "json", "pull", "--motor", "0", "--to-mm", "5"]);
    assert_eq!(code, 0, "{err}");
    let v: serde_json::Value = serde_json::from_str(&out).expect("json");
    let pos = v["position_mm"].as_f64().expect("position");
    assert!((pos - 5.0).abs() < 0.5, "{out}");
    for bad in ["dead-encoder:9", "melted:1", "dead-encoder:", "stuck-heater:4"] {
        let (code, _, err, _) = hw(&["--simulate", "--inject", bad, "ping"]);
        assert_eq!(code, 2, "{bad}: {err}");
    }
    let (code, _, err, _) = hw(&["--port", "/dev/null", "--inject", "lost-host", "ping"]);
    assert_eq!(code, 2, "--inject needs --simulate: {err}");
}
