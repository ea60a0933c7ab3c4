//! `reconf-cli simulate-robot`: the interface scripts rely on (JSON keys, CSV columns, exit
//! codes), on short runs.

use std::process::Command;

fn run(args: &[&str]) -> (i32, String, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_reconf-cli")).arg("simulate-robot").args(args).output().expect("runs");
    (
        out.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

const KEYS: [&str; 7] = [
    "cycle_s",
    "distance_mm",
    "heading_change_deg",
    "heater_energy_j",
    "lateral_drift_mm",
    "motor_energy_j",
    "speed_mm_s",
];

#[test]
fn json_reports_every_cycle_and_the_whole_run_with_the_named_keys() {
    let (code, out, err) = run(&["--gait", "walk", "--cycles", "2", "--format", "json"]);
    assert_eq!(code, 0, "{err}");
    let doc: serde_json::Value = serde_json::from_str(&out).expect("json");
    let cycles = doc["cycles"].as_array().expect("cycles");
    assert_eq!(cycles.len(), 2);
    for c in cycles.iter().chain(std::iter::once(&doc["overall"])) {
        let keys: Vec<&str> = c.as_object().expect("object").keys().map(String::as_str).collect();
        assert_eq!(keys, KEYS);
        assert!(KEYS.iter().all(|k| c[k].as_f64().is_some_and(f64::is_finite)));
    }
    let total: f64 = cycles.iter().map(|c| c["distance_mm"].as_f64().unwrap_or(f64::NAN)).sum();
    let overall = doc["overall"]["distance_mm"].as_f64().unwrap_or(f64::NAN);
    assert!((total - overall).abs() < 1e-6, "cycles add up: {total} vs {overall}");
    assert!((doc["overall"]["cycle_s"].as_f64().unwrap_or(0.0) - 3.6).abs() < 0.02);
    assert!((doc["motor_speed_mm_s"].as_f64().unwrap_or(0.0) - 18.6).abs() < 1e-9, "the thesis's walking speed");
}

#[test]
fn csv_has_a_row_per_cycle_and_an_overall_row() {
    let (code, out, err) = run(&["--gait", "crawl", "--cycles", "1", "--format", "csv", "--displacement-mm", "8"]);
    assert_eq!(code, 0, "{err}");
    let lines: Vec<&str> = out.lines().collect();
    assert_eq!(
        lines[0],
        "cycle,distance_mm,speed_mm_s,cycle_s,lateral_drift_mm,heading_change_deg,motor_energy_j,heater_energy_j"
    );
    assert_eq!(lines.len(), 3);
    assert!(lines[1].starts_with("1,") && lines[2].starts_with("overall,"));
}

#[test]
fn one_side_only_turns_and_is_reported() {
    let (code, out, err) = run(&["--gait", "crawl", "--cycles", "1", "--legs", "right", "--format", "json"]);
    assert_eq!(code, 0, "{err}");
    let doc: serde_json::Value = serde_json::from_str(&out).expect("json");
    assert_eq!(doc["legs"], "right");
    let turn = doc["overall"]["heading_change_deg"].as_f64().unwrap_or(f64::NAN);
    assert!(turn > 2.0, "crawling on the right legs turns left here: {turn} deg");
    let (code, _, err) = run(&["--gait", "crawl", "--legs", "front"]);
    assert_eq!(code, 2, "{err}");
}

#[test]
fn bad_input_exits_2_with_the_reason() {
    let (code, _, err) = run(&["--gait", "walk", "--cycles", "0"]);
    assert_eq!(code, 2);
    assert!(err.contains("cycles"), "{err}");
    let (code, _, err) = run(&["--gait", "walk", "--motor-speed-mm-s", "500"]);
    assert_eq!(code, 2);
    assert!(err.contains("motor speed"), "{err}");
    let dir = std::env::temp_dir().join(format!("reconf-robot-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("dir");
    let file = dir.join("robot.toml");
    std::fs::write(&file, "[legs]\nsoft_stiffness_nm_per_rad = 9\n").expect("write");
    let (code, _, err) = run(&["--gait", "walk", "--robot", file.to_str().unwrap_or_default()]);
    assert_eq!(code, 2);
    assert!(err.contains("legs.soft_stiffness_nm_per_rad"), "{err}");
    let (code, _, err) = run(&["--gait", "inch", "--body-displacement-mm", "0"]);
    assert_eq!(code, 2);
    assert!(err.contains("body displacement"), "{err}");
    let (code, _, err) = run(&["--gait", "walk", "--plot", "x.txt"]);
    assert_eq!(code, 2);
    assert!(err.contains(".svg"), "{err}");
}
