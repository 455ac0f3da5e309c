//! The Duckie learning curve over seeds: track fraction per simulated minute
//! (median over seeds of each seed's per-minute mean), the first minute each
//! seed reaches a threshold, and the final policies without teacher.
//! `cargo run --release -p dcoach-agent --example duckie_curve -- [SEEDS=10] [MINUTES=10] [ENCODER] [THREADS=2] [JSON] [LEARNER]`
//! (ENCODER: a model file, `pooled` for the stand-in, default the shipped
//! one; `-` skips JSON; LEARNER: offload, the Duckie default, or inline).

use dcoach_agent::alloc_count::CountingAllocator;
use dcoach_agent::desk::{DeskOptions, LearnerMode, SimKind};
use dcoach_agent::experiment::{
    first_minute_reaching, median, median_curve, minute_track_fraction, run_seeds,
};
use serde_json::json;

#[global_allocator]
static ALLOC: CountingAllocator = CountingAllocator;

fn main() {
    let a: Vec<String> = std::env::args().skip(1).collect();
    let seeds: u64 = a.first().and_then(|s| s.parse().ok()).unwrap_or(10);
    let minutes: f64 = a.get(1).and_then(|s| s.parse().ok()).unwrap_or(10.0);
    let encoder = a.get(2).filter(|s| *s != "-").map(std::path::PathBuf::from);
    let threads: usize = a.get(3).and_then(|s| s.parse().ok()).unwrap_or(2);
    let learner = match a.get(5).map(String::as_str) {
        None | Some("offload") => LearnerMode::Offload,
        Some("inline") => LearnerMode::Inline,
        Some(o) => panic!("LEARNER: \"{o}\" is not offload or inline"),
    };
    let base = DeskOptions {
        sim: SimKind::Duckie,
        learner: Some(learner),
        minutes,
        encoder,
        eval_episodes: 6,
        print_episodes: false,
        ..DeskOptions::default()
    };
    let seeds: Vec<u64> = (0..seeds).collect();
    let t0 = std::time::Instant::now();
    let results = run_seeds(&base, &seeds, threads).unwrap_or_else(|e| panic!("{e}"));
    let m = minutes.ceil() as usize;
    let per: Vec<Vec<Option<f64>>> = results
        .iter()
        .map(|r| minute_track_fraction(&r.report.episodes, m))
        .collect();
    let med = median_curve(&per, m);
    println!(
        "Duckie right lane, P_err 0, learner {}, {} seeds, {} simulated minutes ({:.0} s wall)",
        learner.name(),
        seeds.len(),
        minutes,
        t0.elapsed().as_secs_f64()
    );
    println!(
        "minute  median track %   per-seed mean track % of the episodes ending in that minute"
    );
    for (i, v) in med.iter().enumerate() {
        let row: Vec<String> = per
            .iter()
            .map(|p| {
                p[i].map(|x| format!("{:5.1}", 100.0 * x))
                    .unwrap_or_else(|| "    -".into())
            })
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
    println!(
        "final policy without teacher (6 episodes, 2 per layout): mean track % per seed {:?}",
        finals
            .iter()
            .map(|f| (1000.0 * f).round() / 10.0)
            .collect::<Vec<_>>()
    );
    let allocs: u64 = results
        .iter()
        .map(|r| r.report.allocations_during_ticks)
        .sum();
    println!("allocations during ticks (all runs): {allocs}");
    if let Some(p) = a.get(4).filter(|p| *p != "-") {
        let j = json!({"median_curve": med, "per_seed": per, "first_minute_90": firsts, "final": finals});
        std::fs::write(p, serde_json::to_string_pretty(&j).unwrap()).unwrap();
    }
}
