//! Session log and checkpoints of desk runs: exact replay, resume, refusals.

use dcoach_agent::checkpoint;
use dcoach_agent::desk::{self, DeskOptions};
use dcoach_agent::replay::replay;
use dcoach_agent::session::{list_checkpoints, ResumeMode};
use dcoach_agent::session_log::SessionLog;
use std::path::{Path, PathBuf};

use dcoach_agent::preset::cartpole as c;

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("dcoach-test-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn opts(dir: &Path, minutes: f64, seed: u64) -> DeskOptions {
    let mut o = DeskOptions {
        world: dcoach_agent::desk::WorldOptions {
            eval_episodes: 0,
            ..Default::default()
        },
        run: dcoach_agent::desk::RunOptions {
            minutes,
            seed,
            print_episodes: false,
            ..Default::default()
        },
        ..DeskOptions::default()
    };
    o.session.opts.checkpoint_dir = Some(dir.join("ck"));
    o.session.opts.checkpoint_every_s = 30.0;
    o.session.opts.log_dir = Some(dir.join("log"));
    o
}

fn replay_cartpole(
    log: &SessionLog,
    from: Option<&[u8]>,
    check: Option<&[u8]>,
) -> dcoach_agent::replay::ReplayOutcome {
    replay::<{ c::S }, { c::H1 }, { c::H2 }, { c::A }, { c::K }, 0>(log, "cartpole", from, check)
        .unwrap()
}

#[test]
fn five_minute_cartpole_run_replays_bit_for_bit() {
    let d = tmp("replay5");
    let r = desk::run(&opts(&d, 5.0, 21)).unwrap();
    assert!(r.summary["corrections"].as_u64().unwrap() > 500);
    let ck = list_checkpoints(&d.join("ck")).unwrap();
    assert_eq!(ck.len(), 3, "keep 3 of the 11 written");
    let last = std::fs::read(&ck[0].1).unwrap();
    assert_eq!(checkpoint::inspect(&last).unwrap().meta.tick, 6750);
    let log = SessionLog::open(&d.join("log")).unwrap();
    let out = replay_cartpole(&log, None, Some(&last));
    assert_eq!(out.ticks, 6750);
    assert_eq!(out.action_mismatches, 0);
    assert_eq!(out.report_mismatches, 0);
    assert_eq!(out.weights_sha256, r.weights_sha256);
    assert_eq!(
        out.logged_sha256.as_deref(),
        Some(r.weights_sha256.as_str())
    );
    assert_eq!(out.checkpoint, Some((6750, true)));
    assert!(out.exact());
    // An interval checkpoint in the middle matches the replay at its tick.
    let mid = std::fs::read(&ck[2].1).unwrap();
    let at = checkpoint::inspect(&mid).unwrap().meta.tick;
    assert!(at > 0 && at < 6750);
    assert_eq!(
        replay_cartpole(&log, None, Some(&mid)).checkpoint,
        Some((at, true))
    );
    // A replay that starts from other weights is caught at the first tick.
    let mut bad = log.clone();
    if let Some(dcoach_agent::session_log::LogEntry::Start(v)) = bad.segments[0].entries.first_mut()
    {
        v["seed"] = serde_json::json!(22);
    }
    let out = replay_cartpole(&bad, None, Some(&last));
    assert!(!out.exact());
    assert_eq!(out.first_mismatch, Some(0));
    assert_eq!(out.checkpoint, Some((6750, false)));
    let _ = std::fs::remove_dir_all(&d);
}

#[test]
fn a_resumed_session_continues_the_count_and_replays_from_its_checkpoint() {
    let d = tmp("resume");
    let first = desk::run(&opts(&d, 2.0, 5)).unwrap();
    assert_eq!(first.summary["session"]["final_tick"], 2700);
    let second = desk::run(&opts(&d, 4.0, 5)).unwrap();
    let ss = &second.summary["session"];
    assert_eq!(ss["start"]["tick"], 2700);
    assert_eq!(ss["final_tick"], 5400);
    assert_eq!(second.summary["steps"], 2700);
    assert!(
        second.summary["corrections"].as_u64().unwrap()
            > first.summary["corrections"].as_u64().unwrap()
    );
    let log = SessionLog::open(&d.join("log")).unwrap();
    // The session copied the checkpoint it resumed from beside its log.
    let copy = log.resumed_from_copy().unwrap();
    assert!(copy.starts_with(d.join("log")), "{}", copy.display());
    let from = std::fs::read(&copy).unwrap();
    let last = std::fs::read(&list_checkpoints(&d.join("ck")).unwrap()[0].1).unwrap();
    let out = replay_cartpole(&log, Some(&from), Some(&last));
    assert!(out.exact(), "{out:?}");
    assert_eq!(out.weights_sha256, second.weights_sha256);
    // Without the checkpoint it resumed from, replay says what it needs.
    let err = replay::<{ c::S }, { c::H1 }, { c::H2 }, { c::A }, { c::K }, 0>(
        &log, "cartpole", None, None,
    )
    .unwrap_err();
    assert!(err.contains("--from"), "{err}");
    // A fresh session ignores the checkpoints but numbers its own after them.
    let mut o = opts(&d, 1.0, 5);
    o.session.resume = ResumeMode::Fresh;
    let third = desk::run(&o).unwrap();
    assert_eq!(third.summary["session"]["start"]["tick"], 0);
    let _ = std::fs::remove_dir_all(&d);
}

#[test]
fn an_offloaded_session_checkpoints_its_jobs_in_flight_resumes_and_replays_exactly() {
    let d = tmp("offload");
    // D 10: the periodic step of tick 2690 is still in flight at the end.
    let offload = |minutes| DeskOptions {
        learner: dcoach_agent::desk::LearnerOverrides {
            mode: Some(desk::LearnerMode::Offload),
            batch_delay: Some(10),
            ..Default::default()
        },
        ..opts(&d, minutes, 9)
    };
    let first = desk::run(&offload(2.0)).unwrap();
    assert_eq!(first.summary["config"]["learner"], "offload");
    assert_eq!(first.summary["config"]["batch_delay"], 10);
    assert_eq!(first.summary["allocations_during_ticks"], 0);
    // Every checkpoint holds the deferred steps; some are in flight at the end.
    let ck = list_checkpoints(&d.join("ck")).unwrap();
    let last = std::fs::read(&ck[0].1).unwrap();
    let info = checkpoint::inspect(&last).unwrap();
    assert_eq!((info.meta.tick, info.config.batch_delay), (2700, 10));
    let in_flight: Vec<usize> = ck
        .iter()
        .map(|(_, p)| {
            let b = std::fs::read(p).unwrap();
            checkpoint::inspect(&b).unwrap().deferred_jobs.unwrap()
        })
        .collect();
    assert!(in_flight.iter().all(|n| *n <= 11), "{in_flight:?}");
    assert!(
        info.deferred_jobs.is_some_and(|n| (1..=11).contains(&n)),
        "{info:?}"
    );
    let log = SessionLog::open(&d.join("log")).unwrap();
    let out = replay_cartpole(&log, None, Some(&last));
    assert!(out.exact(), "{out:?}");
    assert_eq!(out.weights_sha256, first.weights_sha256);
    assert_eq!(out.checkpoint, Some((2700, true)));
    // Resumed: the jobs in flight come back from the checkpoint, and the
    // second session replays from it to the bit.
    let second = desk::run(&offload(4.0)).unwrap();
    assert_eq!(second.summary["session"]["start"]["tick"], 2700);
    let log = SessionLog::open(&d.join("log")).unwrap();
    let from = std::fs::read(log.resumed_from_copy().unwrap()).unwrap();
    let last = std::fs::read(&list_checkpoints(&d.join("ck")).unwrap()[0].1).unwrap();
    let out = replay_cartpole(&log, Some(&from), Some(&last));
    assert!(out.exact(), "{out:?}");
    assert_eq!(out.weights_sha256, second.weights_sha256);
    // The same run inline learns other weights (the schedule differs).
    let inline = DeskOptions {
        learner: dcoach_agent::desk::LearnerOverrides {
            mode: Some(desk::LearnerMode::Inline),
            ..Default::default()
        },
        ..opts(&d.join("inline"), 2.0, 9)
    };
    assert_ne!(
        desk::run(&inline).unwrap().weights_sha256,
        first.weights_sha256
    );
    let _ = std::fs::remove_dir_all(&d);
}

#[test]
fn log_rotation_bounds_the_disk_and_keeps_every_segment_readable() {
    let d = tmp("rotate");
    let mut o = opts(&d, 10.0, 2);
    o.session.opts.log_segment_bytes = 128 << 10;
    o.session.opts.log_keep_segments = 3;
    desk::run(&o).unwrap();
    let segs = dcoach_agent::session_log::list_segments(&d.join("log")).unwrap();
    assert_eq!(segs.len(), 3);
    let total: u64 = segs
        .iter()
        .map(|s| std::fs::metadata(&s.2).unwrap().len())
        .sum();
    assert!(total <= 3 * (128 << 10), "{total} bytes");
    let log = SessionLog::open(&segs[0].2).unwrap();
    assert_eq!(log.segments.len(), 3);
    assert!(log.segments.iter().all(|s| s.stopped_early.is_none()));
    // Each segment describes itself; the rotated-away start is reported.
    assert!(log.start().is_some());
    let err = replay::<{ c::S }, { c::H1 }, { c::H2 }, { c::A }, { c::K }, 0>(
        &log, "cartpole", None, None,
    )
    .unwrap_err();
    assert!(err.contains("rotated away"), "{err}");
    let _ = std::fs::remove_dir_all(&d);
}

#[test]
fn car_racing_run_from_pixels_replays_bit_for_bit() {
    use dcoach_agent::encoder::EncoderWeights;
    use dcoach_agent::preset::car_racing as r;
    let d = tmp("car");
    // A fixed pseudo-random encoder (the replay does not depend on its quality).
    let mut w: EncoderWeights = bytemuck::Zeroable::zeroed();
    for (i, p) in w.params_mut().iter_mut().enumerate() {
        *p = ((i * 7919 % 1000) as f32 / 1000.0 - 0.45) * 0.3;
    }
    let shape = EncoderWeights::shape();
    let mut buf = vec![0u8; shape.file_len(EncoderWeights::PARAMS)];
    let n = dcoach_agent::model::write_model(&shape, w.params(), &mut buf).unwrap();
    let enc = d.join("enc.dcm");
    std::fs::write(&enc, &buf[..n]).unwrap();
    let mut o = opts(&d, 1.0, 3);
    o.world.sim = desk::World::CarRacing;
    o.world.encoder = Some(enc);
    o.session.opts.checkpoint_every_s = 20.0;
    let res = desk::run(&o).unwrap();
    assert!(res.summary["corrections"].as_u64().unwrap() > 100);
    let ck = list_checkpoints(&d.join("ck")).unwrap();
    let last = std::fs::read(&ck[0].1).unwrap();
    let info = checkpoint::inspect(&last).unwrap();
    assert_eq!(info.meta.tick, 1230);
    assert_eq!(
        info.buffer_len,
        res.summary["corrections"].as_u64().unwrap().min(1000) as usize
    );
    let log = SessionLog::open(&d.join("log")).unwrap();
    let out = replay::<{ r::S }, { r::H1 }, { r::H2 }, { r::A }, { r::K }, { r::EXTRA_HEADS }>(
        &log,
        "car-racing",
        None,
        Some(&last),
    )
    .unwrap();
    assert_eq!(out.ticks, 1230);
    assert!(out.exact(), "{out:?}");
    assert_eq!(out.weights_sha256, res.weights_sha256);
    assert_eq!(out.checkpoint, Some((1230, true)));
    let snap = &res.summary["session"]["snapshot_us"];
    println!(
        "car-racing checkpoint: {} bytes, snapshot on the control thread max {} us, mean {} us",
        info.file_len, snap["max"], snap["mean"]
    );
    let _ = std::fs::remove_dir_all(&d);
}
