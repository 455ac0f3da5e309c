//! The curve alone: a desk run scores its policy without the teacher on a
//! schedule, on a thread of its own, and that changes nothing the run
//! learns; the last point is the policy the run ends with.

use dcoach_agent::alloc_count::CountingAllocator;
use dcoach_agent::desk::{self, DeskOptions, World};

#[global_allocator]
static ALLOC: CountingAllocator = CountingAllocator;

fn opts(sim: World, minutes: f64, every: f64, episodes: u32) -> DeskOptions {
    DeskOptions {
        world: desk::WorldOptions {
            sim,
            eval_episodes: episodes,
            score_every: every,
            score_episodes: Some(episodes),
            ..Default::default()
        },
        run: desk::RunOptions {
            minutes,
            seed: 5,
            print_episodes: false,
            ..Default::default()
        },
        ..DeskOptions::default()
    }
}

fn curve(r: &desk::DeskResult) -> Vec<(f64, Vec<f64>)> {
    r.summary["alone"]["curve"]
        .as_array()
        .unwrap()
        .iter()
        .map(|p| {
            assert!(p["error"].is_null(), "{p}");
            let results = p["results"].as_array().unwrap();
            let results = results.iter().map(|v| v.as_f64().unwrap()).collect();
            (p["minute"].as_f64().unwrap(), results)
        })
        .collect()
}

/// Scored and unscored runs learn the same weights, bit for bit; the points
/// fall on the schedule; the last is the final policy's evaluation (same
/// episodes, same seed) and differs from the first, the untrained policy's.
fn check(sim: World, minutes: f64, every: f64, episodes: u32, minutes_expected: &[f64]) {
    let scored = desk::run(&opts(sim, minutes, every, episodes)).unwrap();
    let plain = desk::run(&opts(sim, minutes, 0.0, episodes)).unwrap();
    assert_eq!(scored.weights_sha256, plain.weights_sha256);
    assert_eq!(scored.report.allocations_during_ticks, 0);
    assert!(plain.summary["alone"]["curve"]
        .as_array()
        .unwrap()
        .is_empty());
    let c = curve(&scored);
    let at: Vec<f64> = c.iter().map(|p| p.0).collect();
    assert_eq!(at, minutes_expected);
    for (_, results) in &c {
        assert_eq!(results.len(), episodes as usize);
    }
    let last = &c.last().unwrap().1;
    let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
    assert_eq!(bits(last), bits(&scored.final_returns));
    assert_ne!(
        bits(&c[0].1),
        bits(last),
        "the untrained policy scored alike"
    );
}

#[test]
fn cart_pole_scores_alone_every_half_minute_without_changing_what_it_learns() {
    check(World::CartPole, 2.0, 0.5, 4, &[0.0, 0.5, 1.0, 1.5, 2.0]);
}

#[test]
fn duckie_scores_alone_with_the_learning_offloaded_without_changing_what_it_learns() {
    // Duckie defers its mini-batch steps to a worker: the snapshot is the
    // learner as the next tick sees it.
    let every = 0.1;
    check(World::Duckie, 0.3, every, 3, &[0.0, 0.1, 0.2, 0.3]);
}
