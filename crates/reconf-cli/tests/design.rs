//! `reconf-cli design-reach` from the outside: the JSON keys, a design re-checked with
//! `solve-shape`, the path, the plot, and exit codes.

mod common;
use common::{JSON, cli, floats, json, temp_file, three_tendons};

#[test]
fn two_module_design_has_the_documented_keys_and_solve_shape_agrees() {
    let plot = temp_file("design.svg", "");
    let plot_arg = plot.to_str().expect("utf-8 path");
    let d = json(&[
        "design-reach",
        "--modules",
        "2",
        "--goal-mm",
        "-50,0,70",
        "--path",
        "5",
        "--format",
        "json",
        "--plot",
        plot_arg,
    ]);
    for key in [
        "stiffness",
        "tendon_mm",
        "path_mm",
        "end_effector_mm",
        "error_mm",
        "min_clearance_mm",
        "max_tension_n",
        "solve_s",
        "converged",
    ] {
        assert!(d.get(key).is_some(), "missing {key}: {d}");
    }
    assert_eq!(d["converged"], true);
    assert!(d["error_mm"].as_f64().expect("error") < 0.05);
    let path = d["path_mm"].as_array().expect("path");
    assert_eq!(path.len(), 5);
    assert_eq!(floats(&path[0]), vec![0.0; 3]);
    assert_eq!(floats(&path[4]), floats(&d["tendon_mm"]));
    let s: Vec<String> = floats(&d["stiffness"]).iter().map(|v| format!("{v}")).collect();
    let t: Vec<String> = floats(&d["tendon_mm"]).iter().map(|v| format!("{v}")).collect();
    let shape = json(&three_tendons(&["--modules", "2"], &s.join(","), &t.join(","), JSON));
    let ee = floats(&shape["end_effector_mm"]);
    let goal = [-50.0, 0.0, 70.0];
    let err = (0..3).map(|i| (ee[i] - goal[i]).powi(2)).sum::<f64>().sqrt();
    assert!(err < 0.05, "solve-shape puts the design's end effector {err} mm from the goal");
    let svg = std::fs::read_to_string(&plot).expect("plot");
    assert!(svg.contains("<svg") && svg.contains("front view"));
}

#[test]
fn an_unreachable_goal_exits_3_with_the_closest_point() {
    let out = cli(&["design-reach", "--modules", "2", "--goal-mm", "0,0,200", "--starts", "2", "--format", "json"]);
    assert_eq!(out.status.code(), Some(3));
    let doc: serde_json::Value = serde_json::from_slice(&out.stdout).expect("json");
    let near = floats(&doc["nearest_end_effector_mm"]);
    assert!((near[2] - 101.0).abs() < 1.0, "{near:?}");
    assert!(String::from_utf8_lossy(&out.stderr).contains("closest found"));
    // A tension limit no design meets.
    let out =
        cli(&["design-reach", "--modules", "2", "--goal-mm", "-50,0,70", "--starts", "2", "--max-tension-n", "5"]);
    assert_eq!(out.status.code(), Some(3));
    assert!(String::from_utf8_lossy(&out.stderr).contains("within 5 N"));
}

#[test]
fn bad_input_exits_2() {
    for args in [
        vec!["design-reach", "--modules", "2", "--goal-mm", "1,2"],
        vec!["design-reach", "--modules", "2", "--goal-mm", "0,0,50", "--path", "1"],
        vec!["design-reach", "--modules", "2", "--goal-mm", "0,0,50", "--fixed-stiffness", "3.0"],
        vec!["design-reach", "--modules", "2", "--goal-mm", "0,0,50", "--max-tension-n", "-1"],
        vec!["design-reach", "--modules", "2", "--goal-mm", "0,0,50", "--plot", "x.pdf"],
    ] {
        let out = cli(&args);
        assert_eq!(out.status.code(), Some(2), "{args:?}: {}", String::from_utf8_lossy(&out.stderr));
    }
}
