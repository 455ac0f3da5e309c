//! Duckie Racing learns from the simulated teacher through the shipped
//! encoder: after half a simulated minute the taught episodes keep the right
//! lane, and after three minutes the policy keeps it alone, without the
//! teacher; without feedback the same network does not. Same seed, same
//! weights.

use dcoach_agent::alloc_count::CountingAllocator;
use dcoach_agent::desk::{self, DeskOptions, World};

#[global_allocator]
static ALLOC: CountingAllocator = CountingAllocator;

fn opts(seed: u64, alpha: f64) -> DeskOptions {
    DeskOptions {
        world: dcoach_agent::desk::WorldOptions {
            sim: World::Duckie,
            // One episode per layout, alone, at the end and each minute.
            eval_episodes: 3,
            ..Default::default()
        },
        run: dcoach_agent::desk::RunOptions {
            minutes: 3.0,
            seed,
            print_episodes: false,
            ..Default::default()
        },
        teacher: dcoach_agent::desk::TeacherOverrides {
            alpha: Some(alpha),
            ..Default::default()
        },
        ..DeskOptions::default()
    }
}

/// Mean track fraction of the episodes that ended after `after` minutes.
fn mean_fraction(r: &desk::DeskResult, after: f64) -> f64 {
    let done: Vec<f64> = r
        .report
        .episodes
        .iter()
        .filter(|e| e.end.is_some() && e.end_minute > after)
        .map(|e| e.progress)
        .collect();
    assert!(!done.is_empty());
    done.iter().sum::<f64>() / done.len() as f64
}

#[test]
fn three_minutes_of_corrections_keep_the_right_lane_taught_and_alone() {
    let taught = desk::run(&opts(5, 0.6)).unwrap();
    // The first episodes start from random weights; after half a minute
    // every episode must keep the lane for (nearly) a whole lap.
    let late: Vec<f64> = taught
        .report
        .episodes
        .iter()
        .filter(|e| e.end.is_some() && e.end_minute > 0.5)
        .map(|e| e.progress)
        .collect();
    assert!(
        !late.is_empty() && late.iter().all(|f| *f >= 0.9),
        "taught: track fractions after 0.5 min {late:?}"
    );
    // The policy alone: the deployed weight average after three minutes
    // drives every layout (seed 5 scores 100 %; the margin is one layout's
    // lap short by 30 %), and it did not at the start.
    let alone = taught.summary["final_policy_mean"].as_f64().unwrap();
    assert!(
        alone >= 90.0,
        "alone after 3 minutes: {:?}",
        taught.final_returns
    );
    let curve = &taught.summary["alone"]["curve"];
    let first = curve[0]["mean"].as_f64().unwrap();
    assert!(first < 50.0, "the untrained policy alone: {first}");
    assert_eq!(curve.as_array().unwrap().len(), 4, "{curve}");
    assert_eq!(taught.report.allocations_during_ticks, 0);
    assert!(taught.summary["corrections"].as_u64().unwrap() > 500);
    let untaught = desk::run(&opts(5, 0.0)).unwrap();
    let g = mean_fraction(&untaught, 0.0);
    assert!(g < 0.5, "without feedback: mean track fraction {g}");
    let g = untaught.summary["final_policy_mean"].as_f64().unwrap();
    assert!(g < 50.0, "without feedback, alone: {g} %");
    assert_eq!(untaught.summary["corrections"], 0);
    let again = desk::run(&opts(5, 0.6)).unwrap();
    assert_eq!(
        again.weights_sha256, taught.weights_sha256,
        "same seed, same weights"
    );
}
