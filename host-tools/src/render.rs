//! `dcoach render`: writes a world's observations as PNG files, or compares
//! them with Gymnasium's golden observations side by side.

use crate::envs::{car_racing_only, Driver};
use crate::png_io::{read_rgb, upscale, write_rgb};
use dcoach_sims::car_racing::render::{STATE_H, STATE_W};
use dcoach_sims::car_racing::{CarRacing, CarRacingConfig, PathFollower, PursuitParams};
use dcoach_sims::World;
use serde_json::Value;
use std::path::{Path, PathBuf};

/// Arguments of `dcoach render`.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// The world: car-racing, the one this command drives.
    #[arg(long, value_parser = World::parse)]
    pub env: World,
    /// Track seed.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Steps to run after reset (observations 0..=steps).
    #[arg(long, default_value_t = 100)]
    pub steps: u32,
    /// Write every k-th observation.
    #[arg(long, default_value_t = 1)]
    pub every: u32,
    /// Who drives.
    #[arg(long, value_enum, default_value = "teacher")]
    pub driver: Driver,
    /// Output directory (created).
    #[arg(long)]
    pub out: PathBuf,
    /// Integer upscale of the written PNGs (nearest neighbour).
    #[arg(long, default_value_t = 1)]
    pub scale: usize,
    /// A gym-golden directory: replay its seed-0 traces and write
    /// Gymnasium | ours | |difference|×4 images, printing the per-channel
    /// mean absolute differences (ignores --seed/--steps/--driver).
    #[arg(long)]
    pub golden: Option<PathBuf>,
}

/// Runs `dcoach render`.
pub fn run(a: Args) -> Result<(), String> {
    car_racing_only(a.env, "render")?;
    std::fs::create_dir_all(&a.out).map_err(|e| format!("{}: {e}", a.out.display()))?;
    if let Some(g) = &a.golden {
        return compare_golden(g, &a.out, a.scale.max(1));
    }
    let mut w = CarRacing::new(CarRacingConfig::default(), a.seed);
    let mut f = PathFollower::new(PursuitParams::default());
    let every = a.every.max(1);
    let mut written = 0;
    for k in 0..=a.steps {
        if k > 0 {
            let act = match a.driver {
                Driver::Teacher => f.action(&w.track, &w.car),
                Driver::Zero => [0.0; 3],
            };
            if w.step(act).end.is_some() && k < a.steps {
                eprintln!("episode ended at step {k}");
            }
        }
        if k % every == 0 {
            let p = a.out.join(format!("obs_seed{}_step{k:04}.png", a.seed));
            let img = upscale(STATE_W, STATE_H, w.frame(), a.scale.max(1));
            write_rgb(
                &p,
                (STATE_W * a.scale.max(1)) as u32,
                (STATE_H * a.scale.max(1)) as u32,
                &img,
            )?;
            written += 1;
        }
        if w.last.end.is_some() {
            break;
        }
    }
    println!("wrote {written} observation(s) to {}", a.out.display());
    Ok(())
}

fn compare_golden(dir: &Path, out: &Path, scale: usize) -> Result<(), String> {
    let path = dir.join("car_racing_dynamics_0_4.json");
    let text = std::fs::read_to_string(&path).map_err(|e| format!("{}: {e}", path.display()))?;
    let g: Value = serde_json::from_str(&text).map_err(|e| e.to_string())?;
    let obs_steps = [0usize, 1, 10, 50, 100, 200];
    println!("| run | step | MAD R | MAD G | MAD B | image |");
    println!("|---|---|---|---|---|---|");
    let mut total = [0.0f64; 3];
    let mut count = 0;
    for run in g["runs"].as_array().ok_or("no runs")? {
        if run["seed"].as_u64() != Some(0) {
            continue;
        }
        let mode = run["mode"].as_str().unwrap_or("?").to_string();
        let acts = run["actions"].as_array().ok_or("no actions")?;
        let mut w = CarRacing::new(CarRacingConfig::default(), 0);
        for k in 0..=*obs_steps.last().unwrap() {
            if k > 0 {
                let a = acts[k - 1].as_array().ok_or("bad action")?;
                let v = |i: usize| a[i].as_f64().unwrap_or(0.0) as f32;
                w.step([v(0), v(1), v(2)]);
            }
            if !obs_steps.contains(&k) {
                continue;
            }
            let name = if mode == "pursuit" {
                format!("car_racing_obs_seed0_pursuit_step{k:03}.png")
            } else {
                format!("car_racing_obs_seed0_step{k:03}.png")
            };
            let (gw, gh, gym) = read_rgb(&dir.join(&name))?;
            if gw as usize != STATE_W || gh as usize != STATE_H {
                return Err(format!("{name}: unexpected size {gw}x{gh}"));
            }
            let ours = w.frame();
            let mut mad = [0.0f64; 3];
            let mut diff = vec![0u8; ours.len()];
            for i in 0..ours.len() {
                let d = (ours[i] as i32 - gym[i] as i32).unsigned_abs();
                mad[i % 3] += d as f64;
                diff[i] = (d * 4).min(255) as u8;
            }
            let px = (STATE_W * STATE_H) as f64;
            mad.iter_mut().for_each(|m| *m /= px);
            for c in 0..3 {
                total[c] += mad[c];
            }
            count += 1;
            // Side by side: Gymnasium | ours | |difference|×4, 2 px gaps.
            let gap = 2;
            let sw = STATE_W * 3 + 2 * gap;
            let mut img = vec![255u8; sw * STATE_H * 3];
            for (slot, src) in [&gym[..], ours, &diff[..]].into_iter().enumerate() {
                for y in 0..STATE_H {
                    let d0 = (y * sw + slot * (STATE_W + gap)) * 3;
                    img[d0..d0 + STATE_W * 3]
                        .copy_from_slice(&src[y * STATE_W * 3..(y + 1) * STATE_W * 3]);
                }
            }
            let p = out.join(format!("compare_seed0_{mode}_step{k:03}.png"));
            let big = upscale(sw, STATE_H, &img, scale);
            write_rgb(&p, (sw * scale) as u32, (STATE_H * scale) as u32, &big)?;
            println!(
                "| seed 0 {mode} | {k} | {:.2} | {:.2} | {:.2} | {} |",
                mad[0],
                mad[1],
                mad[2],
                p.display()
            );
        }
    }
    if count > 0 {
        let n = count as f64;
        println!(
            "mean over {count} observations: R {:.2} G {:.2} B {:.2}",
            total[0] / n,
            total[1] / n,
            total[2] / n
        );
    }
    Ok(())
}
