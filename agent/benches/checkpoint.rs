//! Cost of a checkpoint on the control thread (the snapshot copy) and on the
//! I/O thread (CRC), for the Cart-Pole and the Car Racing learner shapes.
//! Prints figures; asserts nothing about speed.

use dcoach_agent::checkpoint::{self, CheckpointMeta};
use dcoach_agent::learner::Learner;
use dcoach_agent::preset::cartpole;
use std::time::Instant;

fn measure<const S: usize, const H1: usize, const H2: usize, const A: usize, const K: usize>(
    name: &str,
) {
    let mut l = Box::new(Learner::<S, H1, H2, A, K>::new(cartpole::config(), 1));
    // Fill the buffer so the copy is the full size.
    let mut s = [0.0f32; S];
    for t in 0..K as u64 {
        s[(t as usize) % S] = t as f32 * 1e-3;
        let mut a = [0.0f32; A];
        l.act(&s, &mut a);
        l.buffer
            .push(dcoach_agent::Correction { state: s, label: a });
    }
    let mut buf = vec![0u8; checkpoint::capacity::<S, H1, H2, A, K, 0>()];
    let meta = CheckpointMeta::default();
    let reps = 30;
    let (mut best, mut total) = (u128::MAX, 0u128);
    let mut len = 0;
    for _ in 0..reps {
        let t0 = Instant::now();
        len = checkpoint::snapshot(&*l, name, &meta, &mut buf).unwrap();
        let ns = t0.elapsed().as_nanos();
        best = best.min(ns);
        total += ns;
    }
    let t0 = Instant::now();
    let n = checkpoint::seal(&mut buf, len).unwrap();
    let seal_ns = t0.elapsed().as_nanos();
    println!(
        "{name:12} {S}-{H1}-{H2}-{A} K {K}: {:.2} MB; snapshot (control thread) best {:.1} us, mean {:.1} us; CRC seal (I/O thread) {:.1} us",
        n as f64 / 1e6,
        best as f64 / 1e3,
        total as f64 / reps as f64 / 1e3,
        seal_ns as f64 / 1e3
    );
}

fn main() {
    measure::<4, 64, 64, 1, 200>("cartpole");
    measure::<256, 300, 300, 3, 1000>("car-racing");
}
