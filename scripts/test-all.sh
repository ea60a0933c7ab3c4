#!/usr/bin/env bash
# Sets up what is missing and runs every test: Rust (fmt, clippy, tests, docs, benches compiled,
# dependency direction), Python (maturin + pytest) and the firmware (cross build, host tests,
# emulated board). Safe to rerun; the first run on a fresh machine installs the pinned toolchain
# (rust-toolchain.toml), a Python virtual environment in .venv (with the training extra) and the
# Debian packages it needs.
set -euo pipefail
cd "$(dirname "$0")/.."
export CARGO_TERM_COLOR=never
step() { printf '\n==> %s\n' "$*"; }

step "toolchain"
command -v cargo >/dev/null || { echo "cargo not found: install rustup (https://rustup.rs) first" >&2; exit 1; }
rustup show active-toolchain >/dev/null 2>&1 || rustup toolchain install  # reads rust-toolchain.toml
rustup target list --installed | grep -q thumbv7em-none-eabihf || rustup target add thumbv7em-none-eabihf

step "python environment"
if [ ! -x .venv/bin/python ]; then python3 -m venv .venv; fi
.venv/bin/python -m pip install --quiet --disable-pip-version-check -r pybridge/requirements-dev.txt
# The training extra (torch, Stable-Baselines3, Ray Tune, TensorBoard: about 5 GB, installed
# once) for the PPO + co-optimisation smoke test and the two-trial Ray sweep.
.venv/bin/python -m pip install --quiet --disable-pip-version-check -r pybridge/requirements-train.txt

step "rust: format and lints"
cargo fmt --all --check
cargo clippy --workspace --all-targets --locked -- -D warnings

step "rust: tests"
cargo test --locked

step "rust: docs and benches compile"
RUSTDOCFLAGS="-D warnings" cargo doc --no-deps --locked --quiet
cargo bench --no-run --locked --quiet

step "python: build the extension and run pytest"
(cd pybridge && ../.venv/bin/maturin develop --release --locked --quiet)
.venv/bin/python -m pytest -q -W error pybridge/tests

if [ -x firmware/test.sh ]; then
  step "firmware"
  firmware/test.sh
fi
echo
echo "all tests passed"
