//! Running the built `reconf-cli` binary from the integration tests.

use std::process::{Command, Output};

use serde_json::Value;

/// Runs `reconf-cli` with `args` and returns what it printed and its status.
pub fn cli(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_reconf-cli")).args(args).output().expect("run reconf-cli")
}

/// Runs a command that must succeed and print one JSON document.
pub fn json(args: &[&str]) -> Value {
    let out = cli(args);
    assert!(out.status.success(), "{args:?}: {}", String::from_utf8_lossy(&out.stderr));
    serde_json::from_slice(&out.stdout).expect("one JSON document")
}
