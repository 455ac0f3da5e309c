#!/usr/bin/env bash
# Steps per second of our Car Racing (pixels rendered) vs Gymnasium's CarRacing-v3 on
# this machine, one core each, measured in one run; prints the ratio.
#
# Needs: python3 (>= 3.10) with venv, a C++ compiler and swig (for box2d's wheel build:
# `apt-get install -y swig build-essential`), network access to PyPI the first time.
# Usage: bench/car_racing_vs_gym.sh [STEPS]   (default 3000 gym steps, 100000 ours)
set -euo pipefail
cd "$(dirname "$0")/.."
STEPS="${1:-3000}"
VENV=bench/.venv
if [ ! -x "$VENV/bin/python" ]; then
  command -v swig >/dev/null || { echo "installing swig (needs root)"; apt-get install -y swig; }
  python3 -m venv "$VENV"
  "$VENV/bin/pip" install --quiet --upgrade pip
  "$VENV/bin/pip" install --quiet "gymnasium[box2d]==1.4.0" "pygame-ce>=2.5" || \
    "$VENV/bin/pip" install --quiet "gymnasium[box2d]>=1.0,<2" 
fi

echo "== ours (release build, one thread)"
CARGO_TARGET_DIR="${CARGO_TARGET_DIR:-target}" cargo build --release -q -p dcoach-host
BIN="${CARGO_TARGET_DIR:-target}/release/dcoach"
OURS=$(taskset -c 0 "$BIN" bench --env car-racing --steps 100000 --seed 0 | tee /dev/stderr | awk '/steps_per_s/ {print $2}')

echo "== gymnasium CarRacing-v3 (state pixels rendered every step, as always)"
GYM=$(taskset -c 0 "$VENV/bin/python" - "$STEPS" <<'PY' | tee /dev/stderr | awk '/steps_per_s/ {print $2}'
import sys, time
import numpy as np
import gymnasium as gym
steps = int(sys.argv[1])
env = gym.make("CarRacing-v3")
rng = np.random.default_rng(0)
env.reset(seed=0)
n = 0
t0 = time.perf_counter()
seed = 1
while n < steps:
    a = np.array([rng.uniform(-1, 1), rng.uniform(0, 1), 0.0], dtype=np.float32)
    _, _, term, trunc, _ = env.step(a)
    n += 1
    if term or trunc:
        env.reset(seed=seed); seed += 1
dt = time.perf_counter() - t0
print(f"gymnasium {gym.__version__}: {n} steps in {dt:.2f} s")
print(f"steps_per_s {n / dt:.1f}")
PY
)
python3 -c "print(f'ratio ours/gym = {float($OURS)/float($GYM):.1f}x  (ours {float($OURS):.0f} steps/s, gym {float($GYM):.1f} steps/s)')"
