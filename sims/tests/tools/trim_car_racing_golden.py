#!/usr/bin/env python3
"""Trims the Gymnasium 1.4.0 golden Car Racing exports into sims/tests/data/.

Run once by a developer who has the golden directory (CI never runs it):
  python3 sims/tests/tools/trim_car_racing_golden.py /path/to/gym-golden
Standard library only (the npz is read with zipfile)."""
import json, struct, sys, zipfile, io, os

src = sys.argv[1]
out = os.path.join(os.path.dirname(__file__), "..", "data")

def fnv1a64_f64s(vals):
    h = 0xcbf29ce484222325
    for v in vals:
        for b in struct.pack("<d", v):
            h ^= b
            h = (h * 0x100000001b3) & 0xFFFFFFFFFFFFFFFF
    return h

t = json.load(open(os.path.join(src, "car_racing_tracks_0_49.json")))
tracks = []
for tr in t["tracks"]:
    flat = [v for p in tr["track"] for v in p]
    ar = tr["after_reset"]
    tracks.append({
        "seed": tr["seed"], "n_tiles": tr["n_tiles"], "attempts": tr["attempts"],
        "track_fnv1a64": "%016x" % fnv1a64_f64s(flat),
        "track_head": tr["track"][:3], "track_tail": tr["track"][-2:],
        "kerb": "".join(str(k) for k in tr["kerb"]),
        "kerb_side": "".join({1: "+", -1: "-", 0: "0"}[s] for s in tr["kerb_side"]),
        "start": tr["start"],
        "after_reset": {"hull": ar["hull"],
                        "joint_angle": [w["joint_angle"] for w in ar["wheels"]],
                        "wheel_tiles": [w["tiles"] for w in ar["wheels"]],
                        "internal_reward": ar["internal_reward"]},
    })
json.dump({"source": "gym-golden/car_racing_tracks_0_49.json (Gymnasium 1.4.0), trimmed",
           "hash": "FNV-1a 64 over the little-endian f64 bytes of alpha,beta,x,y per point",
           "tracks": tracks}, open(os.path.join(out, "car_racing_tracks.json"), "w"), separators=(",", ":"))

d = json.load(open(os.path.join(src, "car_racing_dynamics_0_4.json")))
runs = []
KEEP = [0, 1, 2, 3, 5, 10, 20, 30, 50, 75, 100, 125, 150, 175, 200, 250, 300]
for r in d["runs"]:
    run = {k: r[k] for k in ["seed", "mode", "n_tiles", "n_steps", "actions"]}
    run["steps"] = KEEP
    for k in ["hull_x", "hull_y", "hull_angle", "tile_visited_count", "internal_reward", "obs_mean_rgb"]:
        run[k] = [r[k][i] for i in KEEP]
    run["hull_speed"] = [(r["hull_vx"][i] ** 2 + r["hull_vy"][i] ** 2) ** 0.5 for i in KEEP]
    run["joint0"] = [r["wheel_joint_angle"][i][0] for i in KEEP]
    run["spin2"] = [r["wheel_spin_omega"][i][2] for i in KEEP]
    run["return"] = sum(x for x in r["reward"][1:])
    runs.append(run)
json.dump({"source": "gym-golden/car_racing_dynamics_0_4.json (Gymnasium 1.4.0), trimmed",
           "runs": runs}, open(os.path.join(out, "car_racing_dynamics.json"), "w"), separators=(",", ":"))

# Observations: raw 96x96x3 bytes of the 12 golden frames (programme then pursuit).
z = zipfile.ZipFile(os.path.join(src, "car_racing_obs_seed0.npz"))
def npy(name):
    b = z.read(name + ".npy")
    hl = struct.unpack("<H", b[8:10])[0]
    return b[10 + hl:]
F = 96 * 96 * 3
a, b = npy("images"), npy("images_pursuit")
assert len(a) == 6 * F and len(b) == 6 * F
# steps 0, 1, 10, 50, 100, 200 each; keep programme 0 and 100, pursuit 10 and 100.
imgs = a[0:F] + a[4 * F:5 * F] + b[2 * F:3 * F] + b[4 * F:5 * F]
open(os.path.join(out, "car_racing_obs_seed0.rgb"), "wb").write(imgs)
print("ok")
