#!/usr/bin/env bash
# The main job on the built-in default: the thesis prototype's bistable forward model and
# inverse solves, printed as a summary, with plots written to demo-output/.
# rustup installs the pinned toolchain (rust-toolchain.toml) on first use.
set -euo pipefail
cd "$(dirname "$0")/.."
command -v cargo >/dev/null || { echo "cargo not found: install rustup (https://rustup.rs) first" >&2; exit 1; }
cargo run --release --locked --quiet -p reconf-cli -- demo --out demo-output "$@"
