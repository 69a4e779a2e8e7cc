#!/usr/bin/env bash
# Builds everything and runs the whole test suite (release profile: the
# end-to-end pours run the four real processes).
set -euo pipefail
cd "$(dirname "$0")/.."
cargo build --release --workspace --all-targets
cargo test --release --workspace
