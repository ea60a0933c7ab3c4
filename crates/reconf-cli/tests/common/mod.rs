//! Running the built `reconf-cli` binary from the integration tests.
#![allow(dead_code)] // each test binary uses its own subset

use std::process::{Command, Output};

use serde_json::Value;

/// Runs `reconf-cli` with `args` and returns what it printed and its status.
pub fn cli(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_reconf-cli")).args(args).output().expect("run reconf-cli")
}

/// What a run printed on stdout, as text.
pub fn stdout(out: &Output) -> String {
    String::from_utf8_lossy(&out.stdout).into_owned()
}

/// What a run printed on stderr, as text.
pub fn stderr(out: &Output) -> String {
    String::from_utf8_lossy(&out.stderr).into_owned()
}

/// Runs a command that must succeed and print one JSON document.
pub fn json(args: &[&str]) -> Value {
    let out = cli(args);
    assert!(out.status.success(), "{args:?}: {}", String::from_utf8_lossy(&out.stderr));
    serde_json::from_slice(&out.stdout).expect("one JSON document")
}

/// The numbers of a JSON array.
pub fn floats(v: &Value) -> Vec<f64> {
    v.as_array().expect("array").iter().map(|x| x.as_f64().expect("number")).collect()
}

/// Writes `text` to `name` in a temporary folder of this test binary and process.
pub fn temp_file(name: &str, text: &str) -> std::path::PathBuf {
    let dir = std::env::temp_dir().join(format!("reconf-{}-{}", env!("CARGO_CRATE_NAME"), std::process::id()));
    std::fs::create_dir_all(&dir).expect("temp dir");
    let path = dir.join(name);
    std::fs::write(&path, text).expect("write");
    path
}

/// `--format json`, for the end of an argument list.
pub const JSON: &[&str] = &["--format", "json"];

/// The arguments of `solve-shape --tendons three` on `stack` (`["--modules", "2"]`,
/// `["--stack", path]`, ...) with the SVJ stiffnesses and tendon displacements given, then
/// `rest` (e.g. [`JSON`]).
pub fn three_tendons<'a>(stack: &[&'a str], stiffness: &'a str, tendon_mm: &'a str, rest: &[&'a str]) -> Vec<&'a str> {
    let mut args = vec!["solve-shape"];
    args.extend_from_slice(stack);
    args.extend(["--tendons", "three", "--stiffness", stiffness, "--tendon-mm", tendon_mm]);
    args.extend_from_slice(rest);
    args
}

/// The arguments of `simulate` on `stack` that settle without gravity and print JSON:
/// `simulate STACK COMMAND --settle --steps STEPS --gravity off --format json`, with
/// `command` e.g. `["--tendon-mm", "7,2.5,0"]`.
pub fn settle_without_gravity<'a>(stack: &[&'a str], command: &[&'a str], steps: &'a str) -> Vec<&'a str> {
    let mut args = vec!["simulate"];
    args.extend_from_slice(stack);
    args.extend_from_slice(command);
    args.extend(["--settle", "--steps", steps, "--gravity", "off"]);
    args.extend_from_slice(JSON);
    args
}
