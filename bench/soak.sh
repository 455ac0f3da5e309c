#!/usr/bin/env bash
# Soak: the robot binary on the Duckie simulator's HAL with the real clock
# (30 Hz, `--realtime`) for MINUTES (default 60), checkpointing every 30 s
# and logging every tick into small rotating segments, as an unattended
# robot would. Every 5 s it samples the process's resident memory and the
# bytes of the checkpoint and log folders; at the end it prints the tick
# lateness and work time, the allocations inside ticks, and fails when
#   - resident memory grows: the last quarter's median above the second
#     quarter's by more than 10 % + 4 MiB,
#   - any allocation or free happened inside a tick,
#   - the checkpoint or log folder outgrows what --keep and --log-keep allow,
#   - the run did not end on its own after MINUTES.
#   bash bench/soak.sh [MINUTES] [extra dcoach-robot flags...]
# SOAK_BIN=path uses that dcoach-robot (default: a release build of it).
# The suite runs a 2-minute soak with the debug build (scripts/test.sh).
set -euo pipefail
cd "$(dirname "$0")/.."
minutes="${1:-60}"
shift || true
if [[ -z "${SOAK_BIN:-}" ]]; then
  cargo build --release -q -p dcoach-robot --bin dcoach-robot
  SOAK_BIN="${CARGO_TARGET_DIR:-target}/release/dcoach-robot"
fi
dir=$(mktemp -d)
trap 'rm -rf "$dir"' EXIT
keep=3
log_keep=3
echo "== soak: $minutes real minutes of Duckie at 30 Hz ($SOAK_BIN); $(nproc) cores, load $(cut -d' ' -f1-3 /proc/loadavg)"
"$SOAK_BIN" --sim duckie --realtime --minutes "$minutes" --seed 11 --quiet \
  --eval-episodes 1 --score-every 0 --checkpoint-dir "$dir/ck" --checkpoint-every 30 --keep "$keep" \
  --log "$dir/log" --log-max-mb 1 --log-keep "$log_keep" --summary "$dir/summary.json" --save "$dir/policy.dcm" \
  "$@" >"$dir/stdout" 2>"$dir/stderr" &
pid=$!
samples="$dir/samples.tsv"
start=$SECONDS
while kill -0 "$pid" 2>/dev/null; do
  rss=$(awk '/^VmRSS:/ {print $2}' "/proc/$pid/status" 2>/dev/null || true)
  if [[ -n "$rss" ]]; then
    ck=$(du -sb "$dir/ck" 2>/dev/null | cut -f1 || echo 0)
    lg=$(du -sb "$dir/log" 2>/dev/null | cut -f1 || echo 0)
    printf '%d\t%s\t%s\t%s\n' $((SECONDS - start)) "$rss" "${ck:-0}" "${lg:-0}" >>"$samples"
  fi
  if (( SECONDS - start > minutes * 60 + 300 )); then
    kill "$pid"
    echo "soak: the run did not end 5 minutes after its $minutes minutes" >&2
    exit 1
  fi
  sleep 5
done
if ! wait "$pid"; then
  echo "soak: dcoach-robot failed:" >&2
  tail -20 "$dir/stderr" >&2
  exit 1
fi
python3 - "$dir" "$keep" "$log_keep" "$minutes" <<'PY'
import json, os, statistics, sys
d, keep, log_keep, minutes = sys.argv[1], int(sys.argv[2]), int(sys.argv[3]), float(sys.argv[4])
s = json.load(open(os.path.join(d, "summary.json")))
rows = [tuple(int(x) for x in l.split("\t")) for l in open(os.path.join(d, "samples.tsv"))]
fail = []
q = max(1, len(rows) // 4)
second = statistics.median(r[1] for r in rows[q:2 * q] or rows)
last = statistics.median(r[1] for r in rows[-q:])
print(f"samples {len(rows)} over {rows[-1][0]} s; resident memory KiB: first {rows[0][1]}, second quarter median {second:.0f}, last quarter median {last:.0f}, max {max(r[1] for r in rows)}")
if last > second * 1.10 + 4096:
    fail.append(f"resident memory grew: {second:.0f} -> {last:.0f} KiB")
l, w = s["wake_lateness_us"], s["tick_work_us"]
print(f"ticks {s['steps']} in {s['sim_minutes']:.2f} min; control thread: {s.get('realtime_setup')}")
print(f"tick lateness us: p50 {l['p50']:.1f}  p99 {l['p99']:.1f}  max {l['max']:.1f}")
print(f"tick work us:     p50 {w['p50']:.1f}  p99 {w['p99']:.1f}  max {w['max']:.1f}; deadline overruns {s['deadline_overruns']}")
a, f = s["allocations_during_ticks"], s["frees_during_ticks"]
print(f"allocations during ticks {a}, frees {f} (counting allocator: {s['allocation_counting']})")
if not s["allocation_counting"] or a or f:
    fail.append(f"allocations {a} / frees {f} during ticks (counting: {s['allocation_counting']})")
if s["steps"] < int(minutes * 60 * 30 * 0.99):
    fail.append(f"only {s['steps']} ticks")
ck = [os.path.getsize(os.path.join(d, "ck", n)) for n in os.listdir(os.path.join(d, "ck"))]
segs = [os.path.getsize(os.path.join(d, "log", n)) for n in os.listdir(os.path.join(d, "log")) if n.endswith(".dlog")]
ss = s["session"]
print(f"checkpoints: {ss['checkpoints_written']} written, {len(ck)} kept, {sum(ck)} bytes (largest {max(ck)}); failures {ss['checkpoint_failures']}")
print(f"log: {len(segs)} segments kept, {sum(segs)} bytes; records {ss['log_records']}, dropped {ss['log_dropped']}, write failures {ss['log_failures']}")
print(f"folder bytes at the samples: checkpoints max {max(r[2] for r in rows)}, log max {max(r[3] for r in rows)}")
if len(ck) > keep or max(r[2] for r in rows) > (keep + 1) * max(ck) * 1.05:
    fail.append(f"checkpoint folder outgrew --keep {keep}")
if len(segs) > log_keep or max(r[3] for r in rows) > (log_keep + 1) * (1 << 20) * 1.05 + 65536:
    fail.append(f"log folder outgrew --log-keep {log_keep}")
if ss["log_dropped"] or ss["checkpoint_failures"] or ss["log_failures"]:
    fail.append("records dropped or writes failed")
for f_ in fail:
    print("SOAK FAILED:", f_, file=sys.stderr)
print("soak: " + ("FAILED" if fail else "flat memory, no allocation in ticks, bounded folders"))
sys.exit(1 if fail else 0)
PY
