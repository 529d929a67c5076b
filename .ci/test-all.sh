#!/usr/bin/env bash
# The one command that runs every test (README "Tests"); `.ci/run` calls exactly this.
# It sets up the Python reference's .venv (.ci/venv.sh), checks formatting (rustfmt.toml) and
# lints (clippy, warnings are errors; the workspace's allowed lints are in Cargo.toml), then
# runs the whole Rust suite, which includes the Rust <-> Python equivalence tests.
set -euo pipefail
cd "$(dirname "$0")/.."
source .ci/venv.sh
echo "== cargo fmt --all --check"
cargo fmt --all --check
echo "== cargo clippy --workspace --all-targets -- -D warnings"
cargo clippy --workspace --all-targets -- -D warnings
cargo test --workspace
