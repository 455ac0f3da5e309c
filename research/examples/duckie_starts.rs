//! Where a Duckie policy fails alone, and whether the teacher would: teaches
//! seed SEED for MINUTES with the main job's settings through the real
//! runtime (`desk::run`, writing its final checkpoint), restores the learner
//! from that checkpoint, then drives the deployed policy alone (as the
//! curve alone and the final score do) from STARTS start poses per layout,
//! the scoring world's own starts first (its first three are the curve
//! alone's, its first six the final score's), and the teacher's lane
//! follower alone from each same pose. Prints every start the policy fails
//! (< 90 % of the track) with its layout, place on the loop, lateral and
//! heading offsets and lighting, and what the teacher drove from it.
//! `cargo run --release -p dcoach-research --example duckie_starts -- [SEED [MINUTES [STARTS [average=N]]]]`
//! (102, 10, 50; `average=N` overrides `--average-ticks`).
use dcoach_agent::checkpoint;
use dcoach_agent::desk::duckie::{features_for, learner_config, world_config, Features};
use dcoach_agent::desk::{self, DeskOptions, World};
use dcoach_agent::duckie as preset;
use dcoach_agent::encoder::LATENT;
use dcoach_agent::gray_observer::GrayObserver;
use dcoach_agent::runtime::Observer;
use dcoach_hw::{Actuator, Kinematics};
use dcoach_sims::duckie::{self, DuckieCamera, DuckieWorld, LaneFollower, LAYOUTS};
use std::cell::RefCell;

/// One start: its layout, pose and what each driver made of it.
struct Start {
    layout: usize,
    s: f64,
    lateral: f64,
    heading_error: f64,
    light: f32,
    policy: f64,
    teacher: f64,
}

/// Track fraction driven from the world's current start by `drive`.
fn drive_from(
    world: &RefCell<DuckieWorld>,
    mut drive: impl FnMut(&RefCell<DuckieWorld>) -> [f32; 2],
) -> f64 {
    let mut act = duckie::actuator(world, Kinematics::DUCKIETOWN_DEFAULT);
    loop {
        let a = drive(world);
        act.command(&a).ok();
        let last = world.borrow().last;
        if last.end.is_some() {
            return last.progress;
        }
    }
}

fn main() {
    // The learner is built on the stack before it is boxed: a large stack.
    std::thread::Builder::new()
        .stack_size(256 << 20)
        .spawn(probe)
        .expect("a thread")
        .join()
        .expect("the probe");
}

fn probe() {
    let arg = |k: usize| std::env::args().nth(k);
    let seed: u64 = arg(1).map_or(102, |s| s.parse().expect("SEED: a whole number"));
    let minutes: f64 = arg(2).map_or(10.0, |s| s.parse().expect("MINUTES: a number"));
    let starts: usize = arg(3).map_or(50, |s| s.parse().expect("STARTS: a whole number"));
    let dir = std::env::temp_dir().join(format!(
        "dcoach-duckie-starts-{seed}-{}",
        std::process::id()
    ));
    let mut opts = DeskOptions::default();
    opts.world.sim = World::Duckie;
    opts.world.eval_episodes = 6;
    opts.run.minutes = minutes;
    opts.run.seed = seed;
    opts.run.print_episodes = false;
    opts.session.opts.checkpoint_dir = Some(dir.clone());
    if let Some(n) = arg(4).and_then(|a| a.strip_prefix("average=").map(str::to_string)) {
        opts.learner.average_ticks = Some(n.parse().expect("average=N: a whole number"));
    }
    let r = desk::run(&opts).unwrap_or_else(|e| panic!("{e}"));
    println!(
        "seed {seed}, {minutes} minutes: final policy alone {:?} (mean {:.1} %)",
        r.summary["final_track_fraction"],
        100.0
            * r.summary["final_track_fraction_mean"]
                .as_f64()
                .unwrap_or(0.0)
    );
    let newest = dcoach_agent::session::list_checkpoints(&dir).expect("the checkpoint folder")[0]
        .1
        .clone();
    let bytes = std::fs::read(&newest).expect("the final checkpoint");
    let _ = std::fs::remove_dir_all(&dir);
    let mut learner = Box::new(preset::Learner::new(learner_config(&opts), seed));
    checkpoint::restore(&bytes, "duckie", &mut *learner).unwrap_or_else(|e| panic!("{e}"));
    let (features, _): (Features, String) = features_for(&opts).unwrap_or_else(|e| panic!("{e}"));

    // The scoring world, seeded as `desk::duckie::evaluate` seeds it.
    let cfg = world_config(&opts);
    let world = RefCell::new(DuckieWorld::new(cfg, seed ^ 0xE7A1_D0C4_0000_0000));
    let mut obs = GrayObserver::new(DuckieCamera::new(&world), features).expect("a gray camera");
    let follower = LaneFollower::default();
    let kin = Kinematics::DUCKIETOWN_DEFAULT;
    let mut s = [0.0f32; LATENT];
    let mut a = [0.0f32; preset::A];
    let mut all = Vec::new();
    for k in 0..starts * LAYOUTS.len() {
        world.borrow_mut().set_track(k % LAYOUTS.len());
        let (pose, st, lateral, heading_error, light) = {
            let w = world.borrow();
            let (_, _, h) = w.track().pose_at(w.s, w.d);
            let e = (w.pose.theta - h + std::f64::consts::PI).rem_euclid(std::f64::consts::TAU)
                - std::f64::consts::PI;
            (w.pose, w.s, w.d - duckie::track::RIGHT_LANE_D, e, w.light)
        };
        let policy = drive_from(&world, |_| {
            obs.observe(&mut s).expect("a frame");
            learner.act_deployed(&s, &mut a);
            a
        });
        world.borrow_mut().start_at(pose);
        let teacher = drive_from(&world, |w| {
            let w = w.borrow();
            follower.action(w.track(), &w.pose, w.s, &kin)
        });
        all.push(Start {
            layout: k % LAYOUTS.len(),
            s: st,
            lateral,
            heading_error,
            light,
            policy,
            teacher,
        });
    }
    println!("start  layout  s m     lateral m  heading rad  light  policy %  teacher %");
    for (k, x) in all.iter().enumerate() {
        if x.policy < 0.9 || k < 6 {
            println!(
                "{k:5}  {:6}  {:6.2}  {:+9.3}  {:+11.3}  {:5.2}  {:8.1}  {:9.1}{}",
                LAYOUTS[x.layout].0,
                x.s,
                x.lateral,
                x.heading_error,
                x.light,
                100.0 * x.policy,
                100.0 * x.teacher,
                if k < 6 { "  (scored)" } else { "" }
            );
        }
    }
    for (i, (name, _)) in LAYOUTS.iter().enumerate() {
        let of: Vec<&Start> = all.iter().filter(|x| x.layout == i).collect();
        let failed = of.iter().filter(|x| x.policy < 0.9).count();
        let teacher_failed = of.iter().filter(|x| x.teacher < 0.9).count();
        let mean = of.iter().map(|x| x.policy).sum::<f64>() / of.len().max(1) as f64;
        println!(
            "{name}: policy fails {failed} of {} starts (mean {:.1} %), teacher fails {teacher_failed}",
            of.len(),
            100.0 * mean
        );
    }
}
