#!/usr/bin/env python3
"""Turns qemu instruction counts of `dcoach-robot bench --only NAME --calls N`
into estimated control-tick times on the robots' CPUs (estimate.sh runs it).

One call's instructions = (count at --calls 1+K - count at --calls 1) / K.
Time = instructions / (IPC x clock), with an assumed IPC range per CPU and
build (README.md says why). An estimate: it ignores cache misses and DRAM
bandwidth, the divider's latency, branch mispredictions, and the kernel.
"""
import argparse
import json
import os
import sys

CLASSES = ["insns", "mem", "fma", "fp_simd", "other", "vec128"]

# (name, clock GHz, {build: (IPC low, IPC high)}). Why these: README.md.
CPUS = [
    ("A53", "Pi 3B+ Cortex-A53", 1.4, {"aarch64": (0.7, 1.1), "armv7": (0.7, 1.2)}),
    ("A57", "Nano Cortex-A57", 1.43, {"aarch64": (1.1, 1.7), "armv7": (1.2, 1.9)}),
]

RATE_HZ = {"cartpole": 22.5, "car_racing_paper": 20.5, "car_racing_refined": 20.5, "duckie": 30.0}

# Per preset: rows of (what, {measure: weight}). The periodic replay step
# (buffer_update_interval 10) runs on every 10th tick, corrected or not.
PRESETS = {
    "cartpole": [
        ("plain tick", {"cartpole_act": 1}),
        ("mini-batch update (N 50)", {"cartpole_train_step": 1}),
        ("plain tick + periodic mini-batch (1 tick in 10)", {"cartpole_act": 1, "cartpole_train_step": 1}),
        ("corrected tick = act + 2 x mini-batch (as bench.rs)", {"cartpole_act": 1, "cartpole_train_step": 2}),
    ],
    "car_racing_paper": [
        ("plain tick", {"car_racing_features_paper": 1}),
        ("mini-batch update (N 100, SGD)", {"car_racing_head_train_step": 1}),
        ("plain tick + periodic mini-batch", {"car_racing_features_paper": 1, "car_racing_head_train_step": 1}),
        ("corrected tick (inline)", {"car_racing_paper_tick": 1}),
        ("corrected tick on a replay tick (+1 mini-batch)", {"car_racing_paper_tick": 1, "car_racing_head_train_step": 1}),
    ],
    "car_racing_refined": [
        ("plain tick", {"car_racing_features_refined": 1}),
        ("mini-batch update, one head (N 100, Adam)", {"refined_head_train_step": 1}),
        ("plain tick + periodic mini-batch (2 heads)", {"car_racing_features_refined": 1, "refined_head_train_step": 2}),
        ("corrected tick (inline, 2 heads, twin)", {"car_racing_refined_tick": 1}),
        ("corrected tick on a replay tick (+2 head steps)", {"car_racing_refined_tick": 1, "refined_head_train_step": 2}),
    ],
    "duckie": [
        ("plain tick", {"duckie_act": 1}),
        ("immediate + mini-batch (N 100) = tick - act", {"duckie_tick": 1, "duckie_act": -1}),
        ("plain tick + periodic mini-batch (~ duckie_tick)", {"duckie_tick": 1}),
        ("corrected tick (inline)", {"duckie_tick": 1}),
        ("corrected tick on a replay tick (+1 mini-batch)", {"duckie_tick": 2, "duckie_act": -1}),
        # --learner offload: the bench drains the worker after every call, so
        # the count of duckie_tick_offload holds one job; take it out.
        ("corrected tick, learner offload: control thread", {"duckie_tick_offload": 1, "duckie_batch_job": -1}),
        ("offload worker: one mini-batch job (N 100)", {"duckie_batch_job": 1}),
    ],
}


def read_counts(path):
    d = {}
    with open(path) as f:
        for line in f:
            k, v = line.split()
            d[k] = int(v)
    return d


def per_call(counts_dir, arch, k):
    """{measure: {class: instructions per call}} for one build."""
    res = {}
    base = os.path.join(counts_dir, arch)
    for fn in sorted(os.listdir(base)):
        if not fn.endswith(".1.txt"):
            continue
        name = fn[: -len(".1.txt")]
        hi = os.path.join(base, f"{name}.{1 + k}.txt")
        if not os.path.exists(hi):
            continue
        a, b = read_counts(os.path.join(base, fn)), read_counts(hi)
        res[name] = {c: (b[c] - a[c]) / k for c in b if c in a}
    return res


def us(insns, ghz, ipc):
    return insns / (ipc * ghz * 1e3)


def fmt_us(x):
    return f"{x:,.0f}".replace(",", " ") if x >= 100 else f"{x:.1f}"


def fmt_n(x):
    return f"{x:,.0f}".replace(",", " ")


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--counts", required=True)
    ap.add_argument("--k", type=int, default=10)
    ap.add_argument("--archs", nargs="+", default=["aarch64", "armv7"])
    ap.add_argument("--json")
    o = ap.parse_args()
    data = {a: per_call(o.counts, a, o.k) for a in o.archs}
    names = []
    for a in o.archs:
        for n in data[a]:
            if n not in names:
                names.append(n)
    bench_order = [
        "cartpole_act", "cartpole_train_step", "encoder_forward",
        "car_racing_features_paper", "car_racing_head_train_step", "car_racing_paper_tick",
        "car_racing_features_refined", "refined_head_train_step", "car_racing_refined_tick",
        "duckie_act", "duckie_tick", "duckie_tick_offload", "duckie_batch_job",
    ]
    names.sort(key=lambda n: bench_order.index(n) if n in bench_order else 99)

    print()
    print("ESTIMATES from qemu instruction counts (not measured on the robots).")
    print("IPC ranges assumed (README.md): " + "; ".join(
        f"{c[0]} @ {c[2]} GHz: " + ", ".join(f"{b} {lo}-{hi}" for b, (lo, hi) in c[3].items())
        for c in CPUS))
    print()
    print("Per call (instructions from the difference of two counts; mix as % of them):")
    hdr = ["measure", "build", "insns/call", "fma %", "mem %", "q-vec %"]
    hdr += [f"{c[0]} @{c[2]} GHz, us (IPC)" for c in CPUS]
    rows = []
    out = {"k": o.k, "cpus": {c[0]: {"ghz": c[2], "ipc": c[3]} for c in CPUS},
           "measures": {}, "presets": {}}
    for n in names:
        for a in o.archs:
            m = data[a].get(n)
            if not m:
                continue
            i = m["insns"]
            r = [n, a, fmt_n(i), f"{100 * m['fma'] / i:.0f}", f"{100 * m['mem'] / i:.0f}",
                 f"{100 * m['vec128'] / i:.0f}"]
            for c in CPUS:
                lo, hi = c[3][a]
                r.append(f"{fmt_us(us(i, c[2], hi))}-{fmt_us(us(i, c[2], lo))} ({lo}-{hi})")
            rows.append(r)
            out["measures"].setdefault(n, {})[a] = {
                "per_call": m,
                "us": {c[0]: [us(i, c[2], c[3][a][1]), us(i, c[2], c[3][a][0])] for c in CPUS},
            }
    table(hdr, rows)

    print()
    print("Per preset against its control period (range: high IPC - low IPC;"
          " margin = 1 - time/period, at both ends):")
    hdr = ["preset (period)", "work", "build", "insns"]
    for c in CPUS:
        hdr += [f"{c[0]} us", f"{c[0]} fits?", f"{c[0]} IPC needed"]
    rows = []
    for p, items in PRESETS.items():
        period = 1e6 / RATE_HZ[p]
        for what, w in items:
            for a in o.archs:
                if any(n not in data[a] for n in w):
                    continue
                i = sum(v * data[a][n]["insns"] for n, v in w.items())
                r = [f"{p} ({period / 1e3:.1f} ms)", what, a, fmt_n(i)]
                ent = {}
                for c in CPUS:
                    lo, hi = c[3][a]
                    t0, t1 = us(i, c[2], hi), us(i, c[2], lo)
                    need = i / (period * c[2] * 1e3)
                    r += [f"{fmt_us(t0)}-{fmt_us(t1)}", verdict(t0, t1, period), f"{need:.2f}"]
                    ent[c[0]] = {"us": [t0, t1], "margin": [1 - t0 / period, 1 - t1 / period],
                                 "ipc_needed": need}
                rows.append(r)
                out["presets"].setdefault(p, {"period_us": period, "rows": []})["rows"].append(
                    {"work": what, "build": a, "insns": i, **ent})
    table(hdr, rows)
    print()
    print("fits = within the period at the low IPC too (margin at high-low IPC); 'only at high IPC'"
          " = within it at the high end only; MISSES = over it at both ends (time / period).")
    print("IPC needed = the instructions per cycle the core must sustain for the work to take"
          " exactly one period (free of any IPC assumption).")
    print("Each row: one thread's work on one core (learning inline unless the row says offload); ESTIMATES, not measurements.")
    if o.json:
        with open(o.json, "w") as f:
            json.dump(out, f, indent=1)
        print(f"wrote {o.json}")


def verdict(t_fast, t_slow, period):
    if t_slow <= period:
        return f"fits ({100 * (1 - t_fast / period):.0f}-{100 * (1 - t_slow / period):.0f} % margin)"
    if t_fast <= period:
        return f"only at high IPC ({100 * (1 - t_fast / period):.0f} % margin .. {t_slow / period:.1f}x)"
    return f"MISSES ({t_fast / period:.1f}-{t_slow / period:.1f}x period)"


def table(hdr, rows):
    w = [max(len(str(x)) for x in col) for col in zip(hdr, *rows)]
    line = lambda r: "| " + " | ".join(str(x).ljust(n) for x, n in zip(r, w)) + " |"
    print(line(hdr))
    print("|" + "|".join("-" * (n + 2) for n in w) + "|")
    for r in rows:
        print(line(r))


if __name__ == "__main__":
    sys.exit(main())
