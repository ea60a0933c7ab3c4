//! What a new user meets in the first hour: plot formats, negative numbers, huge values,
//! implausible parameters.

mod common;
use common::{JSON, cli, json, stderr, temp_file, three_tendons};

const PNG_MAGIC: &[u8] = b"\x89PNG\r\n\x1a\n";

#[test]
fn every_plot_honours_its_extension() {
    let dir = std::env::temp_dir().join(format!("reconf-plots-{}", std::process::id()));
    let stack_png = dir.join("stack.png");
    let shapes_png = dir.join("shapes.png");
    let stack_svg = dir.join("stack.svg");
    let s = |p: &std::path::Path| p.to_str().expect("path").to_string();
    let out = cli(&["solve-shape", "--soft", "1,0,1", "--tendon-mm", "5", "--plot", &s(&stack_png)]);
    assert!(out.status.success(), "{}", stderr(&out));
    assert!(std::fs::read(&stack_png).expect("png").starts_with(PNG_MAGIC));
    let out = cli(&["solve-shape", "--soft", "1,0,1", "--tendon-mm", "5", "--plot", &s(&stack_svg)]);
    assert!(out.status.success());
    assert!(std::fs::read_to_string(&stack_svg).expect("svg").contains("<svg"));
    let out = cli(&["enumerate-shapes", "--modules", "1", "--plot", &s(&shapes_png)]);
    assert!(out.status.success(), "{}", stderr(&out));
    assert!(std::fs::read(&shapes_png).expect("png").starts_with(PNG_MAGIC));
    for args in [
        vec!["solve-shape", "--soft", "1,0,1", "--tendon-mm", "5", "--plot", "stack.jpg"],
        vec!["enumerate-shapes", "--modules", "1", "--plot", "shapes.pdf"],
        vec!["forward-el", "--theta-in-deg", "-30", "--lc-mm", "25", "--plot", "landscape.gif"],
    ] {
        let out = cli(&args);
        assert_eq!(out.status.code(), Some(2), "{args:?}");
        assert!(stderr(&out).contains("must end in .svg or .png"), "{}", stderr(&out));
    }
}

#[test]
fn numeric_flags_take_negative_values() {
    // The model's own error, not the parser's "unexpected argument '-5'".
    for args in [
        vec!["forward-el", "--theta-in-deg", "30", "--lc-mm", "-5"],
        vec!["inverse-el", "--barrier-left-mj", "-5", "--barrier-right-mj", "30"],
    ] {
        let out = cli(&args);
        let err = stderr(&out);
        assert_eq!(out.status.code(), Some(2), "{args:?}: {err}");
        assert!(!err.contains("unexpected argument"), "{err}");
        assert!(err.contains("-5"), "{err}");
    }
    // Negative is valid for a tendon (a released tendon) and for angles.
    let v = json(&three_tendons(&["--modules", "1"], "1,1,1", "-5,0,0", JSON));
    assert_eq!(v["tendon_mm_achieved"][0], -5.0);
    assert_eq!(v["slack"], serde_json::json!([true, true, true]));
    let out = cli(&["forward-el", "--theta-in-deg", "-30", "--lc-mm", "25"]);
    assert!(out.status.success());
}

#[test]
fn huge_values_print_readably_in_errors() {
    let out = cli(&["forward-el", "--theta-in-deg", "30", "--lc-mm", "1e300"]);
    let err = stderr(&out);
    assert_eq!(out.status.code(), Some(2));
    assert!(err.contains("1e300 mm"), "{err}");
    assert!(err.len() < 300, "{err}");
    let out = cli(&three_tendons(&["--modules", "1"], "1,1,1", "1e300,0,0", &[]));
    assert_eq!(out.status.code(), Some(3));
    assert!(stderr(&out).contains("1e300 mm"), "{}", stderr(&out));
}

#[test]
fn implausible_parameters_are_refused() {
    let module = temp_file("huge.toml", "l_t_mm = 1e308\nl_e_mm = 1e308\n");
    let out =
        cli(&["forward-el", "--module", module.to_str().expect("path"), "--theta-in-deg", "-30", "--lc-mm", "25"]);
    assert_eq!(out.status.code(), Some(2), "{}", String::from_utf8_lossy(&out.stdout));
    assert!(stderr(&out).contains("at most 1000 mm"), "{}", stderr(&out));
    let out = cli(&["forward-el", "--set", "k_b_mj=1e9", "--theta-in-deg", "-30", "--lc-mm", "25"]);
    assert_eq!(out.status.code(), Some(2));
    let stack = temp_file(
        "far.toml",
        "[[modules]]\nchirality = \"CW\"\nbottom_joints_mm = [[1e9, 0, 0], [0, 1, 0], [0, 0, 1]]\n",
    );
    let out = cli(&["solve-shape", "--stack", stack.to_str().expect("path"), "--soft", "1,1,1", "--tendon-mm", "3"]);
    assert_eq!(out.status.code(), Some(2));
    assert!(stderr(&out).contains("within 1 m"), "{}", stderr(&out));
    let offset = temp_file("offset.toml", "[[modules]]\nchirality = \"CW\"\nplate_offset_mm = 5e6\n");
    let out = cli(&["solve-shape", "--stack", offset.to_str().expect("path"), "--soft", "1,1,1", "--tendon-mm", "3"]);
    assert_eq!(out.status.code(), Some(2));
    let out = cli(&three_tendons(&["--modules", "1"], "1e300,1,1", "1,0,0", &[]));
    assert_eq!(out.status.code(), Some(2));
    assert!(stderr(&out).contains("N·m/rad"), "{}", stderr(&out));
}
