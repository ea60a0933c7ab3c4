//! `reconf-cli`'s bistable commands from the outside: the interface scripts rely on,
//! snapshots of human output and `--help`, exit codes.

#![allow(clippy::unwrap_used)] // test helpers: a failed unwrap is a failed test

use std::process::Command;

use serde_json::Value;

mod common;
use common::{cli, json, stdout};

#[test]
fn forward_el_json_fields() {
    let v = json(&["forward-el", "--theta-in-deg", "-45", "--lc-mm", "10", "--format", "json"]);
    assert_eq!(v["class"], "AB");
    let angles: Vec<f64> = v["resting_angles_deg"].as_array().unwrap().iter().map(|a| a.as_f64().unwrap()).collect();
    assert_eq!(angles.len(), 2);
    assert!(angles[0] < angles[1]);
    assert!(v["peak_deg"].as_f64().unwrap() > angles[0]);
    assert!((v["barrier_left_mj"].as_f64().unwrap() - 77.2).abs() < 0.06);
    assert!(v["barrier_right_mj"].as_f64().is_some());
    let ms = json(&["forward-el", "--theta-in-deg", "170", "--lc-mm", "39", "--format", "json"]);
    assert_eq!(ms["class"], "MS");
    assert!(ms["peak_deg"].is_null() && ms["barrier_left_mj"].is_null() && ms["barrier_right_mj"].is_null());
    let sb = json(&["forward-el", "--theta-in-deg", "0", "--lc-mm", "17", "--format", "json"]);
    assert_eq!(sb["class"], "SB");
}

#[test]
fn inverse_el_by_angles_by_one_angle_and_by_barriers() {
    let v = json(&["inverse-el", "--theta-l-deg", "-90", "--theta-r-deg", "60", "--format", "json"]);
    let sols = v["solutions"].as_array().unwrap();
    assert_eq!(sols.len(), 1);
    let (t, l) = (sols[0]["theta_in_deg"].as_f64().unwrap(), sols[0]["lc_mm"].as_f64().unwrap());
    // forward at the answer gives the target back
    let f = json(&["forward-el", "--theta-in-deg", &t.to_string(), "--lc-mm", &l.to_string(), "--format", "json"]);
    let got: Vec<f64> = f["resting_angles_deg"].as_array().unwrap().iter().map(|a| a.as_f64().unwrap()).collect();
    assert!((got[0] + 90.0).abs() < 1e-6 && (got[1] - 60.0).abs() < 1e-6, "{got:?}");

    let one = json(&["inverse-el", "--theta-l-deg", "-40", "--lc-mm", "30", "--format", "json"]);
    assert_eq!(one["solutions"].as_array().unwrap().len(), 1);

    let e = json(&["inverse-el", "--barrier-left-mj", "50", "--barrier-right-mj", "30", "--format", "json"]);
    for s in e["solutions"].as_array().unwrap() {
        assert!((s["barrier_left_mj"].as_f64().unwrap() - 50.0).abs() < 1e-5);
        assert!((s["barrier_right_mj"].as_f64().unwrap() - 30.0).abs() < 1e-5);
    }
}

#[test]
fn infeasible_target_exits_3_with_reason_and_nearest() {
    let out = cli(&["inverse-el", "--theta-l-deg", "10", "--theta-r-deg", "20", "--format", "json"]);
    assert_eq!(out.status.code(), Some(3));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("infeasible") && err.contains("nearest feasible target"), "{err}");
    let v: Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(v["feasible"], false);
    assert!(v["solutions"].as_array().unwrap().is_empty());
    assert!(v["nearest_feasible"]["theta_in_deg"].as_f64().is_some());
    let out = cli(&["inverse-el", "--barrier-left-mj", "500", "--barrier-right-mj", "500"]);
    assert_eq!(out.status.code(), Some(3));
}

#[test]
fn phase_diagram_csv_has_one_row_per_cell() {
    let out = cli(&["phase-diagram", "--theta-in-steps", "201", "--lc-steps", "161", "--format", "csv"]);
    assert!(out.status.success());
    let text = stdout(&out);
    let mut lines = text.lines();
    assert_eq!(lines.next(), Some("theta_in_deg,lc_mm,class"));
    let rows: Vec<Vec<&str>> = lines.map(|l| l.split(',').collect()).collect();
    assert_eq!(rows.len(), 201 * 161);
    assert!(rows.iter().all(|r| r.len() == 3 && ["SB", "AB", "MS"].contains(&r[2])));
    let sb: Vec<_> = rows.iter().filter(|r| r[2] == "SB").collect();
    assert!(!sb.is_empty() && sb.iter().all(|r| r[0].parse::<f64>().unwrap().abs() < 1e-9));
}

#[test]
fn bad_input_gets_exit_2_and_a_message() {
    for args in [
        &["forward-el", "--theta-in-deg", "nan", "--lc-mm", "20"][..],
        &["forward-el", "--theta-in-deg", "0", "--lc-mm", "50"],
        &["forward-el", "--theta-in-deg", "0", "--lc-mm", "20", "--set", "lc_min_mm=30", "--set", "lc_max_mm=10"],
        &["forward-el", "--theta-in-deg", "0", "--lc-mm", "20", "--set", "bogus=1"],
        &["forward-el", "--theta-in-deg", "0", "--lc-mm", "20", "--module", "no-such-file.toml"],
        &["inverse-el", "--theta-l-deg", "30", "--theta-r-deg", "-30"],
        &["inverse-el", "--theta-l-deg", "-40"],
    ] {
        let out = cli(args);
        assert_eq!(out.status.code(), Some(2), "{args:?}: {}", String::from_utf8_lossy(&out.stderr));
        assert!(String::from_utf8_lossy(&out.stderr).starts_with("error: "), "{args:?}");
    }
}

#[test]
fn module_file_and_overrides() {
    let dir = std::env::temp_dir().join(format!("reconf-cli-test-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let file = dir.join("module.toml");
    std::fs::write(&file, "l_e_mm = 20.0\nl_in_mm = 32.0\n").unwrap();
    let a = json(&[
        "forward-el",
        "--theta-in-deg",
        "-45",
        "--lc-mm",
        "10",
        "--format",
        "json",
        "--module",
        file.to_str().unwrap(),
    ]);
    let b = json(&[
        "forward-el",
        "--theta-in-deg",
        "-45",
        "--lc-mm",
        "10",
        "--format",
        "json",
        "--set",
        "preset=thesis-round",
    ]);
    assert_eq!(a["barrier_left_mj"], b["barrier_left_mj"]);
    std::fs::write(&file, "l_e_mm = \"twenty\"\n").unwrap();
    let out = cli(&["forward-el", "--theta-in-deg", "0", "--lc-mm", "20", "--module", file.to_str().unwrap()]);
    assert_eq!(out.status.code(), Some(2));
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn snapshots_of_human_output() {
    insta::assert_snapshot!("forward_table", stdout(&cli(&["forward-el", "--theta-in-deg", "-30", "--lc-mm", "25"])));
    insta::assert_snapshot!("calibrate_table", stdout(&cli(&["calibrate"])));
    insta::assert_snapshot!(
        "arm_table",
        stdout(&cli(&[
            "arm-sequence",
            "--m1-theta-in-deg",
            "-88.4",
            "--m1-lc-mm",
            "13.4",
            "--m2-theta-in-deg",
            "0",
            "--m2-lc-mm",
            "21.2"
        ]))
    );
    insta::assert_snapshot!("forward_help", stdout(&cli(&["forward-el", "--help"])));
    insta::assert_snapshot!("inverse_help", stdout(&cli(&["inverse-el", "--help"])));
}

#[test]
fn plots_are_written_as_svg() {
    let dir = std::env::temp_dir().join(format!("reconf-cli-plots-{}", std::process::id()));
    let path = dir.join("phase.svg");
    let out = cli(&["phase-diagram", "--theta-in-steps", "41", "--lc-steps", "33", "--plot", path.to_str().unwrap()]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let svg = std::fs::read_to_string(&path).unwrap();
    assert!(svg.starts_with("<svg") && svg.contains("theta_in (deg)"));
    let path = dir.join("landscape.svg");
    assert!(
        cli(&["forward-el", "--theta-in-deg", "10", "--lc-mm", "20", "--plot", path.to_str().unwrap()])
            .status
            .success()
    );
    assert!(std::fs::read_to_string(&path).unwrap().contains("Energy landscape"));
    let path = dir.join("regions.png");
    assert!(cli(&["feasible-region", "--samples", "10", "--plot", path.to_str().unwrap()]).status.success());
    assert_eq!(&std::fs::read(&path).unwrap()[..8], b"\x89PNG\r\n\x1a\n");
    let out = cli(&["forward-el", "--theta-in-deg", "10", "--lc-mm", "20", "--plot", "plot.jpg"]);
    assert_eq!(out.status.code(), Some(2));
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn broken_pipe_is_not_an_error() {
    use std::io::Read;
    let mut child = Command::new(env!("CARGO_BIN_EXE_reconf-cli"))
        .args(["phase-diagram", "--format", "csv"])
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    let mut buf = [0u8; 64];
    child.stdout.take().unwrap().read_exact(&mut buf).unwrap();
    // stdout is now closed on our side
    let status = child.wait().unwrap();
    let mut err = String::new();
    child.stderr.take().unwrap().read_to_string(&mut err).unwrap();
    assert!(status.success(), "{status:?} {err}");
}
