//! The long tier: the shipped learning results of docs/results.md, re-measured
//! as `dcoach experiment` measures them, on the seeds they are reported on.
//! Minutes of release-build time each, so ignored by the default suite:
//! `bash scripts/test.sh --long` (or `cargo test --release -p dcoach-tests
//! --test long_results -- --ignored`) runs them.

use dcoach_agent::desk::{self, DeskOptions, World};
use dcoach_agent::experiment::{
    alone_curve, curve, first_alone_reaching, median, median_alone, run_seeds,
};

fn threads() -> usize {
    std::thread::available_parallelism().map_or(1, |n| n.get())
}

/// The world's default settings taught for 10 minutes, the final policy
/// scored alone over `eval_episodes`.
fn ten_minutes(sim: World, eval_episodes: u32) -> DeskOptions {
    DeskOptions {
        world: desk::WorldOptions {
            sim,
            eval_episodes,
            ..Default::default()
        },
        run: desk::RunOptions {
            minutes: 10.0,
            ..Default::default()
        },
        ..DeskOptions::default()
    }
}

/// Cart-Pole, the paper's settings, seeds 0..29, 10 minutes: the goals of
/// docs/results.md's table (mean return over seeds of the episodes ending
/// in minutes 2, 5 and 10; the final policy alone).
#[test]
#[ignore = "long: 30 ten-minute Cart-Pole runs (scripts/test.sh --long)"]
fn cartpole_meets_the_papers_curve_over_thirty_seeds() {
    let base = ten_minutes(World::CartPole, 10);
    let seeds: Vec<u64> = (0..30).collect();
    let results = run_seeds(&base, &seeds, threads()).unwrap();
    let c = curve(&results, 10);
    let finals: Vec<f64> = results
        .iter()
        .map(|r| r.final_returns.iter().sum::<f64>() / r.final_returns.len().max(1) as f64)
        .collect();
    let final_mean = finals.iter().sum::<f64>() / finals.len() as f64;
    println!(
        "cartpole, seeds 0..29: minute 2 {:.1}, minute 5 {:.1}, minute 10 {:.1}, final alone {final_mean:.1}",
        c[1], c[4], c[9]
    );
    assert!(c[1] >= 400.0, "minute 2: {:.1} < 400", c[1]);
    assert!(c[4] >= 440.0, "minute 5: {:.1} < 440", c[4]);
    assert!(c[9] >= 480.0, "minute 10: {:.1} < 480", c[9]);
    assert!(
        final_mean >= 490.0,
        "final policy alone {final_mean:.1} < 490"
    );
}

/// Duckie, the main job's settings, fresh seeds 100..109, 10 minutes: the
/// policy alone after the run, scored on 150 episodes (50 starts per
/// layout), drives at least 90 % of the track on every seed
/// (docs/results.md: seed 102 the lowest, 91.4), and the median curve alone
/// crosses 90 % by minute 5. The runs are deterministic: this fails only
/// when what is learnt changes.
#[test]
#[ignore = "long: 10 ten-minute Duckie runs scored on 150 episodes (scripts/test.sh --long)"]
fn duckie_drives_alone_on_fresh_seeds_after_ten_minutes() {
    let base = ten_minutes(World::Duckie, 150);
    let seeds: Vec<u64> = (100..110).collect();
    let results = run_seeds(&base, &seeds, threads()).unwrap();
    let finals: Vec<f64> = results
        .iter()
        .map(|r| 100.0 * r.summary["final_track_fraction_mean"].as_f64().unwrap())
        .collect();
    let curves: Vec<Vec<(f64, f64)>> = results.iter().map(alone_curve).collect();
    let med = median_alone(&curves);
    let firsts: Vec<Option<f64>> = curves
        .iter()
        .map(|c| first_alone_reaching(c, 90.0))
        .collect();
    println!("duckie, seeds 100..109: final alone per seed {finals:?}");
    println!("median curve alone (minute, %): {med:?}");
    println!(
        "first minute alone >= 90 %: {firsts:?}, median {}",
        median(&firsts)
    );
    let good = finals.iter().filter(|f| **f >= 90.0).count();
    assert!(
        good == 10,
        "{good} of 10 seeds drive >= 90 % alone: {finals:?}"
    );
    let crossed = first_alone_reaching(&med, 90.0);
    assert!(
        crossed.is_some_and(|m| m <= 5.0),
        "the median curve alone crosses 90 % at {crossed:?}, after minute 5: {med:?}"
    );
}
