//! The learning curve alone: while a desk run teaches, the policy is scored
//! without the teacher on a fixed schedule (at the start and every
//! `--score-every` minutes of run time), on copies of the world with their
//! own seeds, on a thread of its own (feature `desk`).
//!
//! At a scheduled tick the control thread only copies the policy's weights
//! into one of two spare learners allocated at the start and hands it over
//! a fixed-capacity queue; it never touches the run's learner state, its
//! random streams or the world, so the taught weights are bit for bit those
//! of a run that does not score. On the simulated clock the control thread
//! waits for a free spare (every point is scored, and the curve is the same
//! on every machine); on the real clock a point whose spare is still busy
//! is skipped and counted.

use crate::learner::Learner;
use crate::offload::Offload;
use crate::runtime::{LearnerHook, TickEnd};
use crate::session::LogInbox;
use serde_json::{json, Value};
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::Arc;

/// When and how much a run scores its policy alone.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Schedule {
    /// Control steps between two scores (the first is at the run's start).
    pub every_ticks: u64,
    /// Episodes (or tracks) per score.
    pub episodes: u32,
}

impl Schedule {
    /// Every `minutes` of run time at `rate_hz`, `episodes` per score;
    /// `None` when `minutes` or `episodes` is 0 (no scoring).
    pub fn every(minutes: f64, rate_hz: f64, episodes: u32) -> Option<Schedule> {
        let every_ticks = (minutes * 60.0 * rate_hz).round() as u64;
        (every_ticks > 0 && episodes > 0).then_some(Schedule {
            every_ticks,
            episodes,
        })
    }
}

/// One point of the curve: the policy as it was after tick `tick`, driven
/// alone.
#[derive(Debug, Clone, PartialEq)]
pub struct AloneScore {
    /// Control steps taught before this point (global, across resumes).
    pub tick: u64,
    /// Run time of this point, minutes (`tick` / rate / 60).
    pub minute: f64,
    /// Each episode's result: track % in worlds that measure progress,
    /// else the return.
    pub results: Vec<f64>,
    /// Why it could not be scored, if it could not.
    pub error: Option<String>,
}

impl AloneScore {
    /// Mean of the results (0 with none).
    pub fn mean(&self) -> f64 {
        super::summary::mean(&self.results)
    }

    /// Lowest result (0 with none).
    pub fn lowest(&self) -> f64 {
        self.results.iter().copied().reduce(f64::min).unwrap_or(0.0)
    }

    /// The point as the summary and the session log's score record hold it.
    pub fn json(&self, metric: Metric) -> Value {
        json!({
            "tick": self.tick,
            "minute": self.minute,
            "metric": metric.name(),
            "results": self.results,
            "mean": self.mean(),
            "error": self.error,
        })
    }

    /// The console line, aligned under the episode lines.
    pub fn line(&self, metric: Metric) -> String {
        let n = self.results.len();
        if let Some(e) = &self.error {
            return format!("alone        minute {:6.2}  not scored: {e}", self.minute);
        }
        match metric {
            Metric::TrackPercent => format!(
                "alone        minute {:6.2}  track {:5.1} %  policy without the teacher, {n} episodes, lowest {:5.1} %",
                self.minute,
                self.mean(),
                self.lowest()
            ),
            Metric::Return => format!(
                "alone        minute {:6.2}  return {:8.2}  policy without the teacher, {n} episodes, lowest {:8.2}",
                self.minute,
                self.mean(),
                self.lowest()
            ),
        }
    }
}

pub use crate::console::Metric;

/// What `world`'s episodes and scores measure: track % for Duckie, the
/// return for Cart-Pole and Car Racing.
pub fn metric(world: dcoach_sims::World) -> Metric {
    match world {
        dcoach_sims::World::Duckie => Metric::TrackPercent,
        dcoach_sims::World::CartPole | dcoach_sims::World::CarRacing => Metric::Return,
    }
}

/// Episodes (tracks) per score of the curve unless `--score-episodes`
/// says: one per Duckie layout, Cart-Pole 5, Car Racing 2 tracks (a Car
/// Racing episode is 1,000 rendered steps).
pub fn default_episodes(world: dcoach_sims::World) -> u32 {
    match world {
        dcoach_sims::World::CartPole => 5,
        dcoach_sims::World::CarRacing => 2,
        dcoach_sims::World::Duckie => dcoach_sims::duckie::LAYOUTS.len() as u32,
    }
}

/// The schedule `opts` asks for at `rate_hz` (`None`: no scoring).
pub fn schedule(opts: &super::options::DeskOptions, rate_hz: f64) -> Option<Schedule> {
    let episodes = opts
        .world
        .score_episodes
        .unwrap_or_else(|| default_episodes(opts.world.sim));
    Schedule::every(opts.world.score_every, rate_hz, episodes)
}

/// Where the scores go besides the returned list.
#[derive(Debug, Clone, Default)]
pub struct Report {
    /// Print each point as a line.
    pub print: bool,
    /// The session log's inbox (a score record per point).
    pub inbox: Option<Arc<LogInbox>>,
}

struct Job<L> {
    tick: u64,
    learner: Box<L>,
}

/// Capacity of the hand-over queues (holds the two spares).
const QUEUE: usize = 4;

/// The control thread's side: a [`LearnerHook`] that copies the policy into
/// a free spare at each scheduled tick and hands it to the scoring thread.
pub struct ScoreHook<
    'q,
    const S: usize,
    const H1: usize,
    const H2: usize,
    const A: usize,
    const K: usize,
    const X: usize,
> {
    every_ticks: u64,
    wait: bool,
    jobs: heapless::spsc::Producer<'q, Job<Learner<S, H1, H2, A, K, X>>>,
    free: heapless::spsc::Consumer<'q, Box<Learner<S, H1, H2, A, K, X>>>,
    outstanding: &'q AtomicUsize,
    /// Scheduled points skipped because both spares were busy (real clock).
    pub skipped: u64,
}

impl<
        const S: usize,
        const H1: usize,
        const H2: usize,
        const A: usize,
        const K: usize,
        const X: usize,
    > ScoreHook<'_, S, H1, H2, A, K, X>
{
    /// Copies `learner`'s policy into a free spare and queues it for scoring
    /// as the point after `tick` ticks.
    fn hand(&mut self, tick: u64, learner: &Learner<S, H1, H2, A, K, X>) {
        let spare = loop {
            match self.free.dequeue() {
                Some(b) => break Some(b),
                None if self.wait => std::thread::sleep(std::time::Duration::from_micros(200)),
                None => break None,
            }
        };
        let Some(mut spare) = spare else {
            self.skipped += 1;
            return;
        };
        spare.copy_policies_from(learner);
        self.outstanding.fetch_add(1, Ordering::AcqRel);
        if let Err(job) = self.jobs.enqueue(Job {
            tick,
            learner: spare,
        }) {
            // Cannot happen (the queue holds every spare); keep the spare.
            self.outstanding.fetch_sub(1, Ordering::AcqRel);
            drop(job);
            self.skipped += 1;
        }
    }
}

impl<
        const S: usize,
        const H1: usize,
        const H2: usize,
        const A: usize,
        const K: usize,
        const X: usize,
    > LearnerHook<S, H1, H2, A, K, X> for ScoreHook<'_, S, H1, H2, A, K, X>
{
    fn after_tick(
        &mut self,
        end: &TickEnd,
        learner: &Learner<S, H1, H2, A, K, X>,
        _deferred: Option<&mut Offload<S, H1, H2, A, X>>,
    ) {
        if end.next_tick.is_multiple_of(self.every_ticks) {
            self.hand(end.next_tick, learner);
        }
    }

    fn run_ended(&mut self) {
        while self.outstanding.load(Ordering::Acquire) > 0 {
            std::thread::sleep(std::time::Duration::from_millis(1));
        }
    }
}

/// Runs `f` (the session, on the calling control thread) with a
/// [`ScoreHook`] for `plan` while a scoring thread drives each handed
/// policy alone with `score`; returns `f`'s result and the curve in tick
/// order. The policy is also scored at the start (`start_tick`). `plan`
/// `None`: no scoring, `f` gets `&mut ()`.
#[allow(clippy::too_many_arguments)]
pub fn with_scorer<
    const S: usize,
    const H1: usize,
    const H2: usize,
    const A: usize,
    const K: usize,
    const X: usize,
    R,
>(
    plan: Option<Schedule>,
    learner: &mut Learner<S, H1, H2, A, K, X>,
    start_tick: u64,
    rate_hz: f64,
    wait: bool,
    metric: Metric,
    report: &Report,
    mut score: impl FnMut(&mut Learner<S, H1, H2, A, K, X>, u32) -> Result<Vec<f64>, String> + Send,
    f: impl FnOnce(&mut Learner<S, H1, H2, A, K, X>, &mut dyn LearnerHook<S, H1, H2, A, K, X>) -> R,
) -> (R, Vec<AloneScore>) {
    let Some(plan) = plan else {
        return (f(learner, &mut ()), Vec::new());
    };
    let mut jobs_q: heapless::spsc::Queue<Job<Learner<S, H1, H2, A, K, X>>, QUEUE> =
        heapless::spsc::Queue::new();
    let mut free_q: heapless::spsc::Queue<Box<Learner<S, H1, H2, A, K, X>>, QUEUE> =
        heapless::spsc::Queue::new();
    let (jobs_p, mut jobs_c) = jobs_q.split();
    let (mut free_p, free_c) = free_q.split();
    for _ in 0..2 {
        let spare = Box::new(Learner::new(*learner.config(), 0));
        if free_p.enqueue(spare).is_err() {
            unreachable!("the queue holds both spares");
        }
    }
    let outstanding = AtomicUsize::new(0);
    let done = AtomicBool::new(false);
    let minute = |tick: u64| tick as f64 / rate_hz / 60.0;
    std::thread::scope(|scope| {
        let scorer = std::thread::Builder::new()
            .name("dcoach-alone".into())
            .stack_size(crate::learner::LEARNER_STACK)
            .spawn_scoped(scope, || {
                let mut curve = Vec::new();
                loop {
                    let finished = done.load(Ordering::Acquire);
                    let Some(mut job) = jobs_c.dequeue() else {
                        if finished {
                            break;
                        }
                        std::thread::sleep(std::time::Duration::from_millis(1));
                        continue;
                    };
                    let (results, error) = match score(&mut job.learner, plan.episodes) {
                        Ok(r) => (r, None),
                        Err(e) => (Vec::new(), Some(e)),
                    };
                    let point = AloneScore {
                        tick: job.tick,
                        minute: minute(job.tick),
                        results,
                        error,
                    };
                    if report.print {
                        println!("{}", point.line(metric));
                    }
                    if let Some(inbox) = &report.inbox {
                        inbox.push_score(&point.json(metric));
                    }
                    curve.push(point);
                    let _ = free_p.enqueue(job.learner);
                    outstanding.fetch_sub(1, Ordering::AcqRel);
                }
                curve
            });
        let scorer = match scorer {
            Ok(s) => s,
            Err(e) => {
                eprintln!("dcoach: the policy is not scored alone during the run (cannot start a thread: {e})");
                done.store(true, Ordering::Release);
                return (f(learner, &mut ()), Vec::new());
            }
        };
        let mut hook = ScoreHook {
            every_ticks: plan.every_ticks,
            wait: true,
            jobs: jobs_p,
            free: free_c,
            outstanding: &outstanding,
            skipped: 0,
        };
        hook.hand(start_tick, learner);
        hook.wait = wait;
        let r = f(learner, &mut hook);
        hook.run_ended();
        done.store(true, Ordering::Release);
        let mut curve = scorer.join().unwrap_or_default();
        curve.sort_by_key(|p| p.tick);
        if hook.skipped > 0 {
            eprintln!(
                "dcoach: {} scheduled scores of the policy alone were skipped (the scoring thread was busy)",
                hook.skipped
            );
        }
        (r, curve)
    })
}

/// The curve as the summary holds it.
pub fn summary_json(curve: &[AloneScore], plan: Option<Schedule>, metric: Metric) -> Value {
    json!({
        "every_ticks": plan.map(|p| p.every_ticks),
        "episodes": plan.map(|p| p.episodes),
        "metric": metric.name(),
        "curve": curve.iter().map(|p| p.json(metric)).collect::<Vec<_>>(),
    })
}
