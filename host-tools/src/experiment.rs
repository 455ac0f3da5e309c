//! `dcoach experiment`: the paper's simulated-teacher learning curves.

use dcoach_agent::desk::{DeskOptions, LearnerMode, SimKind};
use dcoach_agent::experiment::{curve, median, minute_means, run_seeds, settle_minute};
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
    let sim = SimKind::parse(&a.env)?;
    let seeds = parse_seeds(&a.seeds)?;
    let minutes = a.minutes.ceil() as usize;
    let base = DeskOptions {
        sim,
        minutes: a.minutes,
        p_err: a.p_err,
        use_buffer: !a.no_buffer,
        lr: a.lr,
        eval_episodes: a.eval_episodes,
        learner: a.learner.as_deref().map(|m| match m {
            "offload" => LearnerMode::Offload,
            _ => LearnerMode::Inline,
        }),
        batch_delay: a.batch_delay,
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
