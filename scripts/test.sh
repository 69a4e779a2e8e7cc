#!/usr/bin/env bash
# Builds everything and runs the whole test suite (release profile: the
# end-to-end pours run the four real processes).
set -euo pipefail
cd "$(dirname "$0")/.."
# The suite's pours keep their run folders here, not in the user's data
# directory.
export POUR_RUNS_DIR="$PWD/target/test-runs"
# ... and no saved volume calibration of the user is read.
export POUR_CALIBRATION_DIR="$PWD/target/test-calibration"
rm -rf "$POUR_RUNS_DIR" "$POUR_CALIBRATION_DIR"
cargo build --release --workspace --all-targets
cargo test --release --workspace
