#!/usr/bin/env bash
# The one command that runs every test (README "Tests"); `.ci/run` calls exactly this.
# It sets up the Python reference's .venv (.ci/venv.sh), checks formatting (rustfmt.toml) and
# lints (clippy, warnings are errors; the workspace's allowed lints are in Cargo.toml), then
# runs the whole Rust suite, which includes the Rust <-> Python equivalence tests.
# With cargo-nextest on the machine the tests of all binaries share the cores (cargo test
# runs one test binary at a time: ≈ 220 s against ≈ 155 s here); without it, cargo test.
set -euo pipefail
cd "$(dirname "$0")/.."
source .ci/venv.sh
echo "== cargo fmt --all --check"
cargo fmt --all --check
echo "== cargo clippy --workspace --all-targets -- -D warnings"
cargo clippy --workspace --all-targets -- -D warnings
if cargo nextest --version >/dev/null 2>&1; then
  echo "== cargo nextest run --workspace (then the doc tests)"
  cargo nextest run --workspace --no-fail-fast
  cargo test --workspace --doc
else
  echo "== cargo test --workspace (cargo-nextest not found)"
  cargo test --workspace
fi
