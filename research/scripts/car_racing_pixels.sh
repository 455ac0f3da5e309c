#!/usr/bin/env bash
# Car Racing from pixels with the simulated teacher: SEEDS runs of MINUTES
# simulated minutes (two at a time), the mean score per minute over runs, and
# each learned policy scored on 100 random tracks without a teacher.
#   bash research/scripts/car_racing_pixels.sh ENCODER OUTDIR [extra dcoach-robot flags]
# Env: SEEDS (default "1 2 3 4 5"), MINUTES (20), TRACKS (100).
set -euo pipefail
enc=$1; out=$2; shift 2
seeds=${SEEDS:-1 2 3 4 5}; minutes=${MINUTES:-20}; tracks=${TRACKS:-100}
bin=${CARGO_TARGET_DIR:-target}/release
mkdir -p "$out"
run() {
  "$bin/dcoach-robot" --sim car-racing --teacher simulated --encoder "$enc" --minutes "$minutes" \
    --seed "$1" --eval-episodes 0 --quiet --summary "$out/seed$1.json" --save "$out/policy$1.dcm" "${@:2}" \
    > "$out/seed$1.log" 2>&1
}
set -- "$@"
pids=()
for s in $seeds; do
  run "$s" "$@" & pids+=($!)
  if [ ${#pids[@]} -ge 2 ]; then wait "${pids[0]}"; pids=("${pids[@]:1}"); fi
done
wait
python3 - "$out" "$minutes" $seeds <<'PY'
import json, sys
out, minutes, seeds = sys.argv[1], int(float(sys.argv[2])), sys.argv[3:]
per = []
for s in seeds:
    d = json.load(open(f"{out}/seed{s}.json"))
    m = [[] for _ in range(minutes)]
    for e in d["episodes"]:
        if e["end"] == "run_end":
            continue
        k = min(max(int(-(-e["end_minute"] // 1)), 1), minutes)
        m[k - 1].append(e["return"])
    per.append([sum(v) / len(v) if v else None for v in m])
    print(f"seed {s}: corrections {d['corrections']}, tick work p50 {d['tick_work_us']['p50']:.0f} us, "
          f"allocations during ticks {d['allocations_during_ticks']}")
print("| minute | " + " | ".join(f"seed {s}" for s in seeds) + " | mean |")
print("|---" * (len(seeds) + 2) + "|")
for k in range(minutes):
    vals = [p[k] for p in per]
    have = [v for v in vals if v is not None]
    mean = sum(have) / len(have) if have else float("nan")
    print(f"| {k + 1} | " + " | ".join("-" if v is None else f"{v:.0f}" for v in vals) + f" | {mean:.1f} |")
PY
for s in $seeds; do
  # The policy file records how it is driven (made symmetric after
  # --settings refined's mirror twins); eval drives it so.
  echo "== seed $s: learned policy, $tracks tracks, no teacher"
  "$bin/dcoach" eval --env car-racing --policy "$out/policy$s.dcm" --tracks "$tracks" --json "$out/eval$s.json" | sed -n '1p;$p'
done
