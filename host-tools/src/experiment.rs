//! `dcoach experiment`: the paper's simulated-teacher learning curves.

use dcoach_agent::desk::DeskResult;
use dcoach_agent::desk::{DeskOptions, LearnerMode, World};
use dcoach_agent::experiment::{
    curve, first_minute_reaching, median, median_curve, minute_means, minute_track_fraction,
    run_seeds, settle_minute,
};
use serde_json::json;
use std::path::PathBuf;

/// Arguments of `dcoach experiment`.
#[derive(clap::Args)]
pub struct Args {
    /// Simulated world.
    #[arg(long, default_value = "cartpole")]
    env: String,
    /// Seeds as FIRST..LAST (inclusive).
    #[arg(long, default_value = "0..29")]
    seeds: String,
    /// Teaching minutes per run.
    #[arg(long, default_value_t = 10.0)]
    minutes: f64,
    /// Probability that a correction is wrong.
    #[arg(long, default_value_t = 0.0)]
    p_err: f64,
    /// The paper's ablation: no correction buffer.
    #[arg(long)]
    no_buffer: bool,
    /// Learning rate (default: the preset's).
    #[arg(long)]
    lr: Option<f32>,
    /// Where the mini-batch steps are taken: inline (in the tick, the
    /// paper's Algorithm 1) or offload (a worker thread, added D ticks
    /// later; default: the world's, inline for cartpole and car-racing).
    #[arg(long, value_parser = ["inline", "offload"])]
    learner: Option<String>,
    /// With --learner offload: ticks between drawing a mini-batch step and
    /// adding its change (default 1).
    #[arg(long)]
    batch_delay: Option<u32>,
    /// Worker threads (default: all cores).
    #[arg(long)]
    threads: Option<usize>,
    /// Episodes scoring each final policy without teacher.
    #[arg(long, default_value_t = 10)]
    eval_episodes: u32,
    /// Return counted as "solved" for the settling minute.
    #[arg(long, default_value_t = 475.0)]
    solved: f64,
    /// Write per-seed and mean curves as JSON.
    #[arg(long)]
    json: Option<PathBuf>,
    /// Frozen encoder of a world seen through a camera (car-racing: required;
    /// duckie: default the shipped one, `pooled` for the fixed stand-in).
    #[arg(long)]
    encoder: Option<PathBuf>,
}

fn parse_seeds(s: &str) -> Result<Vec<u64>, String> {
    let bad = || format!("--seeds: \"{s}\" is not FIRST..LAST (e.g. 0..29)");
    let (a, b) = s.split_once("..").ok_or_else(bad)?;
    let (a, b): (u64, u64) = (a.parse().map_err(|_| bad())?, b.parse().map_err(|_| bad())?);
    if b < a {
        return Err(bad());
    }
    Ok((a..=b).collect())
}

/// Runs the experiment and prints its curve.
pub fn run(a: Args) -> Result<(), String> {
    let sim = World::parse(&a.env).map_err(|e| format!("--env: {e}"))?;
    let seeds = parse_seeds(&a.seeds)?;
    let minutes = a.minutes.ceil() as usize;
    let base = DeskOptions {
        world: dcoach_agent::desk::WorldOptions {
            sim,
            eval_episodes: a.eval_episodes,
            encoder: a.encoder.clone(),
            ..Default::default()
        },
        run: dcoach_agent::desk::RunOptions {
            minutes: a.minutes,
            print_episodes: false,
            ..Default::default()
        },
        learner: dcoach_agent::desk::LearnerOverrides {
            use_buffer: !a.no_buffer,
            lr: a.lr,
            mode: a.learner.as_deref().map(LearnerMode::parse).transpose()?,
            batch_delay: a.batch_delay,
            ..Default::default()
        },
        teacher: dcoach_agent::desk::TeacherOverrides {
            p_err: a.p_err,
            ..Default::default()
        },
        ..DeskOptions::default()
    };
    let mode = base.batch_delay_for(sim);
    let threads = a.threads.unwrap_or_else(|| {
        std::thread::available_parallelism()
            .map(|n| n.get())
            .unwrap_or(1)
    });
    eprintln!(
        "experiment: {} seeds {}..{}, {} min, p_err {}, buffer {}, learner {}, {} threads",
        sim.name(),
        seeds[0],
        seeds[seeds.len() - 1],
        a.minutes,
        a.p_err,
        if a.no_buffer { "off" } else { "on" },
        match mode {
            0 => "inline".to_string(),
            d => format!("offload (D {d})"),
        },
        threads
    );
    let t0 = std::time::Instant::now();
    let results = run_seeds(&base, &seeds, threads)?;
    let wall = t0.elapsed().as_secs_f64();
    if sim == World::Duckie {
        return print_track_curve(&a, &results, &seeds, mode, wall);
    }
    let mean_curve = curve(&results, minutes);
    let settle: Vec<Option<f64>> = results
        .iter()
        .map(|r| settle_minute(&r.report.episodes, a.solved))
        .collect();
    let finals: Vec<f64> = results
        .iter()
        .map(|r| r.final_returns.iter().sum::<f64>() / r.final_returns.len().max(1) as f64)
        .collect();
    let final_mean = finals.iter().sum::<f64>() / finals.len().max(1) as f64;
    let allocs: u64 = results
        .iter()
        .map(|r| r.report.allocations_during_ticks)
        .sum();
    println!("minute  mean return");
    for (m, v) in mean_curve.iter().enumerate() {
        println!("{:6}  {:8.1}", m + 1, v);
    }
    let auc: f64 = mean_curve.iter().filter(|v| v.is_finite()).sum();
    let never = settle.iter().filter(|s| s.is_none()).count();
    println!("area under the curve (sum of per-minute means): {auc:.1}");
    println!(
        "median minute after which every episode returns >= {}: {:.2} ({} of {} runs never settled)",
        a.solved,
        median(&settle),
        never,
        settle.len()
    );
    println!(
        "final policy without teacher: mean {:.1} over {} runs x {} episodes",
        final_mean,
        finals.len(),
        a.eval_episodes
    );
    let counted = results.iter().all(|r| r.report.allocation_counting);
    println!(
        "allocations during ticks (all runs): {allocs}{}",
        if counted {
            ""
        } else {
            " (counting allocator not installed)"
        }
    );
    println!("wall time {wall:.1} s");
    if let Some(path) = a.json {
        let per_seed: Vec<_> = results
            .iter()
            .zip(&seeds)
            .map(|(r, s)| {
                json!({
                    "seed": s,
                    "minute_means": minute_means(&r.report.episodes, minutes),
                    "settle_minute": settle_minute(&r.report.episodes, a.solved),
                    "final_policy_returns": r.final_returns,
                    "weights_sha256": r.weights_sha256,
                    "corrections": r.summary["corrections"],
                })
            })
            .collect();
        let doc = json!({
            "env": sim.name(), "minutes": a.minutes, "p_err": a.p_err, "use_buffer": !a.no_buffer, "batch_delay": mode,
            "seeds": seeds, "mean_curve": mean_curve, "auc": auc,
            "median_settle_minute": median(&settle), "final_policy_mean": final_mean,
            "allocations_during_ticks": allocs, "runs": per_seed,
        });
        std::fs::write(&path, serde_json::to_string_pretty(&doc).unwrap())
            .map_err(|e| format!("--json {}: {e}", path.display()))?;
    }
    Ok(())
}

/// Duckie's curve: the track fraction per simulated minute (the median over
/// seeds of each seed's per-minute mean, and each seed's), the first minute
/// each seed reaches 90 %, and each final policy alone.
fn print_track_curve(
    a: &Args,
    results: &[DeskResult],
    seeds: &[u64],
    batch_delay: u32,
    wall: f64,
) -> Result<(), String> {
    let m = a.minutes.ceil() as usize;
    let per: Vec<Vec<Option<f64>>> = results
        .iter()
        .map(|r| minute_track_fraction(&r.report.episodes, m))
        .collect();
    let med = median_curve(&per, m);
    println!(
        "minute  median track %   per-seed mean track % of the episodes ending in that minute"
    );
    for (i, v) in med.iter().enumerate() {
        let row: Vec<String> = per
            .iter()
            .map(|p| p[i].map_or_else(|| "    -".into(), |x| format!("{:5.1}", 100.0 * x)))
            .collect();
        println!("{:6}  {:12.1}    {}", i + 1, 100.0 * v, row.join(" "));
    }
    let firsts: Vec<Option<f64>> = per
        .iter()
        .map(|p| first_minute_reaching(p, 0.9).map(|m| m as f64))
        .collect();
    println!(
        "first minute with mean track fraction >= 90 %: {:?}; median {}",
        firsts
            .iter()
            .map(|f| f.map(|x| x as u32))
            .collect::<Vec<_>>(),
        median(&firsts)
    );
    let finals: Vec<f64> = results
        .iter()
        .map(|r| {
            r.summary["final_track_fraction_mean"]
                .as_f64()
                .unwrap_or(0.0)
        })
        .collect();
    let mean = finals.iter().sum::<f64>() / finals.len().max(1) as f64;
    let sd = (finals.iter().map(|f| (f - mean).powi(2)).sum::<f64>()
        / (finals.len().max(2) - 1) as f64)
        .sqrt();
    println!(
        "final policy without teacher ({} episodes each): mean track % {:.1} (s.d. over seeds {:.1}); per seed {:?}",
        a.eval_episodes,
        100.0 * mean,
        100.0 * sd,
        finals.iter().map(|f| (1000.0 * f).round() / 10.0).collect::<Vec<_>>()
    );
    let allocs: u64 = results
        .iter()
        .map(|r| r.report.allocations_during_ticks)
        .sum();
    println!("allocations during ticks (all runs): {allocs}");
    println!("wall time {wall:.1} s");
    if let Some(path) = &a.json {
        let doc = json!({
            "env": "duckie", "minutes": a.minutes, "p_err": a.p_err, "batch_delay": batch_delay,
            "seeds": seeds, "median_curve": med, "per_seed": per, "first_minute_90": firsts,
            "final": finals, "final_mean": mean, "allocations_during_ticks": allocs,
            "weights_sha256": results.iter().map(|r| r.weights_sha256.clone()).collect::<Vec<_>>(),
        });
        std::fs::write(path, serde_json::to_string_pretty(&doc).unwrap())
            .map_err(|e| format!("--json {}: {e}", path.display()))?;
    }
    Ok(())
}
