//! Learner benchmark: inference and one training step per preset.
//!
//! `cargo bench -p dcoach-agent --bench learner` prints the median of
//! several repetitions, in microseconds.

use dcoach_agent::preset::cartpole;
use std::hint::black_box;
use std::time::Instant;

fn median_us(mut f: impl FnMut(), iters: u32, reps: usize) -> f64 {
    let mut v: Vec<f64> = (0..reps)
        .map(|_| {
            let t = Instant::now();
            for _ in 0..iters {
                f();
            }
            t.elapsed().as_secs_f64() * 1e6 / iters as f64
        })
        .collect();
    v.sort_by(|a, b| a.total_cmp(b));
    v[reps / 2]
}

fn main() {
    // Cart-Pole: 4 -> 64 -> 64 -> 1, batch N = 50 from a full buffer.
    let mut l = Box::new(cartpole::Learner::new(cartpole::config(), 0));
    let s = [0.01f32, -0.02, 0.03, 0.04];
    let mut a = [0.0f32; 1];
    for i in 0..cartpole::K {
        let x = i as f32 / cartpole::K as f32;
        l.learn(1, &[x, -x, 0.5 * x, 0.1], &[0.0], &[1.0]);
    }
    let infer = median_us(
        || {
            l.act(black_box(&s), &mut a);
            black_box(a);
        },
        200_000,
        9,
    );
    // t = 10 with h = 0: exactly one mini-batch step of N = 50 (the periodic replay).
    let batch = median_us(
        || {
            black_box(l.learn(10, black_box(&s), &a, &[0.0]));
        },
        2_000,
        9,
    );
    println!("cartpole inference (4-64-64-1 forward + clip): {infer:.3} us");
    println!("cartpole train step (mini-batch of 50, SGD): {batch:.1} us");
}
