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

echo "== hardware drivers (dcoach-hw, every driver feature): pty, FIFO, I2C mock, generated frames"
cargo test -p dcoach-hw --all-features

echo "== robot binary with every driver, static for aarch64-unknown-linux-musl (DB21, 64-bit Pi)"
cargo build --release -p dcoach-agent --bin dcoach-robot --features robot-drivers --target aarch64-unknown-linux-musl
robot_bin="${CARGO_TARGET_DIR:-target}/aarch64-unknown-linux-musl/release/dcoach-robot"
file "$robot_bin"
file "$robot_bin" | grep -q "statically linked" || { echo "dcoach-robot is not statically linked" >&2; exit 1; }
qemu-aarch64-static "$robot_bin" --help >/dev/null

echo "== hw-check (every hw driver linked in), static for aarch64-unknown-linux-musl"
cargo build --release -p dcoach-hw --bin hw-check --all-features --target aarch64-unknown-linux-musl
hwcheck_bin="${CARGO_TARGET_DIR:-target}/aarch64-unknown-linux-musl/release/hw-check"
file "$hwcheck_bin"
file "$hwcheck_bin" | grep -q "statically linked" || { echo "hw-check is not statically linked" >&2; exit 1; }
qemu-aarch64-static "$hwcheck_bin" --help >/dev/null
