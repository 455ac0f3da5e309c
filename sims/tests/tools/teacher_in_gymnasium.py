#!/usr/bin/env python3
"""Runs this repo's path-follower teacher (a line-by-line port of
sims/src/car_racing/teacher.rs, PathFollower::action) in the real Gymnasium
CarRacing-v3, so its scores can be compared with our simulator's on the same
seeds ("same controller, same seeds").

  bench/.venv/bin/python sims/tests/tools/teacher_in_gymnasium.py START N [--json OUT] [--reference]

The renderer is bypassed (the teacher does not read pixels; the golden README
reports identical scores with and without rendering)."""
import json, math, sys
import numpy as np
import gymnasium as gym

P = dict(la_k=0.4, la_min=6.0, la_max=30.0, a_lat=230.0, v_max=110.0,
         brake_gain=0.05, horizon_k=0.45, gas=1.0, slip_max=6.0)
if "--reference" in sys.argv:
    P.update(a_lat=170.0, horizon_k=0.6)
WHEELBASE, REAR_AXLE_Y, WHEEL_R = 3.24, -1.64, 0.54


def wrap(a):
    return (a + math.pi) % (2 * math.pi) - math.pi


class Follower:
    def __init__(self):
        self.hint = None

    def nearest(self, track, p):
        n = len(track)
        d2 = lambda i: (track[i % n][2] - p[0]) ** 2 + (track[i % n][3] - p[1]) ** 2
        lo, hi = ((self.hint + n - 10, self.hint + n + 40) if self.hint is not None else (0, n))
        best, bd = lo % n, float("inf")
        for i in range(lo, hi):
            d = d2(i % n)
            if d < bd:
                bd, best = d, i % n
        if bd > 400.0 and self.hint is not None:
            for i in range(n):
                d = d2(i)
                if d < bd:
                    bd, best = d, i
        self.hint = best
        return best

    def action(self, env):
        u = env.unwrapped
        track, hull = u.track, u.car.hull
        n = len(track)
        pos = (hull.position[0], hull.position[1])
        i0 = self.nearest(track, pos)
        vx, vy = hull.linearVelocity
        v = math.hypot(vx, vy)
        la = min(max(P["la_k"] * v, P["la_min"]), P["la_max"])
        ang = hull.angle
        s, c = math.sin(ang), math.cos(ang)
        rear = (pos[0] - s * REAR_AXLE_Y, pos[1] + c * REAR_AXLE_Y)
        target = (track[i0][2], track[i0][3])
        for j in range(i0, i0 + n):
            q = track[j % n]
            target = (q[2], q[3])
            if math.hypot(q[2] - rear[0], q[3] - rear[1]) >= la + 1.64:
                break
        d = (target[0] - rear[0], target[1] - rear[1])
        lx = c * d[0] + s * d[1]
        ly = -s * d[0] + c * d[1]
        l2 = max(lx * lx + ly * ly, 1e-6)
        steer = min(max(math.atan(WHEELBASE * 2.0 * lx / l2), -1.0), 1.0)
        horizon = max(P["horizon_k"] * v, 5.0)
        v_target = P["v_max"]
        for k in range(int(math.ceil(horizon / 3.5)) + 1):
            a = track[(i0 + k + n - 1) % n][1]
            b = track[(i0 + k + 1) % n][1]
            curv = abs(wrap(b - a)) / 7.0
            if curv > 1e-6:
                v_target = min(v_target, math.sqrt(P["a_lat"] / curv))
        gas = brake = 0.0
        if v < v_target:
            gas = P["gas"]
            lvy = -s * vx + c * vy
            slip = max(u.car.wheels[2].omega, u.car.wheels[3].omega) * WHEEL_R - lvy
            if slip > P["slip_max"]:
                gas = 0.0
        else:
            brake = min(max(P["brake_gain"] * (v - v_target), 0.0), 0.85)
        return np.array([steer, gas, brake], dtype=np.float32)


def main():
    start, count = int(sys.argv[1]), int(sys.argv[2])
    env = gym.make("CarRacing-v3")
    env.unwrapped._render = lambda *a, **k: None
    out = []
    for seed in range(start, start + count):
        env.reset(seed=seed)
        f = Follower()
        ret, steps = 0.0, 0
        while True:
            _, r, term, trunc, info = env.step(f.action(env))
            ret += r
            steps += 1
            if term or trunc:
                break
        u = env.unwrapped
        out.append(dict(seed=seed, score=ret, steps=steps, tiles_visited=u.tile_visited_count,
                        tiles_total=len(u.track)))
        print(f"seed {seed}: {ret:.2f} steps {steps} tiles {u.tile_visited_count}/{len(u.track)}", flush=True)
    s = np.array([o["score"] for o in out])
    print(f"mean {s.mean():.2f} sd {s.std():.2f} min {s.min():.2f} max {s.max():.2f} n_ge_900 {(s >= 900).sum()}")
    if "--json" in sys.argv:
        json.dump(dict(params=P, episodes=out), open(sys.argv[sys.argv.index("--json") + 1], "w"))


if __name__ == "__main__":
    main()
