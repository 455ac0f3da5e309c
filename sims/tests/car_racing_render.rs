//! State pixels against Gymnasium 1.4.0's observations (seed 0; four stored
//! frames plus the per-channel frame means of every golden trace).
use dcoach_sims::car_racing::{CarRacing, CarRacingConfig};
use serde_json::Value;

const F: usize = 96 * 96 * 3;

fn golden() -> Value {
    serde_json::from_str(include_str!("data/car_racing_dynamics.json")).unwrap()
}

fn act(a: &Value) -> [f32; 3] {
    let a = a.as_array().unwrap();
    [0, 1, 2].map(|i| a[i].as_f64().unwrap() as f32)
}

fn mad(a: &[u8], b: &[u8]) -> [f64; 3] {
    let mut s = [0.0; 3];
    for (i, (x, y)) in a.iter().zip(b).enumerate() {
        s[i % 3] += (*x as f64 - *y as f64).abs();
    }
    s.map(|v| v / (96.0 * 96.0))
}

#[test]
fn frames_match_gymnasium_within_a_few_levels() {
    let g = golden();
    let gold = include_bytes!("data/car_racing_obs_seed0.rgb");
    // Stored frames: programme steps 0 and 100, pursuit steps 10 and 100.
    let want = [
        ("programme", 0usize, 0usize),
        ("programme", 100, 1),
        ("pursuit", 10, 2),
        ("pursuit", 100, 3),
    ];
    for run in g["runs"].as_array().unwrap() {
        let seed = run["seed"].as_u64().unwrap();
        let mode = run["mode"].as_str().unwrap();
        let steps: Vec<u64> = run["steps"]
            .as_array()
            .unwrap()
            .iter()
            .map(|v| v.as_u64().unwrap())
            .collect();
        let mut w = CarRacing::new(CarRacingConfig::default(), seed);
        let acts = run["actions"].as_array().unwrap();
        for k in 0..=acts.len() {
            if k > 0 {
                w.step(act(&acts[k - 1]));
            }
            if seed == 0 {
                for &(m, s, slot) in &want {
                    if m == mode && s == k {
                        let d = mad(w.frame(), &gold[slot * F..(slot + 1) * F]);
                        println!(
                            "seed 0 {mode} step {k}: mean abs diff R {:.2} G {:.2} B {:.2}",
                            d[0], d[1], d[2]
                        );
                        assert!(d.iter().all(|&x| x < 3.0), "{mode} step {k}: {d:?}");
                    }
                }
            }
            // Frame means where the car still follows Gymnasium's trajectory closely.
            if let Some(j) = steps.iter().position(|&s| s == k as u64) {
                if mode == "pursuit" || k <= 100 {
                    let m = &run["obs_mean_rgb"][j];
                    let mut ours = [0.0; 3];
                    for (i, v) in w.frame().iter().enumerate() {
                        ours[i % 3] += *v as f64 / (96.0 * 96.0);
                    }
                    for c in 0..3 {
                        let d = (ours[c] - m[c].as_f64().unwrap()).abs();
                        assert!(
                            d < 3.0,
                            "seed {seed} {mode} step {k} channel {c}: mean {} vs {}",
                            ours[c],
                            m[c]
                        );
                    }
                }
            }
        }
    }
}
