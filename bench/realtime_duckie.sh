#!/usr/bin/env bash
# Real-clock run of the Duckie desk job: MINUTES (default 10) at the camera's
# 30 Hz with `--realtime` (clock_nanosleep to absolute deadlines, SCHED_FIFO
# and mlockall when permitted), then the tick wake-up lateness, the tick work
# time and the allocations counted inside ticks, from the run's summary.
#   bash bench/realtime_duckie.sh [MINUTES] [extra dcoach-robot flags...]
set -euo pipefail
cd "$(dirname "$0")/.."
minutes="${1:-10}"
shift || true
out="${BENCH_OUT:-bench/out}"
mkdir -p "$out"
summary="$out/realtime_duckie_${minutes}min.json"
cargo build --release -q -p dcoach-robot --bin dcoach-robot
bin="${CARGO_TARGET_DIR:-target}/release/dcoach-robot"
echo "== $minutes real minutes at 30 Hz (Duckie, right lane, simulated teacher); $(nproc) cores, load $(cut -d' ' -f1-3 /proc/loadavg)"
"$bin" --sim duckie --task right-lane --realtime --minutes "$minutes" --eval-episodes 3 \
    --summary "$summary" --quiet "$@"
python3 - "$summary" <<'PY'
import json, sys
s = json.load(open(sys.argv[1]))
l, w = s["wake_lateness_us"], s["tick_work_us"]
print(f"ticks {s['steps']} in {s['sim_minutes']:.2f} min at {s['rate_hz']} Hz; control thread: {s.get('realtime_setup')}")
print(f"wake-up lateness us: p50 {l['p50']:.1f}  p99 {l['p99']:.1f}  max {l['max']:.1f}  mean {l['mean']:.1f}")
print(f"tick work us:        p50 {w['p50']:.1f}  p99 {w['p99']:.1f}  max {w['max']:.1f}  mean {w['mean']:.1f}")
for k, what in (("sense_us", "  sensing (sim render, encoder)"), ("agent_work_us", "  act, learn, record")):
    if k in s:
        v = s[k]
        print(f"{what + ' us:':<21}p50 {v['p50']:.1f}  p99 {v['p99']:.1f}  max {v['max']:.1f}  mean {v['mean']:.1f}")
print(f"deadline overruns {s['deadline_overruns']}  sense failures {s['sense_failures']}")
print(f"learner {s['config'].get('learner')} (D {s['config'].get('batch_delay')}): mini-batch jobs late {s.get('batch_overruns')}, waited {s.get('batch_wait_us', 0):.0f} us")
print(f"allocations during ticks {s['allocations_during_ticks']}  frees {s['frees_during_ticks']}  (counting allocator: {s['allocation_counting']})")
eps = s["episodes"]
print(f"episodes {len(eps)}; track fraction of the last five: " + ", ".join(f"{100*e['track_fraction']:.0f} %" for e in eps[-5:]))
PY
