//! Where a Duckie policy fails alone, and whether the teacher would: teaches
//! seed SEED for MINUTES with the main job's settings through the real
//! runtime (`desk::run`), whose final score drives the deployed policy alone
//! from STARTS start poses per layout of the scoring world (its first three
//! are the curve alone's, its first six the default final score's); then
//! drives the teacher's lane follower alone from each same pose. Prints every
//! start the policy fails (< 90 % of the track) with its layout, place on the
//! loop, lateral and heading offsets and lighting, and what the teacher drove
//! from it.
//! `cargo run --release -p dcoach-research --example duckie_starts -- [SEED [MINUTES [STARTS [average=N]]]]`
//! (102, 10, 50; `average=N` overrides `--average-ticks`).
use dcoach_agent::desk::duckie::{scoring_world, world_config};
use dcoach_agent::desk::{self, DeskOptions, World};
use dcoach_hw::{Actuator, Kinematics};
use dcoach_sims::duckie::{self, LaneFollower, LAYOUTS};
use std::cell::RefCell;

fn main() {
    let arg = |k: usize| std::env::args().nth(k);
    let seed: u64 = arg(1).map_or(102, |s| s.parse().expect("SEED: a whole number"));
    let minutes: f64 = arg(2).map_or(10.0, |s| s.parse().expect("MINUTES: a number"));
    let starts: usize = arg(3).map_or(50, |s| s.parse().expect("STARTS: a whole number"));
    let mut opts = DeskOptions::default();
    opts.world.sim = World::Duckie;
    opts.world.eval_episodes = (starts * LAYOUTS.len()) as u32;
    opts.run.minutes = minutes;
    opts.run.seed = seed;
    opts.run.print_episodes = false;
    if let Some(n) = arg(4).and_then(|a| a.strip_prefix("average=").map(str::to_string)) {
        opts.learner.average_ticks = Some(n.parse().expect("average=N: a whole number"));
    }
    let r = desk::run(&opts).unwrap_or_else(|e| panic!("{e}"));
    let policy: Vec<f64> = r.summary["final_track_fraction"]
        .as_array()
        .expect("the final score per episode")
        .iter()
        .map(|v| v.as_f64().unwrap_or(0.0))
        .collect();
    println!(
        "seed {seed}, {minutes} minutes: final policy alone over {} episodes, mean {:.1} %",
        policy.len(),
        100.0 * policy.iter().sum::<f64>() / policy.len().max(1) as f64
    );

    // The same starts again, driven by the teacher.
    let world = RefCell::new(scoring_world(world_config(&opts), seed));
    let follower = LaneFollower::default();
    let kin = Kinematics::DUCKIETOWN_DEFAULT;
    let mut act = duckie::actuator(&world, kin);
    println!("start  layout  s m     lateral m  heading rad  light  policy %  teacher %");
    let mut fails = [(0usize, 0usize, 0.0f64); LAYOUTS.len()];
    for (k, &alone) in policy.iter().enumerate() {
        world.borrow_mut().set_track(k % LAYOUTS.len());
        let (s, lateral, heading_error, light) = {
            let w = world.borrow();
            let (_, _, h) = w.track().pose_at(w.s, w.d);
            let e = (w.pose.theta - h + std::f64::consts::PI).rem_euclid(std::f64::consts::TAU)
                - std::f64::consts::PI;
            (w.s, w.d - duckie::track::RIGHT_LANE_D, e, w.light)
        };
        let teacher = loop {
            let a = {
                let w = world.borrow();
                follower.action(w.track(), &w.pose, w.s, &kin)
            };
            act.command(&a).ok();
            let last = world.borrow().last;
            if last.end.is_some() {
                break last.progress;
            }
        };
        let f = &mut fails[k % LAYOUTS.len()];
        f.0 += usize::from(alone < 0.9);
        f.1 += usize::from(teacher < 0.9);
        f.2 += alone;
        if alone < 0.9 || k < 6 {
            println!(
                "{k:5}  {:6}  {s:6.2}  {lateral:+9.3}  {heading_error:+11.3}  {light:5.2}  {:8.1}  {:9.1}{}",
                LAYOUTS[k % LAYOUTS.len()].0,
                100.0 * alone,
                100.0 * teacher,
                if k < 6 { "  (scored)" } else { "" }
            );
        }
    }
    for (i, (name, _)) in LAYOUTS.iter().enumerate() {
        let n = policy.len() / LAYOUTS.len() + usize::from(i < policy.len() % LAYOUTS.len());
        let (failed, teacher_failed, sum) = fails[i];
        println!(
            "{name}: policy fails {failed} of {n} starts (mean {:.1} %), teacher fails {teacher_failed}",
            100.0 * sum / n.max(1) as f64
        );
    }
}
