//! What saved Car Racing pixel policies lose against the refined teacher,
//! and whether a change at deployment wins it back. Three modes:
//! - `smooth BETA`: each policy alone on the tracks, driven as its file says,
//!   with its action low-passed (`a = BETA·a_prev + (1 − BETA)·π`, 0: off)
//!   and the offsets `GAS=g` (added to the gas) and `BRAKE=b` (taken off the
//!   brake) from the environment, both clipped to the bounds.
//! - `ens BETA`: the mean of all the policies' actions drives (an ensemble of
//!   separately taught runs, an upper bound on what averaging can win); with
//!   `PER=1` also the tracks on which it scores more than 10 below the
//!   teacher, and what those cost the mean.
//! - `speed`: per track, the teacher alone (score, steps, mean speed, m/s),
//!   then each policy with the teacher's action computed on its states (never
//!   applied): mean speed and speed target, the share of steps more than
//!   10 m/s below the target, the share on which the teacher would floor the
//!   gas and the policy's mean gas and brake there, and the share on which
//!   the policy brakes (> 0.02) where the teacher would not.
//!
//! `cargo run --release -p dcoach-research --example car_racing_deploy_probe -- MODE BETA TRACKS FIRST POLICY...`
//! (`BETA` is read but unused by `speed`; tracks `FIRST..FIRST + TRACKS`).
use dcoach_agent::desk::car_racing::{load_policy, mean_std, world_config, PixelDriver, Settings};
use dcoach_agent::encoder::EncoderWeights;
use dcoach_agent::model::Deployment;
use dcoach_agent::preset::car_racing;
use dcoach_sims::car_racing::teacher::{evaluate_teacher, PathFollower, PursuitParams};
use dcoach_sims::car_racing::{CarRacing, CarRacingConfig};

type Loaded = (EncoderWeights, Vec<Box<car_racing::Policy>>, Deployment);

fn env_num(key: &str) -> f32 {
    std::env::var(key).map_or(0.0, |v| v.parse().expect(key))
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let usage = "MODE (smooth|ens|speed) BETA TRACKS FIRST POLICY...";
    let mode = args.get(1).expect(usage).clone();
    let beta: f32 = args.get(2).expect(usage).parse().expect("BETA");
    let tracks: u64 = args.get(3).expect(usage).parse().expect("TRACKS");
    let first: u64 = args.get(4).expect(usage).parse().expect("FIRST");
    let paths = &args[5..];
    let loaded: Vec<Loaded> = paths
        .iter()
        .map(|p| load_policy(p.as_ref()).unwrap_or_else(|e| panic!("{e}")))
        .collect();
    // The refined settings' teacher, as `dcoach-robot --settings refined` has it.
    let params = Settings::refined().teacher;
    let seeds: Vec<u64> = (first..first + tracks).collect();
    if mode == "speed" {
        speed(&loaded, params, &seeds);
        return;
    }
    let groups: Vec<Vec<usize>> = if mode == "ens" {
        vec![(0..loaded.len()).collect()]
    } else {
        (0..loaded.len()).map(|i| vec![i]).collect()
    };
    let (gas_off, brake_off) = (env_num("GAS"), env_num("BRAKE"));
    for g in groups {
        let v = drive(&loaded, &g, &seeds, beta, gas_off, brake_off);
        let (m, sd) = mean_std(&v);
        let n900 = v.iter().filter(|&&x| x >= 900.0).count();
        let names: Vec<&str> = g.iter().map(|&i| paths[i].as_str()).collect();
        println!("{mode} beta {beta}: {m:.2} ± {sd:.2} ({n900} ≥ 900) {names:?}");
        if std::env::var("PER").is_ok() {
            let t = evaluate_teacher(params, seeds.iter().copied(), false);
            let mut loss = 0.0;
            for (i, r) in t.iter().enumerate() {
                let d = r.score - v[i];
                if d > 10.0 {
                    loss += d;
                    println!(
                        "  track {} policy {:.1} teacher {:.1} (teacher's steps {})",
                        seeds[i], v[i], r.score, r.steps
                    );
                }
            }
            let tm = t.iter().map(|r| r.score).sum::<f64>() / t.len() as f64;
            println!(
                "  teacher {tm:.2}; the tracks more than 10 below it cost {:.2} a track",
                loss / t.len() as f64
            );
        }
    }
}

/// Scores the mean action of the policies `g` on `seeds`.
fn drive(
    loaded: &[Loaded],
    g: &[usize],
    seeds: &[u64],
    beta: f32,
    gas_off: f32,
    brake_off: f32,
) -> Vec<f64> {
    let mut drivers: Vec<PixelDriver> = g
        .iter()
        .map(|&i| PixelDriver::deployed(loaded[i].0, loaded[i].2))
        .collect();
    let mut world = CarRacing::new(world_config(None), 0);
    let mut out = Vec::with_capacity(seeds.len());
    for &track in seeds {
        world.reset(track);
        let (mut score, mut prev, mut t) = (0.0, [0.0f32; 3], 0u32);
        loop {
            let mut a = [0.0f32; 3];
            for (d, &k) in drivers.iter_mut().zip(g) {
                let ak = d.act_heads(&loaded[k].1, world.frame());
                for (x, y) in a.iter_mut().zip(ak) {
                    *x += y / g.len() as f32;
                }
            }
            if t > 0 {
                for (x, p) in a.iter_mut().zip(prev) {
                    *x = beta * p + (1.0 - beta) * *x;
                }
            }
            prev = a;
            t += 1;
            a[1] += gas_off;
            a[2] -= brake_off;
            let st = world.step(car_racing::clip_action(&a));
            score += st.reward;
            if st.end.is_some() {
                break;
            }
        }
        out.push(score);
    }
    out
}

/// The `speed` mode: the teacher alone, then each policy's pedals against it.
fn speed(loaded: &[Loaded], params: PursuitParams, seeds: &[u64]) {
    let mut world = CarRacing::new(world_config(None), 0);
    // The teacher alone needs no frames.
    let mut physics = CarRacing::new(
        CarRacingConfig {
            render: false,
            ..world_config(None)
        },
        0,
    );
    for &track in seeds {
        physics.reset(track);
        let mut f = PathFollower::new(params);
        let (mut vs, mut n, mut sc) = (0.0, 0u32, 0.0);
        loop {
            let a = f.action(&physics.track, &physics.car);
            vs += physics.car.speed();
            n += 1;
            let st = physics.step(a);
            sc += st.reward;
            if st.end.is_some() {
                break;
            }
        }
        let vmean = vs / n as f64;
        println!("track {track}: teacher {sc:.1}, {n} steps, mean speed {vmean:.1} m/s");
        for l in loaded {
            let mut d = PixelDriver::deployed(l.0, l.2);
            world.reset(track);
            let mut f = PathFollower::new(params);
            let (mut vs, mut vt, mut n, mut sc) = (0.0, 0.0, 0u32, 0.0);
            let (mut below, mut full, mut gas_full, mut brake_full, mut extra) =
                (0u32, 0u32, 0.0, 0.0, 0u32);
            loop {
                let t = f.action(&world.track, &world.car);
                let a = d.act_heads(&l.1, world.frame());
                let v = world.car.speed();
                vs += v;
                // The ceiling (110 m/s) on straights, capped for the mean.
                vt += f.v_target.min(150.0);
                below += u32::from(v < f.v_target - 10.0);
                if t[1] >= 0.999 {
                    full += 1;
                    gas_full += f64::from(a[1]);
                    brake_full += f64::from(a[2]);
                }
                extra += u32::from(t[2] == 0.0 && a[2] > 0.02);
                n += 1;
                let st = world.step(a);
                sc += st.reward;
                if st.end.is_some() {
                    break;
                }
            }
            let pct = |k: u32| 100.0 * f64::from(k) / f64::from(n);
            println!(
                "  policy {sc:.1}, {n} steps, mean speed {:.1} m/s (target {:.1}; more than 10 below it {:.0} %); \
                 teacher would floor the gas {:.0} %: policy gas {:.2}, brake {:.3} there; brakes where the teacher would not {:.0} %",
                vs / f64::from(n),
                vt / f64::from(n),
                pct(below),
                pct(full),
                gas_full / f64::from(full.max(1)),
                brake_full / f64::from(full.max(1)),
                pct(extra)
            );
        }
    }
}
