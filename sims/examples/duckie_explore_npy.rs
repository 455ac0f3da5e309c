//! Records Duckie exploration frames as a NumPy .npy of float32 with shape
//! (frames, 64, 64) in [0, 1], the database `dcoach train-encoder` reads:
//! `cargo run --release -p dcoach-sims --example duckie_explore_npy -- OUT.npy [FRAMES] [SEED]`.
//! (`dcoach explore --env duckie` writes the same database.)

use dcoach_sims::duckie::explore::{ExploreNoise, Explorer};
use std::io::Write;

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let out = args.first().expect("usage: OUT.npy [FRAMES] [SEED]");
    let frames: usize = args.get(1).and_then(|s| s.parse().ok()).unwrap_or(12_000);
    let seed: u64 = args.get(2).and_then(|s| s.parse().ok()).unwrap_or(0);
    let mut e = Explorer::new(ExploreNoise::default(), seed);
    let mut f = std::io::BufWriter::new(std::fs::File::create(out).unwrap());
    let mut header =
        format!("{{'descr': '<f4', 'fortran_order': False, 'shape': ({frames}, 64, 64), }}");
    while (10 + header.len() + 1) % 64 != 0 {
        header.push(' ');
    }
    header.push('\n');
    f.write_all(b"\x93NUMPY\x01\x00").unwrap();
    f.write_all(&(header.len() as u16).to_le_bytes()).unwrap();
    f.write_all(header.as_bytes()).unwrap();
    let mut buf = vec![0u8; e.world.frame_len()];
    for _ in 0..frames {
        // Every second frame, as the authors kept.
        e.step();
        e.step();
        e.frame(&mut buf);
        for v in &buf {
            f.write_all(&(*v as f32 / 255.0).to_le_bytes()).unwrap();
        }
    }
    f.flush().unwrap();
    eprintln!("{frames} frames, {} episodes -> {out}", e.episodes);
}
