//! The solver crates stay free of I/O front ends and of the simulator; the no_std crates
//! never reach std-only crates. Checked with `cargo tree` on the real dependency graph.

#![allow(clippy::unwrap_used)] // test helpers: a failed unwrap is a failed test

use std::process::Command;

fn normal_deps(package: &str) -> String {
    let out = Command::new(env!("CARGO"))
        .args(["tree", "--offline", "-e", "normal", "--prefix", "none", "-p", package])
        .current_dir(concat!(env!("CARGO_MANIFEST_DIR"), "/.."))
        .output()
        .expect("cargo tree");
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    String::from_utf8(out.stdout).unwrap()
}

#[test]
fn solver_crates_do_not_reach_front_ends_or_the_simulator() {
    for solver in ["reconf-bistable", "reconf-origami"] {
        let tree = normal_deps(solver);
        for forbidden in
            ["clap", "pyo3", "serialport", "rapier3d", "rapier3d-f64", "mcap", "indicatif", "plotters", "reconf-cli"]
        {
            assert!(
                !tree.lines().any(|l| l.split_whitespace().next() == Some(forbidden)),
                "{solver} depends on {forbidden}:\n{tree}"
            );
        }
    }
}

#[test]
fn the_simulator_reaches_no_front_end() {
    let tree = normal_deps("reconf-sim");
    for forbidden in ["clap", "pyo3", "serialport", "mcap", "indicatif", "plotters", "reconf-cli", "reconf-hw"] {
        assert!(
            !tree.lines().any(|l| l.split_whitespace().next() == Some(forbidden)),
            "reconf-sim depends on {forbidden}:\n{tree}"
        );
    }
}

#[test]
fn the_environments_reach_no_front_end() {
    let tree = normal_deps("reconf-envs");
    for forbidden in ["clap", "pyo3", "serialport", "mcap", "indicatif", "plotters", "reconf-cli", "reconf-hw"] {
        assert!(
            !tree.lines().any(|l| l.split_whitespace().next() == Some(forbidden)),
            "reconf-envs depends on {forbidden}:\n{tree}"
        );
    }
}

#[test]
fn the_robot_reaches_no_front_end_or_hardware() {
    let tree = normal_deps("reconf-robot");
    for forbidden in ["clap", "pyo3", "serialport", "mcap", "indicatif", "plotters", "reconf-cli", "reconf-hw"] {
        assert!(
            !tree.lines().any(|l| l.split_whitespace().next() == Some(forbidden)),
            "reconf-robot depends on {forbidden}:\n{tree}"
        );
    }
}

#[test]
fn the_recorder_reaches_no_front_end() {
    let tree = normal_deps("reconf-record");
    for forbidden in ["clap", "pyo3", "serialport", "indicatif", "plotters", "reconf-cli", "reconf-hw"] {
        assert!(
            !tree.lines().any(|l| l.split_whitespace().next() == Some(forbidden)),
            "reconf-record depends on {forbidden}:\n{tree}"
        );
    }
}

#[test]
fn no_std_crates_reach_no_host_only_crates() {
    for crate_name in ["reconf-protocol", "reconf-control"] {
        let tree = normal_deps(crate_name);
        for forbidden in ["serialport", "reconf-hw", "anyhow", "clap", "pyo3", "nalgebra", "clarabel", "indicatif"] {
            assert!(
                !tree.lines().any(|l| l.split_whitespace().next() == Some(forbidden)),
                "{crate_name} depends on {forbidden}:\n{tree}"
            );
        }
    }
}
