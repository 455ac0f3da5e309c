//! The control thread's [`TickSink`] for `dcoach teach`: fills the window's
//! snapshot, counts corrections per minute, measures tick intervals, queues
//! episode lines and checkpoint requests — all without allocating.

use super::triple::Writer;
use super::view::Snapshot;
use dcoach_agent::clock::RealClock;
use dcoach_agent::runtime::{EpisodeRecord, TickRecord, TickSink, WorkStats};
use dcoach_hw::ControlEvents;

/// Copies the world's picture into a snapshot (on the control thread, no allocation).
pub trait Capture {
    /// Fills `snap.world` / `snap.pixels` from the world as it is now.
    fn capture(&self, snap: &mut Snapshot);
}

/// The policy's parameters at a checkpoint request.
#[derive(Debug, Clone)]
pub struct PolicySnap {
    /// Request number from 1 (0: none yet).
    pub seq: u32,
    /// Tick of the request.
    pub tick: u64,
    /// Parameters, sized once at start.
    pub params: Vec<f32>,
}

/// The sink (see the module documentation).
pub struct TeachSink<'q, W> {
    capture: W,
    frames: Writer<Snapshot>,
    policy: Writer<PolicySnap>,
    episodes: heapless::spsc::Producer<'q, EpisodeRecord>,
    /// Episode lines that did not fit the queue.
    pub episodes_dropped: u64,
    rate_hz: f64,
    learning: bool,
    bins: [u32; 60],
    second: u64,
    episode: u32,
    ret: f64,
    steps: u32,
    corrections: u64,
    saves: u32,
    last_wake: u64,
    health: Option<std::sync::Arc<dcoach_agent::session::SaveHealth>>,
    /// Intervals between consecutive ticks' records, nanoseconds.
    pub tick_interval: WorkStats,
}

impl<'q, W: Capture> TeachSink<'q, W> {
    /// A sink at `rate_hz` ticks per second, learning on or off at start.
    pub fn new(
        capture: W,
        frames: Writer<Snapshot>,
        policy: Writer<PolicySnap>,
        episodes: heapless::spsc::Producer<'q, EpisodeRecord>,
        rate_hz: f64,
        learning: bool,
    ) -> Self {
        TeachSink {
            capture,
            frames,
            policy,
            episodes,
            episodes_dropped: 0,
            rate_hz,
            learning,
            bins: [0; 60],
            second: 0,
            episode: 0,
            ret: 0.0,
            steps: 0,
            corrections: 0,
            saves: 0,
            last_wake: 0,
            health: None,
            tick_interval: WorkStats::default(),
        }
    }

    /// Shows whether the session's checkpoints are being written.
    pub fn with_health(mut self, h: std::sync::Arc<dcoach_agent::session::SaveHealth>) -> Self {
        self.health = Some(h);
        self
    }

    /// Ticks that carried a correction.
    pub fn corrections(&self) -> u64 {
        self.corrections
    }

    /// Checkpoints requested.
    pub fn saves(&self) -> u32 {
        self.saves
    }
}

impl<W: Capture> TickSink for TeachSink<'_, W> {
    fn record(&mut self, rec: &TickRecord<'_>) {
        let now = RealClock::monotonic().nanos();
        if self.last_wake != 0 {
            self.tick_interval.add(now - self.last_wake);
        }
        self.last_wake = now;
        if rec.events.contains(ControlEvents::TOGGLE_PAUSE) {
            self.learning = !self.learning;
        }
        // Corrections in the last 60 s of ticks, one bin per second.
        let sec = (rec.t as f64 / self.rate_hz) as u64;
        if sec != self.second {
            let gap = (sec - self.second).min(60);
            for k in 1..=gap {
                self.bins[((self.second + k) % 60) as usize] = 0;
            }
            self.second = sec;
        }
        let corrected = rec.h.iter().any(|v| *v != 0.0);
        if corrected {
            self.bins[(sec % 60) as usize] += 1;
            self.corrections += 1;
        }
        // A tick held still before an episode belongs to none.
        if !rec.estopped {
            self.ret += rec.reward;
            self.steps += 1;
        }
        if rec.events.contains(ControlEvents::SAVE_CHECKPOINT) {
            self.saves += 1;
            let p = self.policy.slot();
            p.seq = self.saves;
            p.tick = rec.t;
            let n = p.params.len().min(rec.policy.len());
            p.params[..n].copy_from_slice(&rec.policy[..n]);
            self.policy.publish();
        }
        let s = self.frames.slot();
        s.tick = rec.t;
        s.wake_ns = now;
        s.episode = self.episode;
        s.ret = self.ret;
        s.steps = self.steps;
        s.action = [0.0; 8];
        s.h = [0.0; 8];
        for (o, v) in s.action.iter_mut().zip(rec.action) {
            *o = *v;
        }
        for (o, v) in s.h.iter_mut().zip(rec.h) {
            *o = *v;
        }
        s.held = rec.held;
        s.learning = self.learning;
        s.waiting = rec.estopped;
        s.corrections_minute = self.bins.iter().sum();
        s.corrections_total = self.corrections;
        s.saves = self.saves;
        if let Some(h) = &self.health {
            s.not_saving = h.failing();
            s.saved_tick = h.saved_tick();
        }
        self.capture.capture(s);
        self.frames.publish();
        if rec.end.is_some() {
            self.episode += 1;
            self.ret = 0.0;
            self.steps = 0;
        }
    }

    fn episode(&mut self, ep: &EpisodeRecord) {
        if self.episodes.enqueue(*ep).is_err() {
            self.episodes_dropped += 1;
        }
    }
}
