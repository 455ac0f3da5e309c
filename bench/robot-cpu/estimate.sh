#!/usr/bin/env bash
# Estimates each preset's control-tick time on the robots' CPUs (Raspberry Pi
# 3B+: Cortex-A53 @ 1.4 GHz; Jetson Nano: Cortex-A57 @ 1.43 GHz) from
# instruction counts of the aarch64 and armv7 builds under qemu-user with a
# TCG plugin (insncount.c beside this script): for every `dcoach-robot bench`
# measure, (count with --calls 1+K) - (count with --calls 1), over K, is one
# call's instructions; estimate.py turns them into µs with assumed IPC ranges.
# An estimate, not a measurement: see README.md.
#
#   bash bench/robot-cpu/estimate.sh [--no-build] [--arch aarch64|armv7|both]
#                                    [--identity] [--force]
#   --no-build  use the binaries as they are (else cargo builds them first)
#   --arch      which build(s) to count (default both)
#   --identity  also run the armv7 build's Cart-Pole desk run under qemu-arm and
#               compare its weights_sha256 with the native (x86-64) build's
#   --force     recount even where a count is newer than binary and plugin
# Environment: K (calls in the difference, default 10), JOBS (parallel qemu
# runs, default 2), OUT (default target/robot-cpu), ARMV7_TARGET_DIR (default
# target/armv7-a53: the armv7 build's RUSTFLAGS would invalidate target/),
# MEASURES (space-separated names to count, default every bench measure;
# the table then also uses counts left from earlier runs).
set -euo pipefail
self="$(cd "$(dirname "$0")" && pwd)/$(basename "$0")"
cd "$(dirname "$0")/../.."
here=bench/robot-cpu
out="${OUT:-target/robot-cpu}"
k="${K:-10}"
jobs="${JOBS:-2}"
tdir="${CARGO_TARGET_DIR:-target}"
a7dir="${ARMV7_TARGET_DIR:-target/armv7-a53}"
build=1 arch=both identity=0 force=0
while [[ $# -gt 0 ]]; do
  case "$1" in
    --no-build) build=0 ;;
    --arch) shift; arch="${1:?--arch needs aarch64, armv7 or both}" ;;
    --identity) identity=1 ;;
    --force) force=1 ;;
    -h|--help) sed -n 2,23p "$self"; exit 0 ;;
    *) echo "estimate.sh: unknown argument $1 (see --help)" >&2; exit 2 ;;
  esac
  shift
done
case "$arch" in aarch64|armv7|both) ;; *) echo "--arch: aarch64, armv7 or both" >&2; exit 2 ;; esac
want() { [[ "$arch" == both || "$arch" == "$1" ]]; }

bin64="$tdir/aarch64-unknown-linux-musl/release/dcoach-robot"
bin7="$a7dir/armv7-unknown-linux-gnueabihf/release/dcoach-robot"
native="$tdir/release/dcoach-robot"
sysroot7=/usr/arm-linux-gnueabihf
mkdir -p "$out"

# --- qemu-user with plugin support (the static qemu-user-static has none) ---
for q in qemu-aarch64 qemu-arm; do
  if ! command -v "$q" >/dev/null || ! "$q" -h 2>/dev/null | grep -q -- '-plugin'; then
    echo "estimate.sh: needs a dynamically linked $q with TCG plugin support:" >&2
    echo "  apt-get install --no-install-recommends qemu-user   (Debian 12: QEMU 7.2, plugins enabled)" >&2
    exit 1
  fi
done
plugin="$out/libinsncount.so"
if [[ ! -e "$plugin" || "$here/insncount.c" -nt "$plugin" ]]; then
  gcc -O2 -Wall -Wextra -shared -fPIC -o "$plugin" "$here/insncount.c"
fi

# --- builds ---
if [[ $build == 1 ]]; then
  if want aarch64; then
    echo "== build aarch64-unknown-linux-musl (desk + drivers)"
    cargo build --release -q -p dcoach-robot --bin dcoach-robot --features drivers \
      --target aarch64-unknown-linux-musl
  fi
  if want armv7; then
    rustup target list --installed | grep -qx armv7-unknown-linux-gnueabihf ||
      rustup target add armv7-unknown-linux-gnueabihf
    echo "== build armv7-unknown-linux-gnueabihf, -C target-cpu=cortex-a53, in $a7dir"
    a7() {
      CARGO_TARGET_DIR="$a7dir" RUSTFLAGS="-C target-cpu=cortex-a53" \
      CARGO_TARGET_ARMV7_UNKNOWN_LINUX_GNUEABIHF_LINKER=arm-linux-gnueabihf-gcc \
        cargo build --release -q -p dcoach-robot --bin dcoach-robot \
        --target armv7-unknown-linux-gnueabihf "$@"
    }
    a7 --features drivers || { echo "   drivers failed; default features"; a7; }
  fi
  if [[ $identity == 1 ]]; then
    echo "== build native (x86-64)"
    cargo build --release -q -p dcoach-robot --bin dcoach-robot
  fi
fi

# --- counts ---
names=${MEASURES:-$(sed -n '/^pub const NAMES/,/^];/p' agent/src/bench.rs | grep -o '"[a-z_]*"' | tr -d '"')}
run_one() { # ARCH NAME CALLS
  local a="$1" n="$2" c="$3" f="$out/counts/$1/$2.$3.txt"
  local b="$bin64" q=(qemu-aarch64)
  [[ "$a" == armv7 ]] && { b="$bin7"; q=(qemu-arm -L "$sysroot7"); }
  if [[ $force == 0 && -s "$f" && "$f" -nt "$b" && "$f" -nt "$plugin" ]]; then return 0; fi
  "${q[@]}" -plugin "$plugin,out=$f.tmp" "$b" bench --only "$n" --calls "$c" >/dev/null
  mv "$f.tmp" "$f"
}
export -f run_one
export out force bin64 bin7 plugin sysroot7
t0=$(date +%s)
jobs_list=()
for a in aarch64 armv7; do
  want "$a" || continue
  b="$bin64"; [[ "$a" == armv7 ]] && b="$bin7"
  [[ -x "$b" ]] || { echo "estimate.sh: $b is missing (drop --no-build)" >&2; exit 1; }
  mkdir -p "$out/counts/$a"
  for n in $names; do jobs_list+=("$a $n 1" "$a $n $((1 + k))"); done
done
echo "== counting instructions: ${#jobs_list[@]} qemu runs, $jobs at a time ($(qemu-aarch64 --version | head -1))"
printf '%s\n' "${jobs_list[@]}" | xargs -P "$jobs" -L 1 bash -c 'run_one "$@"' _
echo "   counted in $(( $(date +%s) - t0 )) s"

archs=(); want aarch64 && archs+=(aarch64); want armv7 && archs+=(armv7)
rev=$(git rev-parse --short HEAD 2>/dev/null || echo unknown)
git diff --quiet HEAD -- agent hw 2>/dev/null || rev="$rev + uncommitted changes in agent/ or hw/"
echo "   source: $rev; binaries: $(date -r "$bin64" '+%F %T' 2>/dev/null || echo -) (aarch64), $(date -r "$bin7" '+%F %T' 2>/dev/null || echo -) (armv7)"
python3 "$here/estimate.py" --counts "$out/counts" --k "$k" --archs "${archs[@]}" \
  --json "$out/estimate.json"

# --- armv7 bit-identity (Cart-Pole desk run) ---
if [[ $identity == 1 ]]; then
  echo "== bit-identity: --sim cartpole --minutes 2 --seed 7, armv7 under qemu-arm vs native x86-64"
  args=(--sim cartpole --minutes 2 --seed 7 --quiet --eval-episodes 3)
  "$native" "${args[@]}" --summary "$out/ident-x86_64.json" >/dev/null
  qemu-arm -L "$sysroot7" "$bin7" "${args[@]}" --summary "$out/ident-armv7.json" >/dev/null
  python3 - "$out/ident-x86_64.json" "$out/ident-armv7.json" <<'PY'
import json, sys
a, b = (json.load(open(p))["weights_sha256"] for p in sys.argv[1:])
print(f"x86-64 {a}\narmv7  {b}\n{'IDENTICAL' if a == b else 'DIFFERENT'}")
PY
fi
