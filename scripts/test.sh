#!/usr/bin/env bash
# Sets up and runs every test of the project on a fresh machine (Rust toolchain and Python 3
# are the only prerequisites):
#   1. formatting, clippy (warnings are errors) and rustdoc (warnings are errors);
#   2. the Rust test suites of every crate (unit, integration, CLI and doc tests);
#   3. the Python tests, in a virtual environment of their own (.venv), against the pyshield
#      wheel installed there with `pip install ./crates/pyshield`, the built `shieldsim`
#      binary and the reference tools they compare with (RTAMT, Gymnasium's and
#      Stable-Baselines3's env checkers, mypy.stubtest), after ruff and mypy --strict over the
#      Python sources.
set -euo pipefail
cd "$(dirname "$0")/.."

# One optimised build serves the Rust tests, the wheel (pip runs cargo in this tree with the
# release profile) and the CLI the Python tests call, instead of a debug build beside a release
# one, so that the whole run fits CI's 30 minutes on 2 cores; the QP property tests also run
# much faster optimised. Debug assertions and overflow checks stay on, as in a debug build.
# Only this script's builds are affected: a user's `pip install` builds the plain release
# profile.
export CARGO_PROFILE_RELEASE_DEBUG_ASSERTIONS=true
export CARGO_PROFILE_RELEASE_OVERFLOW_CHECKS=true
export CARGO_PROFILE_RELEASE_DEBUG=false
# The release profile's single codegen unit and whole-program LTO (Cargo.toml) buy about 3 % of
# the shielded step's instructions at several minutes of linking every test binary: off here.
export CARGO_PROFILE_RELEASE_LTO=false
export CARGO_PROFILE_RELEASE_CODEGEN_UNITS=16

started=$SECONDS

step() { printf '\n==> [%dm%02ds] %s\n' $(((SECONDS - started) / 60)) $(((SECONDS - started) % 60)) "$*"; }

step "cargo fmt --check"
cargo fmt --all -- --check

# Clippy and rustdoc with the same profile too: the build scripts and proc-macros they compile
# (syn, serde_derive, pyo3's macros, zstd's C library, ...) are then the ones the build reuses.
step "cargo clippy (all targets, warnings are errors)"
cargo clippy --release --workspace --all-targets --locked -- -D warnings

step "cargo doc (warnings are errors)"
RUSTDOCFLAGS="-D warnings" cargo doc --release --workspace --no-deps --locked

step "cargo test (release profile, assertions on)"
cargo test --release --locked

step "Python environment (.venv)"
python3 -m venv .venv
.venv/bin/python -m pip install --quiet --upgrade pip
.venv/bin/python -m pip install --quiet -r tests/python/requirements.txt

step "pip install ./crates/pyshield (the wheel the Python tests import)"
# The README's install command (pip rebuilds and reinstalls a local directory every time).
.venv/bin/python -m pip install --quiet ./crates/pyshield
.venv/bin/python -c "import pyshield; print('pyshield', pyshield.__version__)"

step "ruff and mypy --strict (the Python package, its tests and the examples)"
.venv/bin/python -m ruff check crates/pyshield/python tests/python examples
.venv/bin/python -m ruff format --check crates/pyshield/python tests/python examples
(cd crates/pyshield/python && ../../../.venv/bin/python -m mypy --strict pyshield)

step "pytest"
cargo build --release --locked -p sim --bin shieldsim
SHIELDSIM="$PWD/target/release/shieldsim" .venv/bin/python -m pytest tests/python -q --durations=8

step "all tests passed"
