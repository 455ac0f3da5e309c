//! `dcoach eval`: scores a driver over many tracks.

use crate::envs::{car_racing_only, Driver};
use dcoach_agent::model::Deployment;
use dcoach_sims::car_racing::teacher::run_teacher_episode;
use dcoach_sims::car_racing::{
    check_gas_gain, check_horizon_max, check_lateral_accel, CarRacing, CarRacingConfig,
    PathFollower, PursuitParams,
};
use dcoach_sims::World;
use serde_json::json;

/// Arguments of `dcoach eval`.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// The world: car-racing, the one this command drives.
    #[arg(long, value_parser = World::parse)]
    pub env: World,
    /// Who drives.
    #[arg(long, value_enum, default_value = "teacher")]
    pub driver: Driver,
    /// Number of tracks (seeds seed-start .. seed-start + tracks).
    #[arg(long, default_value_t = 100)]
    pub tracks: u64,
    /// First track seed.
    #[arg(long, default_value_t = 0)]
    pub seed_start: u64,
    /// Write {"seeds", "scores", "mean", "std", "min", "max", "n_ge_900"} here.
    #[arg(long)]
    pub json: Option<std::path::PathBuf>,
    /// Render the observation every step (scores do not depend on it).
    #[arg(long)]
    pub render: bool,
    /// Use the golden reference controller's parameters instead of this teacher's.
    #[arg(long)]
    pub reference_params: bool,
    /// The teacher's allowed lateral acceleration in bends, m/s² (its speed
    /// target is sqrt(A / curvature); `--settings refined` teaches with 140).
    #[arg(long, value_name = "A")]
    pub teacher_lateral_accel: Option<f64>,
    /// The teacher's gas per m/s below its speed target, 1/(m/s) (0: full
    /// gas until the target; `--settings refined` teaches with 0.1).
    #[arg(long, value_name = "G")]
    pub teacher_gas_gain: Option<f64>,
    /// The farthest bend the teacher slows down for, metres (0: no limit;
    /// `--settings refined` teaches with 20).
    #[arg(long, value_name = "M")]
    pub teacher_horizon_max: Option<f64>,
    /// Print one line per episode.
    #[arg(long)]
    pub verbose: bool,
    /// Score this learned pixel policy (written by `dcoach-robot --save`)
    /// instead of a built-in driver, without a teacher.
    #[arg(long)]
    pub policy: Option<std::path::PathBuf>,
    /// With --policy: drive it made left–right symmetric, the mean of its
    /// action on the view and the mirrored action on the mirrored view
    /// (default: as the policy file records; `--settings refined` runs record it).
    #[arg(long, requires = "policy", conflicts_with = "network_alone")]
    pub symmetric: bool,
    /// With --policy: drive the network alone even if the file records a
    /// symmetric deployment.
    #[arg(long, requires = "policy")]
    pub network_alone: bool,
}

/// Runs `dcoach eval`.
pub fn run(a: Args) -> Result<(), String> {
    car_racing_only(a.env, "eval")?;
    if let Some(p) = &a.policy {
        return crate::policy_eval::run(
            p,
            a.seed_start,
            a.tracks,
            a.json.as_deref(),
            a.verbose,
            match (a.symmetric, a.network_alone) {
                (true, _) => Some(Deployment::Symmetric),
                (_, true) => Some(Deployment::Alone),
                _ => None,
            },
        );
    }
    let cfg = CarRacingConfig {
        render: a.render,
        ..Default::default()
    };
    let mut params = if a.reference_params {
        PursuitParams::reference()
    } else {
        PursuitParams::default()
    };
    if let Some(g) = a.teacher_lateral_accel {
        params.a_lat =
            check_lateral_accel(g).map_err(|e| format!("--teacher-lateral-accel: {e}"))?;
    }
    if let Some(g) = a.teacher_gas_gain {
        params.gas_gain = check_gas_gain(g).map_err(|e| format!("--teacher-gas-gain: {e}"))?;
    }
    if let Some(m) = a.teacher_horizon_max {
        params.horizon_max =
            check_horizon_max(m).map_err(|e| format!("--teacher-horizon-max: {e}"))?;
    }
    let mut world = CarRacing::new(cfg, a.seed_start);
    let mut follower = PathFollower::new(params);
    let seeds: Vec<u64> = (a.seed_start..a.seed_start + a.tracks).collect();
    let mut scores = Vec::with_capacity(seeds.len());
    let mut laps = 0;
    let bar = if a.verbose {
        indicatif::ProgressBar::hidden()
    } else {
        crate::progress::bar(a.tracks, "tracks")
    };
    for &s in &seeds {
        let (score, steps, vis, tot, lap) = match a.driver {
            Driver::Teacher => {
                let r = run_teacher_episode(&mut world, &mut follower, s);
                (
                    r.score,
                    r.steps,
                    r.tiles_visited,
                    r.tiles_total,
                    r.lap_finished,
                )
            }
            Driver::Zero => {
                world.reset(s);
                let mut ret = 0.0;
                loop {
                    let st = world.step([0.0; 3]);
                    ret += st.reward;
                    if st.end.is_some() {
                        break;
                    }
                }
                (
                    ret,
                    world.steps,
                    world.visited_count,
                    world.n_tiles(),
                    false,
                )
            }
        };
        laps += lap as usize;
        if a.verbose {
            println!(
                "seed {s:>6}: score {score:8.2}  steps {steps:4}  tiles {vis}/{tot}  lap {lap}"
            );
        }
        scores.push(score);
        bar.inc(1);
    }
    bar.finish_and_clear();
    if scores.is_empty() {
        return Err("no tracks".into());
    }
    let n = scores.len() as f64;
    let mean = scores.iter().sum::<f64>() / n;
    let std = (scores.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / n).sqrt();
    let min = scores.iter().cloned().fold(f64::INFINITY, f64::min);
    let max = scores.iter().cloned().fold(f64::NEG_INFINITY, f64::max);
    let ge = scores.iter().filter(|&&x| x >= 900.0).count();
    let below: Vec<String> = seeds
        .iter()
        .zip(&scores)
        .filter(|(_, &x)| x < 900.0)
        .map(|(s, x)| format!("{s} ({x:.1})"))
        .collect();
    println!(
        "car-racing, driver {:?}, seeds {}..={} ({} tracks)",
        a.driver,
        a.seed_start,
        a.seed_start + a.tracks - 1,
        a.tracks
    );
    println!("| mean | s.d. | min | max | >= 900 | laps finished |");
    println!("|---|---|---|---|---|---|");
    println!(
        "| {mean:.2} | {std:.2} | {min:.2} | {max:.2} | {ge} / {} | {laps} |",
        scores.len()
    );
    if !below.is_empty() {
        println!("below 900: {}", below.join(", "));
    }
    if let Some(p) = a.json {
        let v = json!({
            "seeds": seeds, "scores": scores, "mean": mean, "std": std,
            "min": min, "max": max, "n_ge_900": ge,
        });
        std::fs::write(&p, v.to_string()).map_err(|e| format!("{}: {e}", p.display()))?;
    }
    Ok(())
}
