//! The rigid-body car against Gymnasium 1.4.0's Box2D traces (trimmed golden
//! data: seeds 0..4, modes `programme` and `pursuit`, 300 steps each).
use dcoach_sims::car_racing::{CarRacing, CarRacingConfig};
use serde_json::Value;

fn golden() -> Value {
    serde_json::from_str(include_str!("data/car_racing_dynamics.json")).unwrap()
}

fn f(v: &Value) -> f64 {
    v.as_f64().unwrap()
}

fn wrap(a: f64) -> f64 {
    let t = core::f64::consts::TAU;
    (a + core::f64::consts::PI).rem_euclid(t) - core::f64::consts::PI
}

/// One replayed golden run.
struct Run {
    seed: u64,
    mode: String,
    /// (step, position error m, heading error rad) at the kept steps.
    errs: Vec<(usize, f64, f64)>,
    ours: f64,
    gym: f64,
}

impl Run {
    fn at(&self, k: usize) -> (f64, f64) {
        let e = self.errs.iter().find(|e| e.0 == k).unwrap();
        (e.1, e.2)
    }
}

fn replay() -> Vec<Run> {
    let g = golden();
    let mut out = Vec::new();
    let cfg = CarRacingConfig {
        render: false,
        ..Default::default()
    };
    for run in g["runs"].as_array().unwrap() {
        let seed = run["seed"].as_u64().unwrap();
        let mode = run["mode"].as_str().unwrap().to_string();
        let mut w = CarRacing::new(cfg, seed);
        let steps: Vec<usize> = run["steps"]
            .as_array()
            .unwrap()
            .iter()
            .map(|v| v.as_u64().unwrap() as usize)
            .collect();
        let actions = run["actions"].as_array().unwrap();
        let mut errs = Vec::new();
        let mut ret = 0.0;
        for k in 0..=actions.len() {
            if k > 0 {
                let a = actions[k - 1].as_array().unwrap();
                let s = w.step([f(&a[0]) as f32, f(&a[1]) as f32, f(&a[2]) as f32]);
                ret += s.reward;
            }
            if let Some(j) = steps.iter().position(|&s| s == k) {
                let p = w.car.position();
                let dx = p[0] - f(&run["hull_x"][j]);
                let dy = p[1] - f(&run["hull_y"][j]);
                let da = wrap(w.car.angle - f(&run["hull_angle"][j]));
                errs.push((k, dx.hypot(dy), da.abs()));
            }
        }
        out.push(Run {
            seed,
            mode,
            errs,
            ours: ret,
            gym: f(&run["return"]),
        });
    }
    out
}

#[test]
fn dynamics_error_against_every_golden_trace() {
    let runs = replay();
    assert_eq!(runs.len(), 10);
    for r in &runs {
        let (seed, mode) = (r.seed, &r.mode);
        if std::env::var("CR_VERBOSE").is_ok() {
            println!("{seed} {mode} {:?}", r.errs);
        }
        let (a, b, c) = (r.at(20), r.at(100), r.at(300));
        println!(
            "seed {seed} {mode:9}: pos/heading error @20 {:.5} m {:.6} rad | @100 {:.3} m {:.4} rad | @300 {:.2} m {:.3} rad | return ours {:.3} gym {:.3}",
            a.0, a.1, b.0, b.1, c.0, c.1, r.ours, r.gym
        );
    }
    for r in &runs {
        let (seed, mode) = (r.seed, &r.mode);
        // Before any sustained sliding the rigid model tracks Box2D to millimetres.
        for k in [1, 10, 20, 50] {
            let (p, h) = r.at(k);
            assert!(
                p < 2e-3 && h < 1e-3,
                "seed {seed} {mode} step {k}: {p} m {h} rad"
            );
        }
        // Same actions, same rewards: the open-loop return matches.
        assert!(
            (r.ours - r.gym).abs() < 1.0,
            "seed {seed} {mode}: return {} vs {}",
            r.ours,
            r.gym
        );
        if mode == "pursuit" {
            // On the road at up to 100 m/s: decimetres after 300 steps.
            let (p, h) = r.at(100);
            assert!(
                p < 0.1 && h < 0.01,
                "seed {seed} pursuit @100: {p} m {h} rad"
            );
            let (p, h) = r.at(300);
            assert!(
                p < 1.5 && h < 0.02,
                "seed {seed} pursuit @300: {p} m {h} rad"
            );
        } else {
            // The slalom leaves the road and spins: chaotic, bounded divergence.
            let (p, h) = r.at(100);
            assert!(
                p < 1.5 && h < 0.05,
                "seed {seed} programme @100: {p} m {h} rad"
            );
            let (p, _) = r.at(300);
            assert!(p < 60.0, "seed {seed} programme @300: {p} m");
        }
    }
}
