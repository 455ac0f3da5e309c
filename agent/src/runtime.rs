//! The control-tick runtime: sense, act, listen, learn, record, account.
//!
//! One tick, in this order (docs/architecture.md):
//! 1. sense: the [`Observer`] fills the state (or latent) vector;
//! 2. act: the policy computes `a`, the [`Actuator`] executes it;
//! 3. listen: the [`CorrectionInput`] reports the teacher's signals, the
//!    [`FeedbackMapping`] turns them into `h`;
//! 4. learn: Algorithm 1 with `(s, a, h)`;
//! 5. outcome: the [`EpisodeMonitor`]'s reward and episode end;
//! 6. record: a [`TickRecord`] goes to the [`TickSink`] (which must not block);
//! 7. episode end: the monitor resets (and waits for START), the
//!    [`LearnerHook`] runs (checkpoints);
//! 8. account: work time, deadline.
//!
//! Sense and act come first so a slow learning step never delays the
//! actuator. Nothing here allocates during a tick: every buffer is sized
//! before the first tick, which [`crate::alloc_count`] checks.

use crate::alloc_count;
use crate::learner::{LearnReport, Learner};
use crate::mapping::{FeedbackMapping, MAX_DIMS};
use crate::offload::Offload;
use dcoach_hw::{
    Actuator, Clock, ControlEvents, CorrectionInput, EpisodeEnd, EpisodeMonitor, Error, ErrorKind,
    Instant, Stamp, StateSensor, StepOutcome, TeacherSignals,
};

use std::sync::atomic::{AtomicBool, Ordering};

/// Fills the learner's input vector each tick (a state sensor, or a camera
/// followed by preprocessing and the frozen encoder).
pub trait Observer<const S: usize> {
    /// Writes the observation into `out`; an error stops the motors for the tick.
    fn observe(&mut self, out: &mut [f32; S]) -> Result<Stamp, ErrorKind>;

    /// The mirror twin of the last observation (e.g. the left–right mirrored
    /// view), asked for on ticks with a correction: writes it into `out` and
    /// returns the label's sign per action dimension (±1), or `None` when
    /// this observer has no twin (the default).
    fn twin(&mut self, _out: &mut [f32; S]) -> Option<[f32; MAX_DIMS]> {
        None
    }
}

/// An [`Observer`] that reads a low-dimensional [`StateSensor`].
pub struct StateObserver<T>(pub T);

impl<T: StateSensor, const S: usize> Observer<S> for StateObserver<T> {
    fn observe(&mut self, out: &mut [f32; S]) -> Result<Stamp, ErrorKind> {
        self.0.read_state(out).map_err(|e| e.kind())
    }
}

/// What happened in one tick, handed to the [`TickSink`].
#[derive(Debug, Clone, Copy)]
pub struct TickRecord<'a> {
    /// Global control step.
    pub t: u64,
    /// Scheduled time of the tick.
    pub deadline: Instant,
    /// Observation stamp (zero if sensing failed).
    pub stamp: Stamp,
    /// The learner's input vector.
    pub state: &'a [f32],
    /// The executed action.
    pub action: &'a [f32],
    /// Held teacher signals.
    pub held: u32,
    /// Control events seen this tick.
    pub events: ControlEvents,
    /// The correction `h`.
    pub h: &'a [f32],
    /// The mirror twin the learner also learnt the correction from, and its
    /// label sign per action dimension ([`Observer::twin`]).
    pub twin: Option<(&'a [f32], &'a [f32])>,
    /// What the learner did.
    pub learn: LearnReport,
    /// Reward of the step (yardstick).
    pub reward: f64,
    /// Set when the episode ended with this tick.
    pub end: Option<EpisodeEnd>,
    /// Sensing failed; the motors were stopped.
    pub sense_failed: bool,
    /// The motors were held stopped this tick (emergency stop, or a robot
    /// waiting for START): no action computed, nothing learned.
    pub estopped: bool,
    /// Learning was enabled this tick (the learner ran unless sensing
    /// failed or the emergency stop was held).
    pub learning: bool,
    /// Work time of the previous tick, nanoseconds.
    pub prev_work_ns: u64,
    /// The deployed policy's parameters after this tick's learning (the
    /// weight average when the learner keeps one, as `--save` writes; a sink
    /// copies them into a preallocated buffer to save the policy on
    /// `SAVE_CHECKPOINT`).
    pub policy: &'a [f32],
}

/// One finished episode.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EpisodeRecord {
    /// Episode number from 0.
    pub index: u32,
    /// Return (sum of rewards).
    pub ret: f64,
    /// Control steps in the episode.
    pub steps: u32,
    /// Corrections received in the episode.
    pub corrections: u32,
    /// Run time at the episode's end, minutes (simulated or real).
    pub end_minute: f64,
    /// Why it ended; `None`: the run ended during the episode.
    pub end: Option<EpisodeEnd>,
    /// Task progress at the end in [0, 1] (negative when the world has none).
    pub progress: f64,
}

/// Receives tick and episode records on the control thread. Implementations
/// must not allocate, lock or block: push into a fixed-capacity queue.
pub trait TickSink {
    /// Called once per tick after learning.
    fn record(&mut self, _rec: &TickRecord<'_>) {}
    /// Called when an episode ends.
    fn episode(&mut self, _ep: &EpisodeRecord) {}
}

impl TickSink for () {}

/// Two sinks fed in order.
pub struct Tee<'a>(pub &'a mut dyn TickSink, pub &'a mut dyn TickSink);

impl TickSink for Tee<'_> {
    fn record(&mut self, rec: &TickRecord<'_>) {
        self.0.record(rec);
        self.1.record(rec);
    }
    fn episode(&mut self, ep: &EpisodeRecord) {
        self.0.episode(ep);
        self.1.episode(ep);
    }
}

/// Where the learner is at the end of a tick, for a [`LearnerHook`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct TickEnd {
    /// Global step of the next tick (ticks done so far in the session).
    pub next_tick: u64,
    /// Index of the episode the next tick belongs to.
    pub episode: u32,
    /// Run time since this run's start, nanoseconds (simulated or real).
    pub run_ns: u64,
    /// The teacher pressed the save button this tick.
    pub save_requested: bool,
    /// Learning is enabled.
    pub learning: bool,
}

/// Sees the learner at the end of every tick (on the control thread, inside
/// the tick): how checkpoints snapshot a consistent learner. Must not
/// allocate, lock or block (except to wait for the deferred mini-batch
/// steps in flight, which a checkpoint holds).
pub trait LearnerHook<
    const S: usize,
    const H1: usize,
    const H2: usize,
    const A: usize,
    const K: usize,
    const X: usize,
>
{
    /// Called after the tick's record, with the learner as the next tick
    /// sees it and its deferred mini-batch steps, if it defers them.
    fn after_tick(
        &mut self,
        end: &TickEnd,
        learner: &Learner<S, H1, H2, A, K, X>,
        deferred: Option<&mut Offload<S, H1, H2, A, X>>,
    );

    /// Called once when the run has ended, before the session writes its end
    /// record (off the tick: it may wait, e.g. for work it handed off).
    fn run_ended(&mut self) {}

    /// True to hold the motors stopped and learn nothing this tick (the
    /// session cannot keep its teaching: a full disk).
    fn hold(&self) -> bool {
        false
    }
}

/// Two hooks called in order.
pub struct HookPair<
    'a,
    const S: usize,
    const H1: usize,
    const H2: usize,
    const A: usize,
    const K: usize,
    const X: usize,
>(
    pub &'a mut dyn LearnerHook<S, H1, H2, A, K, X>,
    pub &'a mut dyn LearnerHook<S, H1, H2, A, K, X>,
);

impl<
        const S: usize,
        const H1: usize,
        const H2: usize,
        const A: usize,
        const K: usize,
        const X: usize,
    > LearnerHook<S, H1, H2, A, K, X> for HookPair<'_, S, H1, H2, A, K, X>
{
    fn after_tick(
        &mut self,
        end: &TickEnd,
        learner: &Learner<S, H1, H2, A, K, X>,
        mut deferred: Option<&mut Offload<S, H1, H2, A, X>>,
    ) {
        self.0.after_tick(end, learner, deferred.as_deref_mut());
        self.1.after_tick(end, learner, deferred);
    }

    fn run_ended(&mut self) {
        self.0.run_ended();
        self.1.run_ended();
    }

    fn hold(&self) -> bool {
        self.0.hold() || self.1.hold()
    }
}

impl<
        const S: usize,
        const H1: usize,
        const H2: usize,
        const A: usize,
        const K: usize,
        const X: usize,
    > LearnerHook<S, H1, H2, A, K, X> for ()
{
    fn after_tick(
        &mut self,
        _end: &TickEnd,
        _learner: &Learner<S, H1, H2, A, K, X>,
        _deferred: Option<&mut Offload<S, H1, H2, A, X>>,
    ) {
    }
}

/// Where a run starts and how it can be stopped from outside.
#[derive(Debug, Clone, Copy, Default)]
pub struct RunControl<'a> {
    /// Global step of the first tick (a resumed session continues its count).
    pub start_tick: u64,
    /// Index of the first episode.
    pub start_episode: u32,
    /// Whether learning starts enabled (`None`: `RunConfig::learning`).
    pub learning: Option<bool>,
    /// Checked every tick; when set the run stops (e.g. set by SIGTERM).
    pub stop: Option<&'a AtomicBool>,
}

/// Tick work-time statistics in a fixed histogram (no allocation).
#[derive(Debug, Clone)]
pub struct WorkStats {
    /// Ticks measured.
    pub count: u64,
    /// Longest work time, nanoseconds.
    pub max_ns: u64,
    /// Sum of work times, nanoseconds.
    pub total_ns: u64,
    bins: [u32; WORK_BINS],
}

const WORK_BINS: usize = 3000;

impl Default for WorkStats {
    fn default() -> Self {
        WorkStats {
            count: 0,
            max_ns: 0,
            total_ns: 0,
            bins: [0; WORK_BINS],
        }
    }
}

impl WorkStats {
    // Bins: 0.1 µs wide up to 100 µs, 1 µs up to 1.1 ms, then 100 µs up to ~101 ms, last bin open.
    fn bin(ns: u64) -> usize {
        if ns < 100_000 {
            (ns / 100) as usize
        } else if ns < 1_100_000 {
            1000 + ((ns - 100_000) / 1000) as usize
        } else {
            (2000 + ((ns - 1_100_000) / 100_000) as usize).min(WORK_BINS - 1)
        }
    }
    fn bin_upper_ns(b: usize) -> u64 {
        if b < 1000 {
            (b as u64 + 1) * 100
        } else if b < 2000 {
            100_000 + (b as u64 - 999) * 1000
        } else {
            1_100_000 + (b as u64 - 1999) * 100_000
        }
    }
    /// Adds one tick's work time.
    pub fn add(&mut self, ns: u64) {
        self.count += 1;
        self.total_ns += ns;
        self.max_ns = self.max_ns.max(ns);
        self.bins[Self::bin(ns)] += 1;
    }
    /// The `q` quantile (0..1), nanoseconds, at bin resolution (upper edge,
    /// capped at the maximum).
    pub fn quantile_ns(&self, q: f64) -> u64 {
        if self.count == 0 {
            return 0;
        }
        let target = ((q * self.count as f64).ceil() as u64).max(1);
        let mut seen = 0u64;
        for (b, n) in self.bins.iter().enumerate() {
            seen += *n as u64;
            if seen >= target {
                return Self::bin_upper_ns(b).min(self.max_ns);
            }
        }
        self.max_ns
    }
    /// Mean work time, nanoseconds.
    pub fn mean_ns(&self) -> f64 {
        if self.count == 0 {
            0.0
        } else {
            self.total_ns as f64 / self.count as f64
        }
    }
}

/// How the runtime runs.
#[derive(Debug, Clone, Copy)]
pub struct RunConfig {
    /// Control rate, ticks per second.
    pub rate_hz: f64,
    /// Stop after this many ticks (`None`: until QUIT).
    pub max_ticks: Option<u64>,
    /// Signal table of the correction input.
    pub mapping: FeedbackMapping,
    /// Whether learning starts enabled (the teacher can toggle it).
    pub learning: bool,
    /// Episodes the report can hold (set before the run; no growth).
    pub episode_capacity: usize,
}

impl RunConfig {
    /// Period in nanoseconds.
    pub fn period_ns(&self) -> u64 {
        (1e9 / self.rate_hz).round() as u64
    }
}

/// What a run did.
#[derive(Debug, Clone)]
pub struct RunReport {
    /// Ticks executed.
    pub ticks: u64,
    /// Finished episodes, plus the one open at the end (with `end: None`).
    pub episodes: Vec<EpisodeRecord>,
    /// Episodes that did not fit `episode_capacity` (counted, not kept).
    pub episodes_dropped: u64,
    /// Work time of the ticks.
    pub work: WorkStats,
    /// Lateness of wake-ups against the deadline (real clock only).
    pub lateness: WorkStats,
    /// Ticks whose work ran past the next deadline, or periods skipped.
    pub deadline_overruns: u64,
    /// Time in the observer (the camera or the simulator's render, and the
    /// encoder where the observer runs it) per tick.
    pub sense: WorkStats,
    /// Tick work without the observer's part: act, listen, learn, record.
    pub agent_work: WorkStats,
    /// Deferred mini-batch steps not ready when due (the control thread
    /// waited for them; `LearnerConfig::batch_delay`).
    pub batch_overruns: u64,
    /// Time the control thread waited for them, ns.
    pub batch_wait_ns: u64,
    /// Ticks where sensing failed and the motors were stopped.
    pub sense_failures: u64,
    /// Ticks the actuator reported an error.
    pub actuator_errors: u64,
    /// Ticks the teacher's input reported an error (no correction taken):
    /// an unplugged, flooding or wrong device.
    pub input_errors: u64,
    /// Allocations made on the control thread during ticks.
    pub allocations_during_ticks: u64,
    /// Frees made on the control thread during ticks.
    pub frees_during_ticks: u64,
    /// Whether the counting allocator was installed (else the counts mean nothing).
    pub allocation_counting: bool,
    /// Simulated or real run time, seconds.
    pub run_seconds: f64,
    /// How the run ended.
    pub stop: StopReason,
}

/// Why the run loop stopped.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum StopReason {
    /// `max_ticks` reached.
    TickLimit,
    /// The teacher asked to quit.
    Quit,
    /// The clock failed.
    ClockError,
    /// The stop flag was set (a signal).
    Stopped,
}

/// The hardware (or simulated hardware) one run drives.
pub struct Hal<O, M, C, E, K> {
    /// Fills the observation.
    pub observer: O,
    /// Executes actions.
    pub actuator: M,
    /// The teacher's input.
    pub input: C,
    /// Episode bookkeeping.
    pub monitor: E,
    /// The tick clock.
    pub clock: K,
}

/// Runs the control loop until `cfg.max_ticks` or the teacher's QUIT.
///
/// On every way out (including a panic in the learner) the actuator is
/// stopped before this returns or unwinds.
pub fn run<
    const S: usize,
    const H1: usize,
    const H2: usize,
    const A: usize,
    const K: usize,
    const X: usize,
    O,
    M,
    C,
    E,
    CK,
>(
    learner: &mut Learner<S, H1, H2, A, K, X>,
    hal: &mut Hal<O, M, C, E, CK>,
    cfg: &RunConfig,
    sink: &mut dyn TickSink,
) -> RunReport
where
    O: Observer<S>,
    M: Actuator,
    C: CorrectionInput,
    E: EpisodeMonitor,
    CK: Clock,
{
    run_with(
        learner,
        hal,
        cfg,
        &RunControl::default(),
        sink,
        &mut (),
        None,
    )
}

/// [`run`] from a given step and episode, with a stop flag, a hook that
/// sees the learner after every tick (checkpoints) and the learner's deferred
/// mini-batch steps (`None` with `batch_delay` > 0: a fresh [`Offload`] with
/// a worker thread, for this run only).
pub fn run_with<
    const S: usize,
    const H1: usize,
    const H2: usize,
    const A: usize,
    const K: usize,
    const X: usize,
    O,
    M,
    C,
    E,
    CK,
>(
    learner: &mut Learner<S, H1, H2, A, K, X>,
    hal: &mut Hal<O, M, C, E, CK>,
    cfg: &RunConfig,
    ctl: &RunControl<'_>,
    sink: &mut dyn TickSink,
    hook: &mut dyn LearnerHook<S, H1, H2, A, K, X>,
    offload: Option<&mut Offload<S, H1, H2, A, X>>,
) -> RunReport
where
    O: Observer<S>,
    M: Actuator,
    C: CorrectionInput,
    E: EpisodeMonitor,
    CK: Clock,
{
    let mut own = None;
    let offload = match offload {
        Some(o) => Some(o),
        None if learner.config().batch_delay > 0 => {
            let o = Offload::new(learner.config(), true).unwrap_or_else(|e| panic!("{e}"));
            Some(own.insert(o))
        }
        None => None,
    };
    let result = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
        run_loop(learner, hal, cfg, ctl, sink, hook, offload)
    }));
    let _ = hal.actuator.stop();
    match result {
        Ok(r) => r,
        Err(p) => std::panic::resume_unwind(p),
    }
}

fn run_loop<
    const S: usize,
    const H1: usize,
    const H2: usize,
    const A: usize,
    const K: usize,
    const X: usize,
    O,
    M,
    C,
    E,
    CK,
>(
    learner: &mut Learner<S, H1, H2, A, K, X>,
    hal: &mut Hal<O, M, C, E, CK>,
    cfg: &RunConfig,
    ctl: &RunControl<'_>,
    sink: &mut dyn TickSink,
    hook: &mut dyn LearnerHook<S, H1, H2, A, K, X>,
    mut offload: Option<&mut Offload<S, H1, H2, A, X>>,
) -> RunReport
where
    O: Observer<S>,
    M: Actuator,
    C: CorrectionInput,
    E: EpisodeMonitor,
    CK: Clock,
{
    assert!(A <= MAX_DIMS);
    let (overruns0, wait0) = offload
        .as_ref()
        .map_or((0, 0), |o| (o.overruns, o.waited_ns));
    let counting = alloc_count::is_installed();
    let allocs0 = alloc_count::allocations();
    let frees0 = alloc_count::frees();
    let mut report = RunReport {
        ticks: 0,
        episodes: Vec::with_capacity(cfg.episode_capacity),
        episodes_dropped: 0,
        work: WorkStats::default(),
        lateness: WorkStats::default(),
        sense: WorkStats::default(),
        agent_work: WorkStats::default(),
        deadline_overruns: 0,
        batch_overruns: 0,
        batch_wait_ns: 0,
        sense_failures: 0,
        actuator_errors: 0,
        input_errors: 0,
        allocations_during_ticks: 0,
        frees_during_ticks: 0,
        allocation_counting: counting,
        run_seconds: 0.0,
        stop: StopReason::TickLimit,
    };
    let period = cfg.period_ns();
    let start = hal.clock.now();
    let mut deadline = start;
    let mut s = [0.0f32; S];
    let mut a = [0.0f32; A];
    let mut h = [0.0f32; A];
    let mut s_twin = [0.0f32; S];
    let mut twin_sign: Option<[f32; A]>;
    let mut signals = TeacherSignals::NONE;
    let mut learning = ctl.learning.unwrap_or(cfg.learning);
    let mut estopped = false;
    // A robot's monitor holds the motors until the teacher's START, at the
    // start and after every episode; ticks spent waiting belong to no episode.
    let mut waiting = hal.monitor.waits_for_start();
    // Held while the session cannot keep its teaching (the hook says so).
    let mut unsaved = false;
    let mut ep_return = 0.0f64;
    let mut ep_steps = 0u32;
    let mut ep_corrections = 0u32;
    let mut ep_index = ctl.start_episode;
    let mut ep_progress = -1.0f64;
    let mut prev_work = 0u64;
    let mut t: u64 = ctl.start_tick;
    loop {
        if let Some(max) = cfg.max_ticks {
            if t - ctl.start_tick >= max {
                break;
            }
        }
        if ctl.stop.is_some_and(|f| f.load(Ordering::Relaxed)) {
            report.stop = StopReason::Stopped;
            break;
        }
        if hal.clock.wait_until(deadline).is_err() {
            report.stop = StopReason::ClockError;
            break;
        }
        let woke = hal.clock.now();
        report.lateness.add(woke.since(deadline));
        let work_start = std::time::Instant::now();
        alloc_count::enter_tick();

        // 1. sense
        let (stamp, sense_failed) = match hal.observer.observe(&mut s) {
            // A NaN or infinite input (a broken sensor, an encoder gone
            // wrong) would act and learn NaN: treated as a failed sensing.
            Ok(st) => (st, !s.iter().all(|v| v.is_finite())),
            Err(_) => (Stamp::default(), true),
        };
        let sense_ns = work_start.elapsed().as_nanos() as u64;
        // 2. act
        // Held stopped this tick (emergency stop, or waiting for START): no
        // action computed, nothing learned, whatever the teacher does now.
        let was_unsaved = unsaved;
        unsaved = hook.hold();
        if was_unsaved && !unsaved && hal.monitor.waits_for_start() {
            // Saving works again: the robot moves on the teacher's START.
            waiting = true;
        }
        let held = estopped || waiting || unsaved;
        let waited = waiting;
        if sense_failed || held {
            if sense_failed {
                report.sense_failures += 1;
            }
            a = [0.0; A];
            if hal.actuator.stop().is_err() {
                report.actuator_errors += 1;
            }
        } else {
            learner.act_turn(ep_index as u64, &s, &mut a);
            if hal.actuator.command(&a).is_err() {
                report.actuator_errors += 1;
                let _ = hal.actuator.stop();
            }
        }
        // 3. listen
        signals.clear();
        let listened = hal.input.poll(&a, &mut signals).is_ok();
        if !listened {
            report.input_errors += 1;
        }
        let ev = signals.events;
        // The teacher's input lost (a gamepad unplugged): without it the
        // teacher has no emergency stop, so the robot stops as for one, until
        // START from the input when it is back.
        if ev.contains(ControlEvents::EMERGENCY_STOP) || ev.contains(ControlEvents::LINK_LOST) {
            estopped = true;
            let _ = hal.actuator.stop();
        }
        if ev.contains(ControlEvents::START) {
            estopped = false;
            waiting = false;
        }
        if ev.contains(ControlEvents::TOGGLE_PAUSE) {
            learning = !learning;
        }
        let held_stopped = held || estopped;
        let corrected = listened
            && !sense_failed
            && !held_stopped
            && cfg.mapping.correction(signals.held, &mut h);
        if !corrected {
            h = [0.0; A];
        }
        // 4. learn (a correction also teaches the observation's twin, if any)
        twin_sign = None;
        let rep = if learning && !sense_failed && !held_stopped {
            if corrected {
                twin_sign = hal
                    .observer
                    .twin(&mut s_twin)
                    .map(|m| core::array::from_fn(|d| m[d]));
            }
            let twin = twin_sign.as_ref().map(|m| (&s_twin, m));
            match offload.as_deref_mut() {
                Some(o) => o.learn(learner, t, &s, &a, &h, twin),
                None => learner.learn_with_twin(t, &s, &a, &h, twin),
            }
        } else {
            LearnReport::default()
        };
        if rep.corrected {
            ep_corrections += 1;
        }
        // 5. outcome: the monitor's reward and episode end (before the record,
        // so it carries the end);
        // a tick spent waiting for START belongs to no episode.
        let mut out = if waited {
            StepOutcome::default()
        } else {
            hal.monitor.outcome()
        };
        if !waited {
            if out.end.is_none() && ev.contains(ControlEvents::END_EPISODE) {
                out.end = Some(EpisodeEnd::Teacher);
            }
            ep_return += out.reward;
            ep_steps += 1;
            ep_progress = out.progress;
        }
        // 6. record
        sink.record(&TickRecord {
            t,
            deadline,
            stamp,
            state: &s,
            action: &a,
            held: signals.held,
            events: ev,
            h: &h,
            twin: twin_sign.as_ref().map(|m| (&s_twin[..], &m[..])),
            learn: rep,
            reward: out.reward,
            end: out.end,
            sense_failed,
            estopped: held_stopped && !sense_failed,
            learning,
            prev_work_ns: prev_work,
            policy: learner.deployed().params(),
        });
        // 7. episode end (reset, wait for START) and the hook (checkpoints)
        if let Some(end) = out.end {
            let rec = EpisodeRecord {
                index: ep_index,
                ret: ep_return,
                steps: ep_steps,
                corrections: ep_corrections,
                end_minute: (deadline.since(start) + period) as f64 / 60e9,
                end: Some(end),
                progress: ep_progress,
            };
            keep_episode(&mut report, sink, rec);
            ep_index += 1;
            ep_return = 0.0;
            ep_steps = 0;
            ep_corrections = 0;
            if hal.monitor.reset().is_err() {
                let _ = hal.actuator.stop();
            }
            if hal.monitor.waits_for_start() {
                waiting = true;
                let _ = hal.actuator.stop();
            }
        }
        hook.after_tick(
            &TickEnd {
                next_tick: t + 1,
                episode: ep_index,
                run_ns: deadline.since(start) + period,
                save_requested: ev.contains(ControlEvents::SAVE_CHECKPOINT),
                learning,
            },
            learner,
            offload.as_deref_mut(),
        );
        alloc_count::exit_tick();
        // 8. account
        let work = work_start.elapsed().as_nanos() as u64;
        prev_work = work;
        report.work.add(work);
        report.sense.add(sense_ns);
        report.agent_work.add(work.saturating_sub(sense_ns));
        t += 1;
        report.ticks = t - ctl.start_tick;
        deadline = deadline.plus_nanos(period);
        let now = hal.clock.now();
        if now > deadline {
            // Missed: skip to the next period boundary rather than bunching ticks.
            report.deadline_overruns += 1;
            let behind = now.since(deadline);
            deadline = deadline.plus_nanos((behind / period + 1) * period);
        }
        if ev.contains(ControlEvents::QUIT) {
            report.stop = StopReason::Quit;
            break;
        }
    }
    if ep_steps > 0 {
        let rec = EpisodeRecord {
            index: ep_index,
            ret: ep_return,
            steps: ep_steps,
            corrections: ep_corrections,
            end_minute: deadline.since(start) as f64 / 60e9,
            end: None,
            progress: ep_progress,
        };
        keep_episode(&mut report, sink, rec);
    }
    report.run_seconds = deadline.since(start) as f64 * 1e-9;
    if let Some(o) = &offload {
        report.batch_overruns = o.overruns - overruns0;
        report.batch_wait_ns = o.waited_ns - wait0;
    }
    report.allocations_during_ticks = alloc_count::allocations() - allocs0;
    report.frees_during_ticks = alloc_count::frees() - frees0;
    report
}

/// Hands a finished episode to the sink and keeps it in the report if there
/// is room (the list never grows past its start-up capacity).
fn keep_episode(report: &mut RunReport, sink: &mut dyn TickSink, rec: EpisodeRecord) {
    sink.episode(&rec);
    if report.episodes.len() < report.episodes.capacity() {
        report.episodes.push(rec);
    } else {
        report.episodes_dropped += 1;
    }
}
