#!/usr/bin/env bash
# The one command that runs every test (README "Tests"); `.ci/run` calls exactly this.
# It sets up the Python reference's .venv (.ci/venv.sh), then runs the whole Rust suite,
# which includes the Rust <-> Python equivalence tests.
set -euo pipefail
cd "$(dirname "$0")/.."
source .ci/venv.sh
cargo test --workspace
