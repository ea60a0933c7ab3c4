//! `reconf-cli simulate` from the outside: the JSON and CSV interface, settling against
//! `solve-shape --tendons three`, scripts, random commands and exit codes.

use serde_json::Value;

mod common;
use common::{JSON, cli, floats, json, settle_without_gravity, temp_file, three_tendons};

#[test]
fn settled_state_matches_solve_shape() {
    let s = "0.8,1.5,2.2,1.1,0.6,2.0";
    let sim = json(&settle_without_gravity(&["--modules", "2"], &["--stiffness", s, "--tendon-mm", "7,2.5,0"], "400"));
    let kin = json(&three_tendons(&["--modules", "2"], s, "7,2.5,0", JSON));
    let fin = &sim["final"];
    assert_eq!(fin["settled"], Value::Bool(true));
    let a = floats(&fin["end_effector_mm"]);
    let b = floats(&kin["end_effector_mm"]);
    let err = (0..3).map(|k| (a[k] - b[k]).powi(2)).sum::<f64>().sqrt();
    assert!(err < 0.1, "sim {a:?} vs solve-shape {b:?}: {err} mm");
    let (ea, eb) = (fin["energy_j"].as_f64().expect("energy"), kin["energy_j"].as_f64().expect("energy"));
    assert!((ea - eb).abs() < 1e-3 * eb, "{ea} vs {eb}");
    assert_eq!(fin["modules"].as_array().expect("modules").len(), 2);
    assert_eq!(floats(&fin["diagonals_mm"]).len(), 6);
    let steps = sim["steps"].as_array().expect("steps");
    for key in [
        "t_s",
        "d1_mm",
        "d2_mm",
        "d3_mm",
        "ee_x_mm",
        "ee_y_mm",
        "ee_z_mm",
        "ee_speed_mm_s",
        "tension1_n",
        "tension2_n",
        "tension3_n",
    ] {
        assert!(steps[1][key].is_number(), "{key}");
    }
}

#[test]
fn csv_has_one_row_per_control_step_and_scripts_are_held() {
    let script = temp_file("script.csv", "t_s,d1_mm,d2_mm,d3_mm\n0,0,0,0\n0.5,2,0,0\n1.0,4,1,0\n");
    let out = cli(&[
        "simulate",
        "--modules",
        "2",
        "--script",
        script.to_str().expect("path"),
        "--steps",
        "15",
        "--format",
        "csv",
    ]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let text = String::from_utf8(out.stdout).expect("utf8");
    let lines: Vec<&str> = text.lines().collect();
    assert!(lines[0].starts_with("t_s,d1_mm,d2_mm,d3_mm,"));
    assert_eq!(lines.len(), 1 + 16, "header + rest + 15 control steps");
    let last: Vec<f64> = lines[16].split(',').map(|c| c.parse().expect("number")).collect();
    assert!((last[0] - 1.5).abs() < 1e-9 && (last[1] - 4.0).abs() < 1e-9 && (last[2] - 1.0).abs() < 1e-9);
}

#[test]
fn random_commands_are_reproducible_and_bounded() {
    let run = || json(&["simulate", "--modules", "2", "--random-seed", "7", "--steps", "30", "--format", "json"]);
    let (a, b) = (run(), run());
    assert_eq!(a["steps"], b["steps"]);
    let steps = a["steps"].as_array().expect("steps");
    for w in steps.windows(2) {
        for key in ["d1_mm", "d2_mm", "d3_mm"] {
            let (p, q) = (w[0][key].as_f64().expect("d"), w[1][key].as_f64().expect("d"));
            assert!(q >= 0.0 && (q - p).abs() <= 1.0 + 1e-9, "{key}: {p} -> {q}");
        }
    }
}

#[test]
fn bad_input_exits_2_with_a_reason() {
    for args in [
        vec!["simulate", "--modules", "2", "--stiffness", "1,1", "--tendon-mm", "1,0,0"],
        vec!["simulate", "--modules", "2", "--tendon-mm", "-1,0,0"],
        vec!["simulate", "--modules", "2", "--tendon-mm", "500,0,0"],
        vec!["simulate", "--modules", "2"],
        vec!["simulate", "--modules", "2", "--tendon-mm", "1,0,0", "--plot", "out.gif"],
        vec!["simulate", "--modules", "2", "--tendon-mm", "1,0,0", "--stiffness", "nan"],
    ] {
        let out = cli(&args);
        assert_eq!(out.status.code(), Some(2), "{args:?}: {}", String::from_utf8_lossy(&out.stderr));
        assert!(!out.stderr.is_empty());
    }
}

#[test]
fn plot_is_written() {
    let path = std::env::temp_dir().join(format!("reconf-simulate-{}.svg", std::process::id()));
    let out = cli(&[
        "simulate",
        "--modules",
        "2",
        "--tendon-mm",
        "3,0,0",
        "--steps",
        "10",
        "--plot",
        path.to_str().expect("path"),
    ]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    assert!(std::fs::read_to_string(&path).expect("svg").contains("<svg"));
}

#[test]
fn stack_file_obstacles_and_masses_are_used() {
    let stack = temp_file(
        "post.toml",
        "[[modules]]\nchirality = \"CW\"\nplate_mass_kg = 0.03\n[[modules]]\nchirality = \"CCW\"\nlink_mass_kg = 0.001\n\
         [[obstacles]]\nkind = \"cylinder\"\ncentre_mm = [-30, 0, 100]\nradius_mm = 10\nhalf_height_mm = 30\n",
    );
    let v =
        json(&settle_without_gravity(&["--stack", stack.to_str().expect("path")], &["--tendon-mm", "30,0,0"], "300"));
    let last = v["steps"].as_array().expect("steps").last().expect("row").clone();
    assert!(last["contacts"].as_u64().expect("contacts") > 0);
    let free = json(&settle_without_gravity(&["--modules", "2"], &["--tendon-mm", "30,0,0"], "300"));
    let (a, b) = (floats(&v["final"]["end_effector_mm"]), floats(&free["final"]["end_effector_mm"]));
    assert!((0..3).map(|k| (a[k] - b[k]).powi(2)).sum::<f64>().sqrt() > 1.0, "deflected by the post: {a:?} vs {b:?}");
    let bad = temp_file("bad.toml", "[[modules]]\nchirality = \"CW\"\nplate_mass_kg = -1\n");
    let out = cli(&["simulate", "--stack", bad.to_str().expect("path"), "--tendon-mm", "1,0,0"]);
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("plate_mass_kg"));
}

#[test]
fn an_unstable_run_exits_1_says_where_and_prints_no_rows() {
    // 0.1 g plates under a 0.2 kg payload, yanked by 100 kN tendons in one step.
    let stack = temp_file("light.toml", "[[modules]]\nchirality = \"CW\"\nplate_mass_kg = 0.0001\nlink_mass_kg = 0\n");
    let script = temp_file("yank.csv", "t_s,d1_mm,d2_mm,d3_mm\n0,45,45,45\n");
    let out = cli(&[
        "simulate",
        "--stack",
        stack.to_str().expect("path"),
        "--script",
        script.to_str().expect("path"),
        "--steps",
        "10",
        "--payload",
        "--stiffness",
        "0.01",
        "--max-tension-n",
        "100000",
        "--format",
        "csv",
    ]);
    assert_eq!(out.status.code(), Some(1));
    assert!(out.stdout.is_empty(), "no rows from a failed run");
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("unstable at physics step") && err.contains("off its length"), "{err}");
}

#[test]
fn the_central_tendon_matches_solve_shape_center() {
    let common = ["--modules", "1", "--tendons", "center", "--soft", "1,0,0", "--stiffness", "0.1", "--tendon-mm", "2"];
    let sim = json(&settle_without_gravity(&common, &[], "300"));
    let mut args = vec!["solve-shape"];
    args.extend(common);
    args.extend_from_slice(JSON);
    let kin = json(&args);
    let (a, b) = (floats(&sim["final"]["end_effector_mm"]), floats(&kin["end_effector_mm"]));
    let err = (0..3).map(|k| (a[k] - b[k]).powi(2)).sum::<f64>().sqrt();
    assert!(err < 0.1, "{a:?} vs {b:?}");
    let last = sim["steps"].as_array().expect("steps").last().expect("row").clone();
    assert!((last["l1_mm"].as_f64().expect("l1") - 2.0).abs() < 1e-3);
    let out = cli(&["simulate", "--modules", "1", "--tendons", "center", "--tendon-mm", "1,1,0"]);
    assert_eq!(out.status.code(), Some(2));
}
