//! Car Racing from pixels, end to end through the runtime: camera → the
//! shipped frozen encoder (models/encoder-car-racing.dcm) → the 256-300-300-3
//! head (512-300-300-3 with the view's motion, as `--settings refined`), taught by the simulated path-follower teacher on fixed seeds; and no
//! allocation during ticks with the encoder in the loop.

use dcoach_agent::alloc_count::CountingAllocator;
use dcoach_agent::desk::car_racing::{mean_std, score_tracks_with, EVAL_SEED_BASE};
use dcoach_agent::desk::{self, DeskOptions, World};
use dcoach_agent::model::Deployment;
use dcoach_agent::preset::car_racing;
use dcoach_agent::rgb96_observer::load_encoder;
use dcoach_sims::car_racing::teacher::PursuitParams;
use dcoach_sims::FeedbackSettings;
use std::path::PathBuf;

#[global_allocator]
static ALLOC: CountingAllocator = CountingAllocator;

fn encoder_path() -> PathBuf {
    PathBuf::from(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../models/encoder-car-racing.dcm"
    ))
}

/// Taught mean must beat the untrained mean by this much (Gym score; it
/// does by 974).
const MARGIN: f64 = 850.0;
/// A track scoring above this counts as driven well.
const GOOD_TRACK: f64 = 800.0;
/// Tracks of the eight that must score above [`GOOD_TRACK`] (all do, the
/// lowest by 108).
const GOOD_TRACKS: usize = 8;

fn opts(seed: u64, minutes: f64, eval: u32) -> DeskOptions {
    DeskOptions {
        world: dcoach_agent::desk::WorldOptions {
            sim: World::CarRacing,
            encoder: Some(encoder_path()),
            eval_episodes: eval,
            eval_threads: 2,
            ..Default::default()
        },
        run: dcoach_agent::desk::RunOptions {
            minutes,
            seed,
            print_episodes: false,
            ..Default::default()
        },
        ..DeskOptions::default()
    }
}

/// Teaching from pixels for a few simulated minutes with the refined settings
/// (`--settings refined`, mirror twins and the symmetric deployment
/// included) drives far better than an untrained head on tracks never
/// taught on.
#[test]
fn a_few_minutes_of_teaching_from_pixels_beat_an_untrained_policy() {
    // The twins join the immediate step only after 6 minutes
    // (`twin_immediate_after`); at 6 minutes taught 651.8 (four tracks
    // below 650), so the test teaches 10.
    const MINUTES: f64 = 10.0;
    const EVAL: u32 = 4;
    let weights = load_encoder(&encoder_path()).unwrap();
    let mut untrained = Vec::new();
    let mut taught = Vec::new();
    for seed in [1u64, 2] {
        // The untrained head of the same seed, same tracks.
        let fresh = std::thread::Builder::new()
            .stack_size(dcoach_agent::learner::LEARNER_STACK)
            .spawn(move || {
                // (A head of the refined settings' inputs: latent and motion.)
                let l = Box::new(car_racing::MotionLearner::new(car_racing::refined(), seed));
                let heads = [&l.policy];
                score_tracks_with(&weights, &heads, &seeds_of(EVAL), 2, Deployment::Alone)
            })
            .unwrap()
            .join()
            .unwrap();
        untrained.extend(fresh.iter().map(|s| s.score));
        let mut o = opts(seed, MINUTES, EVAL);
        o.world.refined = true;
        let r = desk::run(&o).unwrap();
        assert!(
            r.summary["corrections"].as_u64().unwrap() > 1000,
            "the teacher must speak"
        );
        assert_eq!(
            r.summary["config"]["buffer_capacity"],
            car_racing::REFINED_K
        );
        assert_eq!(
            r.summary["config"]["dead_zone"],
            serde_json::json!(FeedbackSettings::CAR_RACING_REFINED.dead_zone[..3])
        );
        assert_eq!(
            r.summary["config"]["teacher_lateral_accel"],
            PursuitParams::refined().a_lat
        );
        assert_eq!(
            r.summary["config"]["teacher_gas_gain"],
            PursuitParams::refined().gas_gain
        );
        assert_eq!(
            r.summary["config"]["teacher_horizon_max"],
            PursuitParams::refined().horizon_max
        );
        assert_eq!(r.summary["config"]["mirror"], true);
        assert_eq!(
            r.summary["config"]["motion_frames"],
            dcoach_agent::motion::MOTION_FRAMES
        );
        assert_eq!(
            r.summary["config"]["twin_immediate_after"],
            car_racing::REFINED_TWIN_IMMEDIATE_AFTER
        );
        assert_eq!(r.summary["config"]["heads"], car_racing::REFINED_HEADS);
        assert_eq!(
            r.summary["config"]["turn_episodes"],
            car_racing::REFINED_TURN_EPISODES
        );
        assert_eq!(
            r.summary["config"]["label_low_slack"],
            serde_json::json!([0.0, 0.0, 0.0]),
            "labels clipped to the bounds, as the paper's"
        );
        taught.extend(r.final_returns.iter().copied());
    }
    let (mu, _) = mean_std(&untrained);
    let (mt, _) = mean_std(&taught);
    println!("untrained {mu:.1} {untrained:?}\ntaught {mt:.1} {taught:?}");
    // Measured (seeds 1, 2; 10 minutes; 4 tracks each): untrained -88.6,
    // taught 911.7 (the mean of the two averaged heads made symmetric, as
    // the refined settings deploy it, the heads seeing the view's motion and
    // taking turns at driving: 913.0 / 910.4 per seed, every track above
    // 909; without the motion 911.2 / 911.8; 912.2 / 912.2 with the first
    // head always driving; 912.4 / 912.7 with one head).
    // Deterministic, so the margins guard regressions.
    assert!(mt > mu + MARGIN, "taught {mt:.1} vs untrained {mu:.1}");
    assert!(
        taught.iter().filter(|s| **s > GOOD_TRACK).count() >= GOOD_TRACKS,
        "taught {taught:?}"
    );
}

fn seeds_of(n: u32) -> Vec<u64> {
    (0..n as u64).map(|k| EVAL_SEED_BASE + k).collect()
}

/// Both settings: the paper's (SGD) and the refined ones (Adam and the
/// weight average, updated on every tick), and the refined ones teaching on
/// the hardest of three tracks (the choice made at each episode reset,
/// inside a tick).
#[test]
fn a_pixel_learning_run_allocates_nothing_during_ticks() {
    for (refined, tracks) in [(false, None), (true, None), (true, Some(3u32))] {
        let mut o = opts(7, 1.0, 0);
        o.world.refined = refined;
        o.world.teaching_tracks = tracks;
        let r = desk::run(&o).unwrap();
        assert!(
            r.report.allocation_counting,
            "the counting allocator must be installed"
        );
        assert!(r.report.ticks >= 1200);
        assert!(
            r.report.episodes.len() >= 2,
            "an episode reset must happen inside the ticks"
        );
        assert!(
            r.summary["updates"]["batch"].as_u64().unwrap() > 500,
            "the run must learn, not idle"
        );
        assert_eq!(
            r.summary["config"]["average_ticks"],
            if refined {
                car_racing::REFINED_AVERAGE_TICKS
            } else {
                0
            }
        );
        assert_eq!(
            r.summary["config"]["teaching_tracks"],
            tracks.unwrap_or(1),
            "a random track per episode unless asked"
        );
        // The refined heads see the view's motion (a history of latents,
        // kept in fixed buffers, for the view and its mirror).
        assert_eq!(
            r.summary["config"]["motion_frames"],
            if refined {
                dcoach_agent::motion::MOTION_FRAMES
            } else {
                0
            }
        );
        assert_eq!(
            r.report.allocations_during_ticks, 0,
            "refined {refined}, teaching tracks {tracks:?}"
        );
        assert_eq!(
            r.report.frees_during_ticks, 0,
            "refined {refined}, teaching tracks {tracks:?}"
        );
    }
}

/// The refined settings teach each correction's mirror too, to both heads,
/// which take turns driving; the session log carries the twins, so the run
/// replays bit for bit (every action, every head's weights), the saved policy holds both heads and records its
/// symmetric deployment, and without the mirror the weights differ and the
/// policy is saved to be driven alone.
#[test]
fn a_mirrored_run_logs_its_twins_and_replays_exactly() {
    use dcoach_agent::model::Deployment;
    use dcoach_agent::session_log::{flags, LogEntry, SessionLog};
    let dir = std::env::temp_dir().join(format!("dcoach-mirror-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    // A minute: the first track ends within it (1000 steps, 49 s), so the
    // second head drives the rest.
    let mut o = opts(5, 1.0, 0);
    o.world.refined = true;
    o.session.opts.log_dir = Some(dir.join("log"));
    o.run.save = Some(dir.join("policy.dcm"));
    // The twins join the immediate step half-way through, so the replay
    // goes through the switch too.
    o.learner.twin_immediate_after = Some(150);
    let r = desk::run(&o).unwrap();
    assert_eq!(
        r.summary["config"]["turn_episodes"],
        car_racing::REFINED_TURN_EPISODES
    );
    assert_eq!(r.summary["config"]["mirror"], true);
    assert_eq!(
        r.summary["config"]["motion_frames"],
        dcoach_agent::motion::MOTION_FRAMES
    );
    assert_eq!(r.summary["config"]["twin_immediate_after"], 150);
    assert_eq!(r.summary["deployed_symmetric"], true);
    let saved_as = |p: &std::path::Path| {
        let p = p.to_path_buf();
        std::thread::Builder::new()
            .stack_size(dcoach_agent::learner::LEARNER_STACK)
            .spawn(move || {
                use dcoach_agent::desk::car_racing::{load_policy_as, policy_input};
                assert_eq!(policy_input(&p).unwrap(), car_racing::MOTION_S);
                let (_, heads, deployment) =
                    load_policy_as::<{ car_racing::MOTION_S }>(&p).unwrap();
                (deployment, heads.len())
            })
            .unwrap()
            .join()
            .unwrap()
    };
    let heads = car_racing::REFINED_HEADS as usize;
    assert_eq!(r.summary["config"]["heads"], heads);
    assert_eq!(
        saved_as(&dir.join("policy.dcm")),
        (Deployment::Symmetric, heads),
        "the mean of {heads} heads, made symmetric"
    );
    let log = SessionLog::open(&dir.join("log")).unwrap();
    let (mut corrected, mut twins, mut ended, mut after_end) = (0, 0, 0, 0);
    for e in log.entries() {
        if let LogEntry::Tick(t) = e {
            // Ticks of the second track: the second head drives them.
            after_end += (ended > 0) as u32;
            ended += t.end.is_some() as u32;
            corrected += (t.flags & flags::CORRECTED != 0) as u32;
            if let Some((ts, m)) = &t.twin {
                twins += 1;
                assert_eq!(
                    (ts.len(), m.as_slice()),
                    (car_racing::MOTION_S, &[-1.0f32, 1.0, 1.0][..])
                );
                assert_ne!(ts, &t.state, "the twin is the mirrored view");
            }
        }
    }
    assert!(corrected > 60, "{corrected}");
    assert_eq!(twins, corrected, "every correction has its twin");
    assert!(after_end > 100, "the second head drove {after_end} ticks");
    use car_racing as c;
    let out = dcoach_agent::replay::replay::<
        { c::MOTION_S },
        { c::H1 },
        { c::H2 },
        { c::A },
        { c::K },
        { c::EXTRA_HEADS },
    >(&log, "car-racing", None, None)
    .unwrap();
    assert!(out.exact(), "{out:?}");
    assert_eq!(out.weights_sha256, r.weights_sha256);
    o.learner.mirror = Some(false);
    o.session.opts.log_dir = None;
    o.run.save = Some(dir.join("plain.dcm"));
    let plain = desk::run(&o).unwrap();
    assert_eq!(plain.summary["config"]["mirror"], false);
    assert_eq!(saved_as(&dir.join("plain.dcm")), (Deployment::Alone, heads));
    assert_ne!(plain.weights_sha256, r.weights_sha256);
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn same_seed_same_weights_from_pixels() {
    let a = desk::run(&opts(3, 0.3, 0)).unwrap();
    let b = desk::run(&opts(3, 0.3, 0)).unwrap();
    assert_eq!(a.weights_sha256, b.weights_sha256);
    assert!(a.summary["corrections"].as_u64().unwrap() > 100);
}

#[test]
fn a_missing_or_damaged_encoder_is_refused_with_a_clear_error() {
    let mut o = opts(1, 0.1, 0);
    o.world.encoder = None;
    let e = desk::run(&o).unwrap_err();
    assert!(e.contains("--encoder"), "{e}");
    let dir = std::env::temp_dir().join(format!("dcoach-enc-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let p = dir.join("bad.dcm");
    let mut bytes = std::fs::read(encoder_path()).unwrap();
    let mid = bytes.len() / 2;
    bytes[mid] ^= 0x40;
    std::fs::write(&p, &bytes).unwrap();
    o.world.encoder = Some(p);
    let e = desk::run(&o).unwrap_err();
    assert!(e.contains("damaged"), "{e}");
    std::fs::remove_dir_all(&dir).unwrap();
}
