//! `dcoach eval --policy FILE`: scores a learned pixel policy (encoder +
//! head, as `dcoach-robot --save` writes it) over tracks, without a teacher.

use dcoach_agent::desk::car_racing::{
    load_policy_as, mean_std, policy_input, score_tracks_counted,
};
use dcoach_agent::encoder::LATENT;
use dcoach_agent::model::Deployment;
use dcoach_agent::preset::car_racing::MOTION_S;
use serde_json::json;
use std::path::Path;

/// Scores the policy in `path` on seeds `seed_start..seed_start + tracks`
/// on all cores, driven as `drive` says or else as the file records; prints
/// the table (and per-track lines with `verbose`).
pub fn run(
    path: &Path,
    seed_start: u64,
    tracks: u64,
    json_out: Option<&Path>,
    verbose: bool,
    drive: Option<Deployment>,
) -> Result<(), String> {
    let path = path.to_path_buf();
    let seeds: Vec<u64> = (seed_start..seed_start + tracks).collect();
    if seeds.is_empty() {
        return Err("--tracks must be positive".into());
    }
    let threads = std::thread::available_parallelism().map_or(1, |n| n.get());
    let t0 = std::time::Instant::now();
    let seeds2 = seeds.clone();
    let bar = crate::progress::bar(tracks, "tracks");
    let done = {
        let bar = bar.clone();
        move || bar.inc(1)
    };
    // The head is 672 KB: load and run it on a thread with a large stack.
    let (scores, deployment, recorded, heads, motion) = std::thread::Builder::new()
        .stack_size(64 << 20)
        .spawn(move || -> Result<_, String> {
            // Heads of the latent alone, or of the latent and its motion.
            if policy_input(&path)? == MOTION_S {
                let (enc, policy, recorded) = load_policy_as::<MOTION_S>(&path)?;
                let deployment = drive.unwrap_or(recorded);
                return Ok((
                    score_tracks_counted(&enc, &policy, &seeds2, threads, deployment, &done),
                    deployment,
                    recorded,
                    policy.len(),
                    true,
                ));
            }
            let (enc, policy, recorded) = load_policy_as::<LATENT>(&path)?;
            let deployment = drive.unwrap_or(recorded);
            Ok((
                score_tracks_counted(&enc, &policy, &seeds2, threads, deployment, &done),
                deployment,
                recorded,
                policy.len(),
                false,
            ))
        })
        .map_err(|e| e.to_string())?
        .join()
        .map_err(|_| "evaluation thread panicked".to_string())??;
    bar.finish_and_clear();
    let v: Vec<f64> = scores.iter().map(|s| s.score).collect();
    if verbose {
        for s in &scores {
            println!(
                "seed {:>6}: score {:8.2}  steps {:4}  tiles {:.1} %",
                s.seed,
                s.score,
                s.steps,
                100.0 * s.progress
            );
        }
    }
    let (mean, std) = mean_std(&v);
    let min = v.iter().cloned().fold(f64::INFINITY, f64::min);
    let max = v.iter().cloned().fold(f64::NEG_INFINITY, f64::max);
    let ge = v.iter().filter(|&&x| x >= 900.0).count();
    println!(
        "car-racing, learned policy{}{}{}{} (no teacher), seeds {}..={} ({} tracks, {:.1} s)",
        if motion {
            " seeing the view's motion"
        } else {
            ""
        },
        if heads > 1 {
            format!(", mean of {heads} heads,")
        } else {
            String::new()
        },
        if deployment == Deployment::Symmetric {
            " made symmetric"
        } else {
            ", network alone"
        },
        if deployment == recorded {
            " as the file records"
        } else {
            " (overriding the file)"
        },
        seed_start,
        seed_start + tracks - 1,
        tracks,
        t0.elapsed().as_secs_f64()
    );
    println!("| mean | s.d. | min | max | >= 900 |");
    println!("|---|---|---|---|---|");
    println!(
        "| {mean:.2} | {std:.2} | {min:.2} | {max:.2} | {ge} / {} |",
        v.len()
    );
    if let Some(p) = json_out {
        let j = json!({"seeds": seeds, "scores": v, "mean": mean, "std": std, "min": min, "max": max, "n_ge_900": ge, "symmetric": deployment == Deployment::Symmetric, "recorded_symmetric": recorded == Deployment::Symmetric, "heads": heads, "motion": motion});
        std::fs::write(p, j.to_string()).map_err(|e| format!("{}: {e}", p.display()))?;
    }
    Ok(())
}
