//! `dcoach explore`: records the encoder's training frames while a noisy
//! teacher drives, so the database also holds off-track views.
//!
//! The driver is the path follower with a perturbation on every step (steer
//! ± `--steer-noise`, gas ± 0.2, uniform) and, with probability
//! `--burst-prob` per step, a burst of 10–50 steps of one random action
//! (steer in [-1, 1], gas in [0, 1], brake 0 or up to 0.5), after which the
//! teacher takes over again. Every `--keep-every`-th frame is kept (the
//! authors kept every second), preprocessed exactly as the agent sees it
//! (`dcoach_agent::rgb96`: 64×64 gray in [0, 1]), and written as a
//! NumPy `.npy` of float32 with shape (frames, 64, 64).

use crate::envs::car_racing_only;
use dcoach_agent::encoder::INPUT;
use dcoach_agent::npy::NpyWriter;
use dcoach_agent::rgb96::{preprocess, FRAME_BYTES};
use dcoach_sims::car_racing::{CarRacing, CarRacingConfig, PathFollower, PursuitParams};
use dcoach_sims::World;
use rand::{RngExt, SeedableRng};
use rand_pcg::Pcg64Mcg;

/// Arguments of `dcoach explore`.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// The world: car-racing, the one this command drives.
    #[arg(long, value_parser = World::parse)]
    pub env: World,
    /// Frames to record.
    #[arg(long, default_value_t = 12_000)]
    pub frames: usize,
    /// Output file (.npy, float32, shape (frames, 64, 64)).
    #[arg(long)]
    pub out: std::path::PathBuf,
    /// Seed of the tracks and of the noise.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Keep every k-th frame.
    #[arg(long, default_value_t = 2)]
    pub keep_every: u32,
    /// Half-width of the uniform steering perturbation.
    #[arg(long, default_value_t = 0.2)]
    pub steer_noise: f32,
    /// Probability per step of starting a burst of random actions.
    #[arg(long, default_value_t = 0.003)]
    pub burst_prob: f64,
    /// Also write this many raw 96x96 RGB frames side by side with their
    /// preprocessed 64x64 versions to a PNG (a visual check).
    #[arg(long)]
    pub preview: Option<std::path::PathBuf>,
}

/// Runs `dcoach explore`.
pub fn run(a: Args) -> Result<(), String> {
    car_racing_only(a.env, "explore")?;
    if a.frames == 0 || a.keep_every == 0 {
        return Err("--frames and --keep-every must be positive".into());
    }
    let cfg = CarRacingConfig {
        render: true,
        no_progress_steps: Some(150),
        ..Default::default()
    };
    let mut world = CarRacing::with_run_seed(cfg, a.seed);
    let mut teacher = PathFollower::new(PursuitParams::default());
    let mut rng = Pcg64Mcg::seed_from_u64(a.seed ^ 0xE8F1_0BE5_0000_0001);
    let mut out = NpyWriter::create(&a.out, a.frames, &[64, 64])?;
    dcoach_agent::npy::write_description(&a.out, dcoach_agent::model::TrainedFor::CarRacing)?;
    let mut frame = [0u8; FRAME_BYTES];
    let mut gray = [0.0f32; INPUT];
    let mut preview: Vec<([u8; FRAME_BYTES], [f32; INPUT])> = Vec::new();
    let (mut kept, mut step, mut episodes, mut burst, mut off_road) =
        (0usize, 0u64, 1u32, 0u32, 0usize);
    let mut burst_action = [0.0f32; 3];
    let bar = indicatif::ProgressBar::new(a.frames as u64);
    bar.set_style(
        indicatif::ProgressStyle::with_template("{bar:40} {pos}/{len} frames  {msg}  eta {eta}")
            .map_err(|e| e.to_string())?,
    );
    while kept < a.frames {
        if step.is_multiple_of(a.keep_every as u64) {
            frame.copy_from_slice(world.frame());
            preprocess(&frame, &mut gray);
            out.push(&gray)?;
            if world.car.wheels.iter().all(|w| !w.on_road) {
                off_road += 1;
            }
            if preview.len() < 8 && rng.random::<f64>() < 0.01 {
                preview.push((frame, gray));
            }
            kept += 1;
            bar.inc(1);
        }
        let mut act = teacher.action(&world.track, &world.car);
        if burst == 0 && rng.random::<f64>() < a.burst_prob {
            burst = rng.random_range(10..50);
            let brake = if rng.random::<f64>() < 0.3 {
                rng.random_range(0.0..0.5)
            } else {
                0.0
            };
            burst_action = [
                rng.random_range(-1.0..1.0),
                rng.random_range(0.0..1.0),
                brake,
            ];
        }
        if burst > 0 {
            burst -= 1;
            act = burst_action;
        } else {
            act[0] = (act[0] + rng.random_range(-a.steer_noise..=a.steer_noise)).clamp(-1.0, 1.0);
            act[1] = (act[1] + rng.random_range(-0.2f32..=0.2)).clamp(0.0, 1.0);
        }
        step += 1;
        if world.step(act).end.is_some() {
            world.next_episode();
            teacher.reset();
            episodes += 1;
            bar.set_message(format!("episode {episodes}"));
        }
    }
    bar.finish();
    out.finish()?;
    println!(
        "wrote {} frames (64x64 gray float32) from {} env steps over {} episodes to {}; {:.1} % with all wheels off the road",
        kept,
        step,
        episodes,
        a.out.display(),
        100.0 * off_road as f64 / kept as f64
    );
    if let Some(p) = &a.preview {
        write_preview(p, &preview)?;
        println!("preview: {}", p.display());
    }
    Ok(())
}

/// One row per sample: the 96×96 RGB frame, then its 64×64 gray version.
fn write_preview(
    path: &std::path::Path,
    rows: &[([u8; FRAME_BYTES], [f32; INPUT])],
) -> Result<(), String> {
    let (w, h) = (96 + 4 + 64, 96 * rows.len().max(1));
    let mut img = vec![255u8; w * h * 3];
    for (r, (rgb, g)) in rows.iter().enumerate() {
        for y in 0..96 {
            for x in 0..96 {
                let d = ((r * 96 + y) * w + x) * 3;
                img[d..d + 3].copy_from_slice(&rgb[(y * 96 + x) * 3..(y * 96 + x) * 3 + 3]);
            }
        }
        for y in 0..64 {
            for x in 0..64 {
                let v = (g[y * 64 + x] * 255.0).round().clamp(0.0, 255.0) as u8;
                let d = ((r * 96 + y) * w + 100 + x) * 3;
                img[d..d + 3].copy_from_slice(&[v, v, v]);
            }
        }
    }
    crate::png_io::write_rgb(path, w as u32, h as u32, &img)
}
