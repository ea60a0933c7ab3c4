//! `reconf-cli solve-shape` and `enumerate-shapes` from the outside: the JSON interface
//! scripts rely on, batch mode, exit codes.

use serde_json::Value;

mod common;
use common::{JSON, cli, floats, json, temp_file, three_tendons};

const STACK: &str = r#"
[[modules]]
chirality = "CW"

[[modules]]
chirality = "CCW"
k_tube_nm_per_rad = 0.0
"#;

#[test]
fn three_tendon_json_fields() {
    let stack = temp_file("stack.toml", STACK);
    let v = json(&three_tendons(&["--stack", stack.to_str().expect("path")], "1,1.5,2,0.8,1,1.2", "6,0,-1", JSON));
    let b = floats(&v["diagonals_mm"]);
    assert_eq!(b.len(), 6);
    // Eq. 4.11 with equality on the pulled side: b1 + b4 = 2 * 52.752 - 6.
    assert!((b[0] + b[3] - (2.0 * 52.751982 - 6.0)).abs() < 1e-4, "{b:?}");
    assert_eq!(v["slack"], serde_json::json!([false, true, true]));
    assert!(v["energy_j"].as_f64().expect("energy") > 0.0);
    assert_eq!(floats(&v["end_effector_mm"]).len(), 3);
    let modules = v["modules"].as_array().expect("modules");
    assert_eq!(modules.len(), 2);
    assert_eq!(floats(&modules[0]["euler_xyz_rad"]).len(), 3);
    assert_eq!(floats(&modules[1]["d_mm"]).len(), 3);
    assert!(v["convergence"]["kkt_residual"].as_f64().expect("kkt") < 1e-6);
}

#[test]
fn center_tendon_final_reproduces_t_m1() {
    let v = json(&["solve-shape", "--chirality", "CCW", "--soft", "0,0,1", "--final", "--format", "json"]);
    assert_eq!(v["end"], "BranchLost");
    let m = &v["modules"][0];
    let e = floats(&m["euler_xyz_rad"]);
    let d = floats(&m["d_mm"]);
    for (a, b) in e.iter().zip([-1.01, 0.12, 0.83]) {
        assert!((a - b).abs() < 0.01, "{e:?}");
    }
    for (a, b) in d.iter().zip([-26.26, 12.16, 15.01]) {
        assert!((a - b).abs() < 0.1, "{d:?}");
    }
    let one = json(&["solve-shape", "--chirality", "CCW", "--soft", "1,1,1", "--tendon-mm", "5", "--format", "json"]);
    let d = floats(&one["modules"][0]["d_mm"]);
    assert!(d[0].abs() < 1e-6 && d[1].abs() < 1e-6 && (d[2] - 33.5).abs() < 1e-3, "{d:?}");
}

#[test]
fn batch_prints_one_result_per_line() {
    let stack = temp_file("batch-stack.toml", STACK);
    let lines = "{\"stiffness\": [1,1,1,1,1,1], \"tendon_mm\": [1,0,0]}\n\
                 {\"stiffness\": [1,1,1,1,1,1], \"tendon_mm\": [3,2,0]}\n\
                 {\"stiffness\": [1,1,1,1,0,1], \"tendon_mm\": [3,2,0]}\n";
    let batch = temp_file("batch.jsonl", lines);
    let out = cli(&[
        "solve-shape",
        "--stack",
        stack.to_str().expect("path"),
        "--tendons",
        "three",
        "--batch",
        batch.to_str().expect("path"),
    ]);
    assert!(out.status.success());
    let rows: Vec<Value> =
        String::from_utf8_lossy(&out.stdout).lines().map(|l| serde_json::from_str(l).expect("json line")).collect();
    assert_eq!(rows.len(), 3);
    assert_eq!(floats(&rows[0]["diagonals_mm"]).len(), 6);
    assert_eq!(rows[1]["slack"], serde_json::json!([false, false, true]));
    assert!(rows[2]["error"].as_str().expect("error").contains("stiffness"));
}

#[test]
fn enumerate_shapes_counts_8_to_the_n() {
    let out = cli(&["enumerate-shapes", "--modules", "2", "--format", "csv"]);
    assert!(out.status.success());
    let text = String::from_utf8_lossy(&out.stdout);
    assert_eq!(text.lines().count(), 1 + 64);
    let v = json(&["enumerate-shapes", "--modules", "1", "--format", "json"]);
    assert_eq!(v["count"], 8);
    let rest = &v["shapes"][0];
    assert_eq!(rest["states"], serde_json::json!([0]));
    assert!((floats(&rest["position_mm"])[2] - 50.5).abs() < 1e-9);
}

#[test]
fn bad_input_exit_codes() {
    assert_eq!(cli(&["solve-shape", "--soft", "1,1", "--tendon-mm", "3"]).status.code(), Some(2));
    assert_eq!(cli(&["solve-shape", "--soft", "1,1,1", "--tendon-mm", "60"]).status.code(), Some(3));
    assert_eq!(cli(&three_tendons(&[], "1,0,1", "1,0,0", &[])).status.code(), Some(2));
    assert_eq!(cli(&three_tendons(&[], "1,1,1", "nan,0,0", &[])).status.code(), Some(2));
    let bad = temp_file("bad.toml", "[[modules]]\nchirality = \"up\"\n");
    assert_eq!(
        cli(&["solve-shape", "--stack", bad.to_str().expect("path"), "--soft", "1,1,1", "--tendon-mm", "1"])
            .status
            .code(),
        Some(2)
    );
    let collinear = temp_file(
        "collinear.toml",
        "[[modules]]\nchirality = \"CW\"\nbottom_joints_mm = [[0,0,0],[10,0,0],[20,0,0]]\n",
    );
    let out =
        cli(&["solve-shape", "--stack", collinear.to_str().expect("path"), "--soft", "1,1,1", "--tendon-mm", "1"]);
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("collinear"));
}

#[test]
fn plots_are_written() {
    let dir = std::env::temp_dir().join(format!("reconf-origami-plots-{}", std::process::id()));
    let stack_svg = dir.join("stack.svg");
    let scatter_svg = dir.join("scatter.svg");
    assert!(
        cli(&[
            "solve-shape",
            "--modules",
            "2",
            "--soft",
            "1,1,1,0,0,1",
            "--tendon-mm",
            "4",
            "--plot",
            stack_svg.to_str().expect("path")
        ])
        .status
        .success()
    );
    assert!(
        cli(&["enumerate-shapes", "--modules", "1", "--plot", scatter_svg.to_str().expect("path")]).status.success()
    );
    for p in [stack_svg, scatter_svg] {
        let text = std::fs::read_to_string(&p).expect("svg");
        assert!(text.starts_with("<svg") || text.contains("<svg"));
    }
}

#[test]
fn obstacles_in_the_stack_file_report_collisions() {
    let stack = temp_file(
        "obstacles.toml",
        r#"
[[modules]]
chirality = "CW"

[[modules]]
chirality = "CCW"

[[obstacles]]
kind = "plane"
point_mm = [-25, 0, 0]
normal = [1, 0, 0]

[[obstacles]]
kind = "box"
centre_mm = [40, 0, 60]
half_extents_mm = [2, 30, 30]
"#,
    );
    let path = stack.to_str().expect("path");
    let rest = json(&three_tendons(&["--stack", path], "1,1,1,1,1,1", "0,0,0", JSON));
    assert_eq!(rest["collision"], false);
    let d = rest["min_obstacle_distance_mm"].as_f64().expect("distance");
    assert!(d > 5.0 && d < 15.0, "{d}");
    // Pulling tendon 1 hard bends the stack towards -x, through the wall at x = -25 mm.
    let bent = json(&three_tendons(&["--stack", path], "1,1,1,1,1,1", "30,0,0", JSON));
    assert!(floats(&bent["end_effector_mm"])[0] < -10.0);
    assert_eq!(bent["collision"], true);
    assert_eq!(bent["min_obstacle_distance_mm"], 0.0);
    let parts = bent["colliding_parts"].as_array().expect("parts");
    assert!(parts.iter().any(|p| p.as_str().is_some_and(|s| s.contains("obstacle 1"))));
    let bad = temp_file("bad-obstacle.toml", "[[modules]]\nchirality = \"CW\"\n[[obstacles]]\nkind = \"sphere\"\n");
    let out = cli(&["solve-shape", "--stack", bad.to_str().expect("path"), "--soft", "1,1,1", "--tendon-mm", "1"]);
    assert_eq!(out.status.code(), Some(2));
}

#[test]
fn snapshots_of_help_and_table_output() {
    let text = |args: &[&str]| String::from_utf8_lossy(&cli(args).stdout).into_owned();
    insta::assert_snapshot!("origami_solve_shape_help", text(&["solve-shape", "--help"]));
    insta::assert_snapshot!("origami_enumerate_shapes_help", text(&["enumerate-shapes", "--help"]));
    insta::assert_snapshot!(
        "origami_t_m1_table",
        text(&["solve-shape", "--chirality", "CCW", "--soft", "0,0,1", "--final"])
            .lines()
            .filter(|l| !l.starts_with("solver:"))
            .collect::<Vec<_>>()
            .join("\n")
    );
}

#[test]
fn tendons_that_cannot_pull_further_stop_and_say_why() {
    // Three tendons: every result carries the achieved displacements and the blocked list.
    let v = json(&three_tendons(&["--modules", "2"], "1,1,1,2,2,2", "30,10,0", JSON));
    assert_eq!(floats(&v["tendon_mm_achieved"]), vec![30.0, 10.0, 0.0]);
    assert_eq!(v["blocked"], serde_json::json!([null, null, null]));
    assert_eq!(v["snap"], serde_json::json!(false));
    // The static reach is reachable (every facet on side 1 folded); beyond it, exit 3.
    let reach = 2.0 * (52.751982 - 1.215_7);
    let at = format!("{:.3},0,0", reach - 0.01);
    let v = json(&three_tendons(&["--modules", "2"], "1,1,1,1,1,1", &at, JSON));
    assert_eq!(v["blocked"], serde_json::json!([null, null, null]));
    let beyond = format!("{:.3},0,0", reach + 1.0);
    let out = cli(&three_tendons(&["--modules", "2"], "1,1,1,1,1,1", &beyond, &[]));
    assert_eq!(out.status.code(), Some(3));
    // Center tendon: a slant ends at about 5.9 mm; a 20 mm pull stops there, exit 0.
    let v = json(&[
        "solve-shape",
        "--chirality",
        "CCW",
        "--tendons",
        "center",
        "--soft",
        "1,0,0",
        "--tendon-mm",
        "20",
        "--format",
        "json",
    ]);
    let achieved = floats(&v["tendon_mm_achieved"])[0];
    assert!(achieved > 5.0 && achieved < 7.0, "{achieved}");
    assert!(v["blocked"][0].is_string(), "{}", v["blocked"]);
    assert!(floats(&v["tensions_n"])[0] > 0.0);
    // Batch lines carry the same fields.
    let lines = "{\"soft\": [1,0,0], \"tendon_mm\": 3}\n{\"soft\": [1,0,0], \"tendon_mm\": 25}\n";
    let file = temp_file("central.jsonl", lines);
    let out =
        cli(&["solve-shape", "--chirality", "CCW", "--tendons", "center", "--batch", file.to_str().expect("path")]);
    assert!(out.status.success());
    let rows: Vec<serde_json::Value> =
        String::from_utf8_lossy(&out.stdout).lines().map(|l| serde_json::from_str(l).expect("json line")).collect();
    assert_eq!(rows[0]["blocked"], serde_json::json!([null]));
    assert!(rows[1]["blocked"][0].is_string());
}
