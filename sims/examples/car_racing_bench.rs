//! Steps per second of the Car Racing world with the 96×96 observation
//! rendered every step, one thread; random (steer, gas) actions and resets
//! like the Gymnasium side of `research/scripts/car_racing_vs_gym.sh`.
//!
//! `cargo run --release -p dcoach-sims --example car_racing_bench -- [STEPS] [--no-render]`
use dcoach_sims::car_racing::{CarRacing, CarRacingConfig};
use std::time::Instant;

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let steps: u64 = args.get(1).and_then(|s| s.parse().ok()).unwrap_or(100_000);
    let render = !args.iter().any(|a| a == "--no-render");
    let mut w = CarRacing::new(
        CarRacingConfig {
            render,
            ..Default::default()
        },
        0,
    );
    let mut seed = 1;
    let mut rng: u64 = 0x2545_F491_4F6C_DD1D;
    let mut uni = move || {
        rng ^= rng << 13;
        rng ^= rng >> 7;
        rng ^= rng << 17;
        (rng >> 11) as f64 / (1u64 << 53) as f64
    };
    let (mut resets, mut checksum) = (0, 0u64);
    let t0 = Instant::now();
    for _ in 0..steps {
        let act = [(2.0 * uni() - 1.0) as f32, uni() as f32, 0.0];
        if w.step(act).end.is_some() {
            w.reset(seed);
            seed += 1;
            resets += 1;
        }
        checksum = checksum.wrapping_add(w.frame()[96 * 48 * 3 + 144] as u64);
    }
    let dt = t0.elapsed().as_secs_f64();
    println!(
        "car-racing ({}): {steps} steps, {resets} resets in {dt:.2} s (checksum {checksum})",
        if render {
            "96x96 pixels rendered"
        } else {
            "physics only"
        }
    );
    println!("steps_per_s {:.1}", steps as f64 / dt);
}
