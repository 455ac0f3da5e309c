//! `dcoach experiment`: the paper's simulated-teacher learning curves.

use dcoach_agent::desk::DeskResult;
use dcoach_agent::desk::{DeskOptions, LearnerMode, World};
use dcoach_agent::experiment::{
    alone_curve, curve, first_alone_reaching, first_minute_reaching, median, median_alone,
    median_curve, minute_means, minute_track_fraction, run_seeds_with, settle_minute,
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
    /// Duckie: the task, right-lane (default) or free.
    #[arg(long, value_parser = dcoach_agent::desk::duckie::parse_task)]
    task: Option<dcoach_sims::duckie::DuckieTask>,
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
    /// Deploy (and score) the Polyak average of the weights over about this
    /// many ticks instead of the last weights (default: the preset's, 0).
    #[arg(long, value_name = "TICKS")]
    average_ticks: Option<u32>,
    /// Simulated teacher: silent on a dimension while its action and the
    /// agent's differ by at most D, action units (one value, or one per
    /// dimension separated by commas; default: the preset's).
    #[arg(long, value_name = "D", value_delimiter = ',')]
    dead_zone: Option<Vec<f64>>,
    /// Error magnitude e (default: the preset's).
    #[arg(long)]
    error_magnitude: Option<f32>,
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
    /// Draw the curves as a PNG: the median over seeds of the taught
    /// episodes and of the policy alone per minute, and the corrections.
    #[arg(long, value_name = "FILE.png")]
    plot: Option<PathBuf>,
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
            task: a.task.unwrap_or(dcoach_sims::duckie::DuckieTask::RightLane),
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
            average_ticks: a.average_ticks,
            error_magnitude: a.error_magnitude,
            ..Default::default()
        },
        teacher: dcoach_agent::desk::TeacherOverrides {
            p_err: a.p_err,
            dead_zone: a.dead_zone.clone(),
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
    let bar = crate::progress::bar(seeds.len() as u64, "runs");
    let results = run_seeds_with(&base, &seeds, threads, &|n| bar.set_position(n as u64))?;
    bar.finish_and_clear();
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
    let alone = print_alone(&results, "", a.solved);
    let auc: f64 = mean_curve.iter().filter(|v| v.is_finite()).sum();
    let never = settle.iter().filter(|s| s.is_none()).count();
    println!("area under the curve (sum of per-minute means): {auc:.1}");
    println!(
        "median minute after which every episode returns >= {}: {} ({} of {} runs never settled)",
        a.solved,
        median_words(&settle),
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
    if let Some(path) = &a.plot {
        let taught: Vec<(f64, f64)> = mean_curve
            .iter()
            .enumerate()
            .filter(|(_, v)| v.is_finite())
            .map(|(m, v)| ((m + 1) as f64, *v))
            .collect();
        plot(
            &a,
            sim,
            mode,
            path,
            "return",
            "mean taught return",
            &taught,
            &alone.0,
            &results,
        )?;
    }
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
                    "alone": alone_curve(r),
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
            "median_alone": alone.0, "first_minute_alone_solved": alone.1,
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
        "first minute with mean track fraction >= 90 % while taught: {}; median {}",
        minutes_list(&firsts),
        median_words(&firsts)
    );
    let alone = print_alone(results, " %", 90.0);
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
    if let Some(path) = &a.plot {
        let taught: Vec<(f64, f64)> = med
            .iter()
            .enumerate()
            .filter(|(_, v)| v.is_finite())
            .map(|(m, v)| ((m + 1) as f64, 100.0 * v))
            .collect();
        plot(
            a,
            World::Duckie,
            batch_delay,
            path,
            "track %",
            "median taught track %",
            &taught,
            &alone.0,
            results,
        )?;
    }
    if let Some(path) = &a.json {
        let doc = json!({
            "env": "duckie", "minutes": a.minutes, "p_err": a.p_err, "batch_delay": batch_delay,
            "seeds": seeds, "median_curve": med, "per_seed": per, "first_minute_90": firsts,
            "median_alone": alone.0, "first_minute_alone_90": alone.1,
            "alone": results.iter().map(alone_curve).collect::<Vec<_>>(),
            "final": finals, "final_mean": mean, "allocations_during_ticks": allocs,
            "weights_sha256": results.iter().map(|r| r.weights_sha256.clone()).collect::<Vec<_>>(),
        });
        std::fs::write(path, serde_json::to_string_pretty(&doc).unwrap())
            .map_err(|e| format!("--json {}: {e}", path.display()))?;
    }
    Ok(())
}

/// Minutes (or "-" for never) separated by spaces.
fn minutes_list(v: &[Option<f64>]) -> String {
    v.iter()
        .map(|m| m.map_or("-".to_string(), |m| format!("{m}")))
        .collect::<Vec<_>>()
        .join(" ")
}

/// The median of minutes where "never" counts as later than any: a number,
/// or words when more than half never got there.
fn median_words(v: &[Option<f64>]) -> String {
    let m = median(v);
    if m.is_finite() {
        format!("{m}")
    } else {
        "never (not reached by half the seeds or more)".to_string()
    }
}

/// Prints the curve of the policy alone (median over seeds per scored
/// minute, and each seed's) and the first scored minute each seed reaches
/// `threshold` alone; returns the median curve and those minutes.
fn print_alone(
    results: &[DeskResult],
    unit: &str,
    threshold: f64,
) -> (Vec<(f64, f64)>, Vec<Option<f64>>) {
    let curves: Vec<Vec<(f64, f64)>> = results.iter().map(alone_curve).collect();
    let med = median_alone(&curves);
    if med.is_empty() {
        return (med, Vec::new());
    }
    println!("minute  median alone{unit}   per seed: the policy without the teacher");
    for (m, v) in &med {
        let row: Vec<String> = curves
            .iter()
            .map(|c| {
                c.iter()
                    .find(|p| p.0 == *m)
                    .map_or_else(|| "    -".into(), |p| format!("{:5.1}", p.1))
            })
            .collect();
        println!("{m:6.1}  {v:12.1}    {}", row.join(" "));
    }
    let firsts: Vec<Option<f64>> = curves
        .iter()
        .map(|c| first_alone_reaching(c, threshold))
        .collect();
    println!(
        "first minute the policy alone reaches {threshold}{unit}: {}; median {}",
        minutes_list(&firsts),
        median_words(&firsts)
    );
    (med, firsts)
}

/// The experiment's figure: `taught` and the median curve `alone` per
/// minute, the median corrections per minute below.
#[allow(clippy::too_many_arguments)]
fn plot(
    a: &Args,
    sim: World,
    batch_delay: u32,
    path: &std::path::Path,
    title: &str,
    taught_name: &str,
    taught: &[(f64, f64)],
    alone: &[(f64, f64)],
    results: &[DeskResult],
) -> Result<(), String> {
    use crate::plot::{figure, Line, ALONE, CORRECTIONS, TAUGHT};
    let m = a.minutes.ceil() as usize;
    let per_minute: Vec<Vec<Option<f64>>> = results
        .iter()
        .map(|r| {
            let mut c = vec![0.0; m];
            for e in &r.report.episodes {
                c[(e.end_minute.ceil() as usize).clamp(1, m) - 1] += e.corrections as f64;
            }
            c.into_iter().map(Some).collect()
        })
        .collect();
    let corrections: Vec<(f64, f64)> = median_curve(&per_minute, m)
        .into_iter()
        .enumerate()
        .map(|(i, v)| (i as f64, v))
        .collect();
    let mut heading = format!(
        "experiment {}, seeds {}, {} min, p_err {}, buffer {}, {}",
        sim.name(),
        a.seeds,
        a.minutes,
        a.p_err,
        if a.no_buffer { "off" } else { "on" },
        match batch_delay {
            0 => "inline".to_string(),
            d => format!("offload d {d}"),
        }
    );
    if let Some(t) = results.first().and_then(|r| r.summary["task"].as_str()) {
        heading += &format!(", task {t}");
    }
    // The settings the runs used that the line above does not name.
    if let Some(c) = results.first().map(|r| &r.summary["config"]) {
        if let Some(n) = c["average_ticks"].as_u64().filter(|n| *n > 0) {
            heading += &format!(", average {n} ticks");
        }
        let zone: Vec<String> = c["dead_zone"]
            .as_array()
            .into_iter()
            .flatten()
            .filter_map(|v| v.as_f64())
            .map(|v| format!("{v}"))
            .collect();
        if zone.iter().any(|z| z != "0") {
            heading += &format!(", dead zone {}", zone.join(" "));
        }
        if let Some(e) = c["error_magnitude"].as_f64() {
            heading += &format!(", e {}", e as f32);
        }
        if let Some(lr) = c["lr"].as_f64() {
            heading += &format!(", lr {}", lr as f32);
        }
    }
    let top = [
        Line {
            pts: taught,
            color: TAUGHT,
            name: taught_name,
        },
        Line {
            pts: alone,
            color: ALONE,
            name: "median policy alone",
        },
    ];
    let bottom = [Line {
        pts: &corrections,
        color: CORRECTIONS,
        name: "",
    }];
    figure(
        path,
        (960, 640),
        &heading,
        a.minutes,
        title,
        &top,
        "median corrections per minute",
        &bottom,
    )
    .map_err(|e| format!("--plot {e}"))?;
    println!("figure written to {}", path.display());
    Ok(())
}
