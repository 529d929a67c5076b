#!/usr/bin/env bash
# The one command that runs every test (README "Tests"). `.ci/run` calls exactly this.
set -euo pipefail
cd "$(dirname "$0")/.."
cargo test --workspace --all-targets
