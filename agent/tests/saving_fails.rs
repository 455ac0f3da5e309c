//! When checkpoints cannot be written (the folder is gone mid-run, as a
//! pulled USB stick or a full disk leaves it), a session that holds when
//! unsaved stops the motors and learns nothing until a write works again,
//! retries on its own, and says what the newest file holds.

use dcoach_agent::desk::DeskClock;
use dcoach_agent::mapping::FeedbackMapping;
use dcoach_agent::preset::cartpole as c;
use dcoach_agent::runtime::{EpisodeRecord, Hal, RunConfig, StateObserver, TickRecord, TickSink};
use dcoach_agent::session::{self, DeskSession, ResumeMode, SessionOptions, SessionStats};
use dcoach_sims::cartpole::{
    CartPole, CartPoleActuator, CartPoleMonitor, CartPoleParams, CartPoleSensor, CartPoleTeacher,
};
use dcoach_sims::FeedbackSettings;
use std::cell::RefCell;
use std::path::{Path, PathBuf};

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("dcoach-unsaved-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// One tick as the sink saw it.
#[derive(Clone, Copy)]
struct Seen {
    t: u64,
    held: bool,
    moved: bool,
    learned: bool,
}

/// Takes the checkpoint folder away at tick `away` and puts it back at
/// `back` (if any); slows ticks a little so the I/O thread keeps up.
struct Mover<'p> {
    dir: &'p Path,
    away: u64,
    back: Option<u64>,
    seen: Vec<Seen>,
}

impl TickSink for Mover<'_> {
    fn record(&mut self, rec: &TickRecord<'_>) {
        let aside = self.dir.with_extension("aside");
        if rec.t == self.away {
            // Once the due checkpoints are on disk (not in the middle of one).
            let t0 = std::time::Instant::now();
            while !written(self.dir, 2) {
                assert!(t0.elapsed().as_secs() < 10, "checkpoints not written");
                std::thread::sleep(std::time::Duration::from_millis(1));
            }
            std::fs::rename(self.dir, &aside).unwrap();
        }
        if Some(rec.t) == self.back {
            std::fs::rename(&aside, self.dir).unwrap();
        }
        self.seen.push(Seen {
            t: rec.t,
            held: rec.estopped,
            moved: rec.action.iter().any(|a| *a != 0.0),
            learned: rec.learn.corrected,
        });
        std::thread::sleep(std::time::Duration::from_micros(300));
    }
    fn episode(&mut self, _: &EpisodeRecord) {}
}

/// `n` checkpoints in `dir` and no write under way.
fn written(dir: &Path, n: usize) -> bool {
    let names: Vec<String> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    names.iter().filter(|n| n.ends_with(".dck")).count() == n
        && !names.iter().any(|n| n.contains(".tmp"))
}

const TICKS: u64 = 1500;

fn run(name: &str, away: u64, back: Option<u64>) -> (Vec<Seen>, SessionStats, PathBuf) {
    let d = tmp(name);
    let ck = d.join("ck");
    let sess = DeskSession {
        opts: SessionOptions {
            checkpoint_dir: Some(ck.clone()),
            checkpoint_every_s: 2.0,
            retry_every_s: 1.0,
            hold_when_unsaved: true,
            wait_when_full: true,
            ..SessionOptions::default()
        },
        resume: ResumeMode::Fresh,
        stop: None,
    };
    let mut learner = Box::new(c::Learner::new(c::config(), 5));
    let start = session::prepare(&sess, "cartpole", &mut learner, 5).unwrap();
    let params = CartPoleParams::default();
    let world = RefCell::new(CartPole::new(params, 5));
    let mut hal = Hal {
        observer: StateObserver(CartPoleSensor(&world)),
        actuator: CartPoleActuator(&world),
        input: CartPoleTeacher::new(&world, FeedbackSettings::CART_POLE, 5),
        monitor: CartPoleMonitor(&world),
        clock: DeskClock::new(false),
    };
    let cfg = RunConfig {
        rate_hz: 22.5,
        max_ticks: Some(TICKS),
        mapping: FeedbackMapping::decoupled(c::A),
        learning: true,
        episode_capacity: 2000,
    };
    let mut mover = Mover {
        dir: &ck,
        away,
        back,
        seen: Vec::new(),
    };
    let (report, stats) = session::run_session(
        &mut learner,
        &mut hal,
        &cfg,
        &sess,
        "cartpole",
        serde_json::json!({}),
        &start,
        &mut mover,
        &mut (),
    )
    .unwrap();
    assert_eq!(report.ticks, TICKS);
    (mover.seen, stats, ck)
}

fn held_ticks(seen: &[Seen]) -> Vec<u64> {
    seen.iter().filter(|s| s.held).map(|s| s.t).collect()
}

#[test]
fn motors_are_held_while_checkpoints_fail_and_teaching_resumes_once_a_write_works() {
    let (seen, st, ck) = run("back", 100, Some(900));
    let held = held_ticks(&seen);
    assert!(!held.is_empty(), "never held");
    // Held only after the folder went (the first due checkpoint after tick
    // 100 fails) and no longer than a retry (22.5 ticks) after it is back.
    assert!(held[0] > 100 && held[0] <= 100 + 45 + 20, "{}", held[0]);
    assert!(*held.last().unwrap() < 900 + 23 + 20, "{held:?}");
    // While held: the motors stopped and nothing learned, whatever the teacher did.
    for s in seen.iter().filter(|s| s.held) {
        assert!(
            !s.moved && !s.learned,
            "tick {} moved or learned while held",
            s.t
        );
    }
    assert!(seen.iter().filter(|s| !s.held).any(|s| s.learned));
    assert!(st.checkpoint_failures >= 2, "{}", st.checkpoint_failures);
    assert!(!st.final_checkpoint_failed);
    assert_eq!(st.last_checkpoint_tick, Some(TICKS));
    // The newest file holds the final tick; no temporary file is left.
    let files = session::list_checkpoints(&ck).unwrap();
    let b = std::fs::read(&files[0].1).unwrap();
    assert_eq!(
        dcoach_agent::checkpoint::inspect(&b).unwrap().meta.tick,
        TICKS
    );
    for e in std::fs::read_dir(&ck).unwrap() {
        let n = e.unwrap().file_name();
        assert!(!n.to_string_lossy().contains(".tmp"), "{n:?} left");
    }
}

#[test]
fn a_folder_that_never_comes_back_holds_to_the_end_and_says_what_is_kept() {
    let (seen, st, _) = run("gone", 100, None);
    let held = held_ticks(&seen);
    let from = held[0];
    assert!(from > 100 && from <= 100 + 45 + 20, "{from}");
    // Held every tick from the first failure to the end.
    assert_eq!(held.len() as u64, TICKS - from, "{held:?}");
    assert!(st.final_checkpoint_failed);
    assert!(st.checkpoint_failures >= 2);
    // The newest written checkpoint is the last one before the folder went
    // (every 2 s of run time: ticks 46, 92).
    assert_eq!(st.last_checkpoint_tick, Some(92));
    assert!(st
        .last_checkpoint_error
        .as_deref()
        .is_some_and(|e| e.contains("No such file or directory")));
}
