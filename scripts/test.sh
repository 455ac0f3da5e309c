#!/usr/bin/env bash
# The whole test suite (README command 2): installs what it needs, then runs
# every check CI runs.
set -euo pipefail
cd "$(dirname "$0")/.."
# --long adds the long tier: the shipped learning results re-measured
# (tests/tests/long_results.rs; about 7 more minutes). CI runs without it.
long=0
case ${1:-} in
  --long) long=1 ;;
  "") ;;
  *) echo "usage: bash scripts/test.sh [--long]" >&2; exit 2 ;;
esac
# Each stage prints the time since the start and how long it took from a
# fresh checkout on the 2-core development machine (crates downloaded,
# nothing built: 26.4 minutes in all; README), most of it compiling; after a
# change to the agent, stages take about half as long.
stage() { printf '== [%d:%02d] %s (cold: %s)\n' $((SECONDS / 60)) $((SECONDS % 60)) "$1" "$2"; }
trap 'if [[ -n "${soak_pid:-}" ]]; then kill "$soak_pid" 2>/dev/null || true; fi; printf "== [%d:%02d] the suite ends\n" $((SECONDS / 60)) $((SECONDS % 60))' EXIT
bash scripts/setup.sh

stage "no_std core for a microcontroller target (thumbv7em-none-eabihf)" 0:47
cargo build -p dcoach-agent --no-default-features --target thumbv7em-none-eabihf

stage "workspace tests" 11:48
cargo test --workspace

stage "hardware drivers (dcoach-hw, every driver feature): pty, FIFO, I2C mock, generated frames" 1:55
cargo test -p dcoach-hw --all-features

stage "the robot app's robot build (every driver, no simulator): robot.toml files, hw-check against this machine" 1:12
cargo test -p dcoach-robot --no-default-features --features drivers
robot_tree=$(cargo tree -p dcoach-robot --no-default-features --features drivers -e normal --target aarch64-unknown-linux-musl)
if grep -q "dcoach-sims" <<<"$robot_tree"; then echo "the robot build links dcoach-sims" >&2; exit 1; fi
echo "cargo tree: the robot build depends on $(grep -o 'dcoach-[a-z]*' <<<"$robot_tree" | sort -u | tr '\n' ' ')(no dcoach-sims)"

stage "the robot build, static for aarch64-unknown-linux-musl (DB21, 64-bit Pi): dcoach-robot and hw-check" 1:18
cargo build --release -p dcoach-robot --no-default-features --features drivers --target aarch64-unknown-linux-musl
xdir=$(mktemp -d)
for b in dcoach-robot hw-check; do
  bin="${CARGO_TARGET_DIR:-target}/aarch64-unknown-linux-musl/release/$b"
  file "$bin"
  file "$bin" | grep -q "statically linked" || { echo "$b is not statically linked" >&2; exit 1; }
  qemu-aarch64-static "$bin" --help >/dev/null
  cp "$bin" "$xdir/robot-build-$b"
done
if qemu-aarch64-static "$xdir/robot-build-dcoach-robot" --sim cartpole 2>"$xdir/refused"; then
  echo "the robot build ran a desk world" >&2; exit 1
fi
grep -q "robot build" "$xdir/refused" || { cat "$xdir/refused" >&2; exit 1; }
echo "robot build: static, refuses --sim with: $(cat "$xdir/refused")"

stage "the desk build for aarch64 (the simulated worlds, for the exactness checks below)" 0:29
cargo build --release -p dcoach-robot --bin dcoach-robot --target aarch64-unknown-linux-musl
robot_bin="${CARGO_TARGET_DIR:-target}/aarch64-unknown-linux-musl/release/dcoach-robot"
file "$robot_bin" | grep -q "statically linked" || { echo "dcoach-robot (desk) is not statically linked" >&2; exit 1; }

stage "cross-architecture exactness: the same Cart-Pole desk run natively (x86-64) and as the aarch64 build under qemu" 3:28
# (debug builds: the workspace tests built them; the numeric crates are optimised in dev too)
cargo build -p dcoach-robot --bin dcoach-robot -p dcoach-host --bin dcoach
native_bin="${CARGO_TARGET_DIR:-target}/debug/dcoach-robot"
dcoach_bin="${CARGO_TARGET_DIR:-target}/debug/dcoach"
# The 2-minute real-clock soak mostly sleeps: it runs beside the qemu stages
# and is reported by its own stage below.
SOAK_BIN="$native_bin" bash bench/soak.sh 2 >"$xdir/soak.log" 2>&1 &
soak_pid=$!
desk_args=(--sim cartpole --minutes 2 --seed 7 --quiet --eval-episodes 3 --checkpoint-every 20 --out "$xdir/runs")
"$native_bin" "${desk_args[@]}" --summary "$xdir/x86_64.json" --checkpoint-dir "$xdir/x86_64-ck" --log "$xdir/x86_64-log"
qemu-aarch64-static "$robot_bin" "${desk_args[@]}" --summary "$xdir/aarch64.json" --checkpoint-dir "$xdir/aarch64-ck" --log "$xdir/aarch64-log"
field() { grep -o "\"$2\": *[^,}]*" "$1" | head -1 | sed 's/^[^:]*: *//; s/"//g'; }
for arch in x86_64 aarch64; do
  s="$xdir/$arch.json"
  echo "$arch: corrections $(field "$s" corrections), final policy mean $(field "$s" final_policy_mean), allocations during ticks $(field "$s" allocations_during_ticks), weights_sha256 $(field "$s" weights_sha256)"
  grep -q '"steps": 2700,' "$s" || { echo "$arch desk run: expected 2700 steps" >&2; exit 1; }
  [[ "$(field "$s" allocations_during_ticks)" == 0 ]] || { echo "$arch desk run allocated during ticks" >&2; exit 1; }
  (( $(field "$s" corrections) > 100 )) || { echo "$arch desk run: too few corrections" >&2; exit 1; }
done
[[ "$(field "$xdir/x86_64.json" weights_sha256)" == "$(field "$xdir/aarch64.json" weights_sha256)" ]] \
  || { echo "weights differ between x86-64 and aarch64" >&2; exit 1; }
echo "identical weights_sha256 on x86-64 and aarch64 (qemu)"
stage "the same Cart-Pole run with the mini-batch steps on a worker thread (--learner offload), replayed here from the aarch64 log" 0:06
off_args=("${desk_args[@]}" --learner offload)
"$native_bin" "${off_args[@]}" --summary "$xdir/off-x86_64.json"
qemu-aarch64-static "$robot_bin" "${off_args[@]}" --summary "$xdir/off-aarch64.json" --checkpoint-dir "$xdir/off-ck" --log "$xdir/off-log"
for arch in x86_64 aarch64; do
  s="$xdir/off-$arch.json"
  echo "$arch offload: corrections $(field "$s" corrections), batch_delay $(field "$s" batch_delay), weights_sha256 $(field "$s" weights_sha256)"
  [[ "$(field "$s" batch_delay)" == 1 && "$(field "$s" allocations_during_ticks)" == 0 ]] || { echo "$arch offload run: not offloaded, or allocated" >&2; exit 1; }
done
[[ "$(field "$xdir/off-x86_64.json" weights_sha256)" == "$(field "$xdir/off-aarch64.json" weights_sha256)" ]] \
  || { echo "offload weights differ between x86-64 and aarch64" >&2; exit 1; }
[[ "$(field "$xdir/off-x86_64.json" weights_sha256)" != "$(field "$xdir/x86_64.json" weights_sha256)" ]] \
  || { echo "the offload run learnt the inline run's weights: not deferred?" >&2; exit 1; }
"$dcoach_bin" replay "$xdir/off-log" --checkpoint "$(ls "$xdir"/off-ck/ckpt-*.dck | tail -1)"
echo "identical offload weights_sha256 on x86-64 and aarch64 (qemu), replayed exactly"
stage "the same for short Car Racing (pixels, refined settings: two heads, motion, mirror twins) and Duckie runs" 3:01
# Short, because every float operation is emulated: 0.1 simulated minutes of
# Car Racing take about a minute under qemu.
short_run() { # short_run NAME SIM MINUTES [FLAGS...]
  local name=$1 sim=$2 minutes=$3; shift 3
  local args=(--sim "$sim" --minutes "$minutes" --seed 7 --quiet --eval-episodes 0 "$@")
  "$native_bin" "${args[@]}" --summary "$xdir/$name-x86_64.json" --save "$xdir/$name-x86_64.dcm" >/dev/null
  qemu-aarch64-static "$robot_bin" "${args[@]}" --summary "$xdir/$name-aarch64.json" --save "$xdir/$name-aarch64.dcm" >/dev/null
  local a b
  a=$(field "$xdir/$name-x86_64.json" weights_sha256)
  b=$(field "$xdir/$name-aarch64.json" weights_sha256)
  echo "$name: corrections $(field "$xdir/$name-x86_64.json" corrections), weights_sha256 x86-64 $a, aarch64 $b"
  (( $(field "$xdir/$name-x86_64.json" corrections) > 20 )) || { echo "$name: too few corrections to test learning" >&2; exit 1; }
  [[ "$a" == "$b" ]] || { echo "$name: weights differ between x86-64 and aarch64" >&2; exit 1; }
}
short_run car-racing car-racing 0.1 --encoder models/encoder-car-racing.dcm --settings refined
short_run car-racing-offload car-racing 0.1 --encoder models/encoder-car-racing.dcm --settings refined --learner offload
# Duckie learns off the control thread by default (--learner offload).
short_run duckie duckie 0.15
short_run duckie-inline duckie 0.15 --learner inline
for w in car-racing duckie; do
  [[ "$(field "$xdir/$w-x86_64.json" weights_sha256)" != "$(field "$xdir/$w-$([[ $w == duckie ]] && echo inline || echo offload)-x86_64.json" weights_sha256)" ]] \
    || { echo "$w: inline and offload learnt the same weights: not deferred?" >&2; exit 1; }
done
echo "identical weights_sha256 on x86-64 and aarch64 (qemu) for Car Racing and Duckie, inline and offload"
stage "replay of the aarch64 run's session log on this x86-64 workstation" 0:01
"$dcoach_bin" replay "$xdir/aarch64-log" --checkpoint "$(ls "$xdir"/aarch64-ck/ckpt-*.dck | tail -1)"
"$dcoach_bin" inspect "$(ls "$xdir"/aarch64-ck/ckpt-*.dck | tail -1)"
if rustup target list --installed | grep -qx armv7-unknown-linux-musleabihf; then
  stage "the same desk run as the armv7 build under qemu (DB18/DB19)" "not measured"
  cargo build --release -p dcoach-robot --bin dcoach-robot --target armv7-unknown-linux-musleabihf
  arm_bin="${CARGO_TARGET_DIR:-target}/armv7-unknown-linux-musleabihf/release/dcoach-robot"
  file "$arm_bin" | grep -q "statically linked" || { echo "armv7 dcoach-robot is not statically linked" >&2; exit 1; }
  qemu-arm-static "$arm_bin" "${desk_args[@]}" --summary "$xdir/armv7.json"
  [[ "$(field "$xdir/armv7.json" weights_sha256)" == "$(field "$xdir/x86_64.json" weights_sha256)" ]] \
    || { echo "weights differ between x86-64 and armv7" >&2; exit 1; }
  echo "identical weights_sha256 on armv7 (qemu)"
else
  echo "(armv7-unknown-linux-musleabihf not installed: armv7 run skipped)"
fi
stage "soak: the robot binary on the Duckie simulator with the real clock for 2 minutes beside the qemu stages: flat memory, no allocation in ticks, bounded folders (bench/soak.sh; an hour by hand)" "0:00 (ran beside)"
soak_rc=0
wait "$soak_pid" || soak_rc=$?
cat "$xdir/soak.log"
(( soak_rc == 0 )) || { echo "the soak failed" >&2; exit 1; }
stage "every command of README.md and docs/usage.md that needs no robot and no person, shortened (scripts/doc_commands.sh)" 0:14
bash scripts/doc_commands.sh
if (( long )); then
  stage "long tier: Cart-Pole's paper curve over seeds 0..29 and Duckie alone on fresh seeds 100..109, 10 minutes each (release)" "7:00 after the rest"
  cargo test --release -p dcoach-tests --test long_results -- --ignored --nocapture --test-threads 1
fi
rm -rf "$xdir"
