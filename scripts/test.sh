#!/usr/bin/env bash
# The whole test suite (README command 2): installs what it needs, then runs
# every check CI runs.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh

echo "== no_std core for a microcontroller target (thumbv7em-none-eabihf)"
cargo build -p dcoach-agent --no-default-features --target thumbv7em-none-eabihf

echo "== workspace tests"
cargo test --workspace
