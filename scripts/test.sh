#!/usr/bin/env bash
# The whole test suite: formatting, lints, and every test of the workspace
# (engine unit and data-driven tests, whole runs on the simulated cell, the
# command end to end, and Python Polars / pyarrow / DuckDB reading the runs).
# Installs what is missing first (scripts/setup.sh --test).
set -euo pipefail
cd "$(dirname "$0")/.."

scripts/setup.sh --test
export PLANRUN_PYTHON="${PLANRUN_VENV:-$HOME/.cache/planrun/venv}/bin/python"
# A test that needs the Python (or its Chromium) skips itself when
# PLANRUN_PYTHON is unset, so that `cargo test` passes on a laptop without
# them; here a skip is a failure: the whole suite runs or none of it passes.
export PLANRUN_REQUIRE_ALL=1
# Clones share one build folder (.ci/run), and cargo may reuse a test binary
# built in another clone: the snapshot tests must read this clone's snapshots.
export INSTA_WORKSPACE_ROOT="$PWD"

cargo fmt --all -- --check
cargo clippy --workspace --all-targets --quiet -- -D warnings
cargo test --workspace
# Without the stereo measurement (no OpenCV): planrun refuses it, and the
# stereo crate's OpenCV-free parts build and pass their tests.
cargo clippy --workspace --all-targets --quiet --no-default-features -- -D warnings
cargo test --workspace --no-default-features --bin planrun measurement
cargo test -p planrun-stereo --no-default-features --lib
