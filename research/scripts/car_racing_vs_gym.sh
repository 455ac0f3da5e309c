#!/usr/bin/env bash
# Steps per second of our Car Racing (96x96 observation rendered every step) vs
# Gymnasium's CarRacing-v3 on this machine, one core each (taskset), measured in
# one run; prints both and the ratio, by wall clock and by CPU time (the CPU-time
# ratio is the fair one on a machine shared with other jobs).
#
# Needs python3 (>= 3.10) with venv, and PyPI access the first time (box2d ships
# wheels for CPython 3.11; otherwise its build needs `apt-get install -y swig
# build-essential`). The venv lives in bench/.venv (gitignored).
# Usage: research/scripts/car_racing_vs_gym.sh [GYM_STEPS] [OUR_STEPS]   (defaults 3000, 100000)
set -euo pipefail
cd "$(dirname "$0")/../.."
GYM_STEPS="${1:-3000}"
OUR_STEPS="${2:-100000}"
VENV=bench/.venv
if [ ! -x "$VENV/bin/python" ]; then
  python3 -m venv "$VENV"
  "$VENV/bin/pip" install --quiet --upgrade pip
  if ! "$VENV/bin/pip" install --quiet "gymnasium[box2d]==1.4.0" "pygame-ce>=2.5"; then
    command -v swig >/dev/null || apt-get install -y swig build-essential
    "$VENV/bin/pip" install --quiet "gymnasium[box2d]==1.4.0" "pygame-ce>=2.5"
  fi
fi
export CARGO_TARGET_DIR="${CARGO_TARGET_DIR:-target}"
cargo build --release -q -p dcoach-sims --example car_racing_bench
BIN="$CARGO_TARGET_DIR/release/examples/car_racing_bench"

echo "== ours: sims::car_racing, pixels rendered, $OUR_STEPS steps"
TIMEFORMAT='%U %S'
{ time taskset -c 0 "$BIN" "$OUR_STEPS" > /tmp/cr_ours.$$ ; } 2> /tmp/cr_ours_time.$$
cat /tmp/cr_ours.$$
OURS=$(awk '/steps_per_s/ {print $2}' /tmp/cr_ours.$$)
OURS_CPU=$(awk -v n="$OUR_STEPS" '{print n / ($1 + $2)}' /tmp/cr_ours_time.$$)
rm -f /tmp/cr_ours.$$ /tmp/cr_ours_time.$$

echo "== gymnasium CarRacing-v3 (state pixels rendered every step, as always), $GYM_STEPS steps"
taskset -c 0 "$VENV/bin/python" -W ignore - "$GYM_STEPS" > /tmp/cr_gym.$$ <<'PY'
import sys, time
import numpy as np
import gymnasium as gym
steps = int(sys.argv[1])
env = gym.make("CarRacing-v3")
rng = np.random.default_rng(0)
env.reset(seed=0)
n, seed = 0, 1
t0, c0 = time.perf_counter(), time.process_time()
while n < steps:
    a = np.array([rng.uniform(-1, 1), rng.uniform(0, 1), 0.0], dtype=np.float32)
    _, _, term, trunc, _ = env.step(a)
    n += 1
    if term or trunc:
        env.reset(seed=seed)
        seed += 1
dt, dc = time.perf_counter() - t0, time.process_time() - c0
print(f"gymnasium {gym.__version__}: {n} steps in {dt:.2f} s wall, {dc:.2f} s CPU")
print(f"steps_per_s {n / dt:.1f}")
print(f"cpu_steps_per_s {n / dc:.1f}")
PY
cat /tmp/cr_gym.$$
GYM=$(awk '/^steps_per_s/ {print $2}' /tmp/cr_gym.$$)
GYM_CPU=$(awk '/^cpu_steps_per_s/ {print $2}' /tmp/cr_gym.$$)
rm -f /tmp/cr_gym.$$
python3 - "$OURS" "$GYM" "$OURS_CPU" "$GYM_CPU" <<'PY'
import sys
o, g, oc, gc = map(float, sys.argv[1:])
print(f"wall clock: ours {o:.0f} steps/s, gym {g:.1f} steps/s, ratio {o / g:.1f}x")
print(f"CPU time:   ours {oc:.0f} steps/s, gym {gc:.1f} steps/s, ratio {oc / gc:.1f}x")
PY
