#!/usr/bin/env bash
# Builds the workspace and runs one simulated pour end to end (no hardware,
# no network): `scripts/pour.sh [pour sim options]`, default a Coke to 60 %.
set -euo pipefail
cd "$(dirname "$0")/.."
cargo build --release --workspace --bins
if [ "$#" -eq 0 ]; then set -- --drink coke --target 60; fi
exec target/release/pour sim "$@"
