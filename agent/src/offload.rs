//! The mini-batch steps off the control thread ([`LearnerConfig::batch_delay`]).
//!
//! On a tick whose Algorithm 1 step takes mini-batch steps, the control
//! thread draws them ([`Learner::learn_deferred`]: the pairs each head
//! samples from the buffer as it stands, and the weights of that tick) into a
//! job and hands it to a worker thread; `D = batch_delay` ticks later it adds
//! the change those steps make, on top of the immediate steps taken in
//! between. Each job starts from the optimiser's moments of its tick and
//! hands back their change too (Adam), and the optimiser's step count moves
//! on when the job is drawn, so the deferred steps are Algorithm 1's on
//! weights up to D ticks old, nothing else. The worker takes the jobs one
//! after another in the order they were drawn, so the weights depend on the
//! log alone: the same with a worker or without one (`threaded: false`
//! computes each job when it is drawn, as `dcoach replay` does), on every
//! machine. A job not ready when due is waited for and counted
//! ([`Offload::overruns`]).
//!
//! Memory: `D + 1` jobs and the worker's scratch, allocated (and touched) at
//! start-up; a tick only moves slot numbers and copies weights (and, with
//! Adam, moments). The hand-over is a `Mutex` + `Condvar` (futexes on Linux,
//! no allocation) rather than a channel, whose blocking paths may allocate.
//! Written by hand: no crate offers a fixed-slot, allocation-free hand-over
//! whose results are applied at a fixed tick.

use crate::learner::{BatchJob, JobScratch, LearnReport, Learner, LearnerConfig};
use std::collections::VecDeque;
use std::sync::{Arc, Condvar, Mutex, MutexGuard};

/// Where Algorithm 1's mini-batch steps are taken (`--learner`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum LearnerMode {
    /// In the tick that draws them: the paper's Algorithm 1 to the letter.
    Inline,
    /// On a worker thread, their change added `batch_delay` ticks later
    /// (`LearnerConfig::batch_delay`, [`Offload`]).
    Offload,
}

impl LearnerMode {
    /// The mode's name on the command line.
    pub fn name(self) -> &'static str {
        match self {
            LearnerMode::Inline => "inline",
            LearnerMode::Offload => "offload",
        }
    }

    /// The mode named `s` (`inline` or `offload`).
    pub fn parse(s: &str) -> Result<Self, String> {
        match s {
            "inline" => Ok(LearnerMode::Inline),
            "offload" => Ok(LearnerMode::Offload),
            other => Err(format!(
                "--learner: \"{other}\" is not a mode; use offload or inline"
            )),
        }
    }

    /// The batch delay D, control steps, that `--learner mode` and
    /// `--batch-delay d` ask for: 0 inline; `d` (or
    /// [`crate::learner::DEFAULT_BATCH_DELAY`]) offload; `d` alone means
    /// offload; neither, `default`.
    pub fn batch_delay(mode: Option<Self>, d: Option<u32>, default: Self) -> u32 {
        let mode = match (mode, d) {
            (Some(m), _) => m,
            (None, Some(_)) => LearnerMode::Offload,
            (None, None) => default,
        };
        match mode {
            LearnerMode::Inline => 0,
            LearnerMode::Offload => d.unwrap_or(crate::learner::DEFAULT_BATCH_DELAY),
        }
    }
}

/// A job slot: the job and the settings it is to be taken with.
struct Slot<const S: usize, const H1: usize, const H2: usize, const A: usize, const X: usize> {
    job: Box<BatchJob<S, H1, H2, A, X>>,
    cfg: LearnerConfig,
}

/// What the control thread and the worker share.
struct Queue {
    /// Slot of job number `n` at `order[n % order.len()]`.
    order: Box<[usize]>,
    /// Jobs handed over.
    launched: u64,
    /// Jobs computed.
    done: u64,
    /// The worker is to stop once it has caught up.
    stop: bool,
    /// The worker panicked.
    failed: bool,
}

struct Shared<const S: usize, const H1: usize, const H2: usize, const A: usize, const X: usize> {
    slots: Box<[Mutex<Slot<S, H1, H2, A, X>>]>,
    queue: Mutex<Queue>,
    changed: Condvar,
    scratch: Mutex<Box<JobScratch<S, H1, H2, A>>>,
}

/// A job drawn and not yet added.
#[derive(Clone, Copy)]
struct InFlight {
    slot: usize,
    number: u64,
    due: u64,
}

/// Locks `m`, going on with the data if a panicking thread poisoned it (the
/// worker's panic is reported through [`Queue::failed`]).
fn lock<T>(m: &Mutex<T>) -> MutexGuard<'_, T> {
    m.lock().unwrap_or_else(|e| e.into_inner())
}

/// The deferred mini-batch steps of one learner: the jobs in flight and the
/// worker that takes them.
pub struct Offload<const S: usize, const H1: usize, const H2: usize, const A: usize, const X: usize>
{
    delay: u64,
    shared: Arc<Shared<S, H1, H2, A, X>>,
    in_flight: VecDeque<InFlight>,
    free: Vec<usize>,
    launched: u64,
    worker: Option<std::thread::JoinHandle<()>>,
    /// Jobs that were not computed when due (the control thread waited).
    pub overruns: u64,
    /// Time the control thread spent waiting for jobs, ns.
    pub waited_ns: u64,
}

impl<const S: usize, const H1: usize, const H2: usize, const A: usize, const X: usize>
    Offload<S, H1, H2, A, X>
{
    /// Room for the jobs of `cfg.batch_delay` ticks, and a worker thread if
    /// `threaded`. Errs when `cfg` cannot be deferred.
    pub fn new(cfg: &LearnerConfig, threaded: bool) -> Result<Self, String> {
        if cfg.batch_delay == 0 {
            return Err("batch_delay is 0: the mini-batch steps are taken at once".into());
        }
        if cfg.batch_size as usize > crate::nn::BATCH_ROWS {
            return Err(format!(
                "--learner offload takes mini-batches of at most {} pairs (batch size {}); use --learner inline or a smaller batch",
                crate::nn::BATCH_ROWS,
                cfg.batch_size
            ));
        }
        let n = cfg.batch_delay as usize + 1;
        let slots: Box<[_]> = (0..n)
            .map(|_| {
                let mut job = BatchJob::boxed();
                job.clear();
                Mutex::new(Slot { job, cfg: *cfg })
            })
            .collect();
        let shared = Arc::new(Shared {
            slots,
            queue: Mutex::new(Queue {
                order: vec![0; n].into_boxed_slice(),
                launched: 0,
                done: 0,
                stop: false,
                failed: false,
            }),
            changed: Condvar::new(),
            scratch: Mutex::new(JobScratch::boxed()),
        });
        let worker = if threaded {
            let sh = Arc::clone(&shared);
            let w = std::thread::Builder::new()
                .name("dcoach-learner".into())
                .stack_size(16 << 20)
                .spawn(move || work(&sh))
                .map_err(|e| format!("cannot start the learner's worker thread: {e}"))?;
            Some(w)
        } else {
            None
        };
        Ok(Offload {
            delay: cfg.batch_delay as u64,
            shared,
            in_flight: VecDeque::with_capacity(n),
            free: (0..n).rev().collect(),
            launched: 0,
            worker,
            overruns: 0,
            waited_ns: 0,
        })
    }

    /// Whether a worker thread takes the jobs.
    pub fn threaded(&self) -> bool {
        self.worker.is_some()
    }

    /// Jobs drawn and not yet added.
    pub fn pending(&self) -> usize {
        self.in_flight.len()
    }

    /// One control step of Algorithm 1 with the mini-batch steps deferred:
    /// adds the changes due by `t`, takes the immediate step, and hands over
    /// the mini-batch steps due now (arguments as [`Learner::learn_with_twin`]).
    pub fn learn<const K: usize>(
        &mut self,
        learner: &mut Learner<S, H1, H2, A, K, X>,
        t: u64,
        s: &[f32; S],
        a: &[f32; A],
        h: &[f32; A],
        twin: Option<(&[f32; S], &[f32; A])>,
    ) -> LearnReport {
        self.apply_due(learner, t);
        let i = self
            .free
            .pop()
            .expect("D + 1 slots hold every job in flight");
        let (rep, steps) = {
            let mut slot = lock(&self.shared.slots[i]);
            let slot = &mut *slot;
            slot.cfg = *learner.config();
            let rep = learner.learn_deferred(t, s, a, h, twin, &mut slot.job);
            if slot.job.steps > 0 && self.worker.is_none() {
                slot.job.compute(&slot.cfg, &mut lock(&self.shared.scratch));
            }
            (rep, slot.job.steps)
        };
        if steps == 0 {
            self.free.push(i);
            return rep;
        }
        let number = self.launched;
        self.launched += 1;
        self.in_flight.push_back(InFlight {
            slot: i,
            number,
            due: t + self.delay,
        });
        if self.worker.is_some() {
            let mut q = lock(&self.shared.queue);
            let len = q.order.len() as u64;
            q.order[(number % len) as usize] = i;
            q.launched = number + 1;
            drop(q);
            self.shared.changed.notify_all();
        }
        rep
    }

    /// Adds the change of every job due by tick `t`, oldest first, waiting
    /// for (and counting) any the worker has not finished.
    pub fn apply_due<const K: usize>(&mut self, learner: &mut Learner<S, H1, H2, A, K, X>, t: u64) {
        while let Some(f) = self.in_flight.front().copied() {
            if f.due > t {
                break;
            }
            self.in_flight.pop_front();
            if self.wait_for(f.number) {
                self.overruns += 1;
            }
            learner.apply_change(&lock(&self.shared.slots[f.slot]).job);
            self.free.push(f.slot);
        }
    }

    /// Waits until job `number` is computed; returns whether it had to.
    fn wait_for(&mut self, number: u64) -> bool {
        if self.worker.is_none() {
            return false;
        }
        let mut q = lock(&self.shared.queue);
        if q.done > number {
            return false;
        }
        let t0 = std::time::Instant::now();
        while q.done <= number {
            assert!(
                !q.failed,
                "the learner's worker thread failed (see its panic above)"
            );
            q = self
                .shared
                .changed
                .wait(q)
                .unwrap_or_else(|e| e.into_inner());
        }
        self.waited_ns += t0.elapsed().as_nanos() as u64;
        true
    }

    /// Waits until every job in flight is computed (before a checkpoint;
    /// not an overrun).
    pub fn drain(&mut self) {
        if let Some(last) = self.in_flight.back().copied() {
            let waited = self.waited_ns;
            self.wait_for(last.number);
            self.waited_ns = waited;
        }
    }

    /// Puts back the deferred steps a checkpoint of `learner` holds
    /// (`bytes`, already restored into `learner`), each due `D` after the
    /// tick it was drawn; `Ok(false)` if it holds none. Only before the
    /// first tick.
    pub fn restore_from<const K: usize>(
        &mut self,
        bytes: &[u8],
        learner: &Learner<S, H1, H2, A, K, X>,
    ) -> Result<bool, crate::checkpoint::CheckpointError> {
        assert!(self.in_flight.is_empty(), "restore before the first tick");
        let Some(jobs) = crate::checkpoint::inspect(bytes)?.deferred_jobs else {
            return Ok(false);
        };
        if jobs > self.free.len() {
            return Err(crate::checkpoint::CheckpointError::BadPayload);
        }
        for k in 0..jobs {
            let i = *self.free.last().expect("checked above");
            let mut slot = lock(&self.shared.slots[i]);
            slot.cfg = *learner.config();
            crate::checkpoint::read_deferred_job(bytes, jobs, learner.heads(), k, &mut slot.job)?;
            let due = slot.job.tick + self.delay;
            drop(slot);
            self.free.pop();
            // Already computed: the worker never sees it.
            self.in_flight.push_back(InFlight {
                slot: i,
                number: self.launched,
                due,
            });
            self.launched += 1;
        }
        if self.worker.is_some() {
            let mut q = lock(&self.shared.queue);
            q.launched = self.launched;
            q.done = self.launched;
        }
        Ok(true)
    }
}

impl<const S: usize, const H1: usize, const H2: usize, const A: usize, const X: usize>
    crate::checkpoint::DeferredSteps<S, H1, H2, A, X> for Offload<S, H1, H2, A, X>
{
    /// Waits for the jobs in flight ([`Offload::drain`]), then shows them.
    fn visit(&mut self, f: &mut dyn FnMut(&BatchJob<S, H1, H2, A, X>)) {
        self.drain();
        for fl in &self.in_flight {
            f(&lock(&self.shared.slots[fl.slot]).job);
        }
    }
}

impl<const S: usize, const H1: usize, const H2: usize, const A: usize, const X: usize> Drop
    for Offload<S, H1, H2, A, X>
{
    fn drop(&mut self) {
        if let Some(w) = self.worker.take() {
            lock(&self.shared.queue).stop = true;
            self.shared.changed.notify_all();
            let _ = w.join();
        }
    }
}

/// The worker: takes job after job in the order handed over; stops once it
/// has caught up after [`Queue::stop`].
fn work<const S: usize, const H1: usize, const H2: usize, const A: usize, const X: usize>(
    sh: &Shared<S, H1, H2, A, X>,
) {
    let mut next = 0u64;
    loop {
        let (i, first) = {
            let mut q = lock(&sh.queue);
            while q.launched == next && !q.stop {
                q = sh.changed.wait(q).unwrap_or_else(|e| e.into_inner());
            }
            if q.launched == next {
                return;
            }
            // Jobs restored from a checkpoint are already computed.
            if q.done > next {
                next = q.done;
                continue;
            }
            let len = q.order.len() as u64;
            (q.order[(next % len) as usize], next)
        };
        let ok = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
            let mut slot = lock(&sh.slots[i]);
            let slot = &mut *slot;
            slot.job.compute(&slot.cfg, &mut lock(&sh.scratch));
        }))
        .is_ok();
        next = first + 1;
        let mut q = lock(&sh.queue);
        if ok {
            q.done = next;
        } else {
            q.failed = true;
            q.stop = true;
        }
        drop(q);
        sh.changed.notify_all();
        if !ok {
            return;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::Offload;
    use crate::checkpoint::{self, CheckpointMeta};
    use crate::learner::{BatchJob, JobScratch, Learner, LearnerConfig};
    use crate::optim::OptimizerConfig;
    use crate::preset::cartpole;

    /// Two heads, Adam, a weight average and mirror twins: every part a
    /// deferred step carries.
    type Two = Learner<4, 64, 64, 1, 200, 1>;

    fn two_heads(delay: u32) -> LearnerConfig {
        let mut c = cartpole::config();
        c.optimizer = OptimizerConfig::adam(1e-3);
        c.heads = 2;
        c.average_ticks = 30;
        c.batch_delay = delay;
        c
    }

    /// Tick `t` of a fixed stream: the state, and a correction every third
    /// tick (with its mirror twin).
    fn tick(t: u64) -> ([f32; 4], [f32; 1]) {
        let s = [(t as f32 * 0.37).sin(), 0.2, -0.1, (t as f32 * 0.11).cos()];
        (s, [if t.is_multiple_of(3) { 1.0 } else { 0.0 }])
    }

    fn run<const X: usize>(
        l: &mut Learner<4, 64, 64, 1, 200, X>,
        o: &mut Offload<4, 64, 64, 1, X>,
        ticks: core::ops::Range<u64>,
    ) -> u32 {
        let mut updates = 0;
        for t in ticks {
            let (s, h) = tick(t);
            let tw = s.map(|v| -v);
            let mut a = [0.0];
            l.act(&s, &mut a);
            updates += o.learn(l, t, &s, &a, &h, Some((&tw, &[-1.0]))).updates as u32;
        }
        updates
    }

    #[test]
    fn the_worker_thread_gives_the_weights_of_computing_each_job_when_drawn() {
        let mut a = Box::new(Two::new(two_heads(10), 5));
        let mut b = Box::new(Two::new(two_heads(10), 5));
        let mut oa = Offload::new(a.config(), true).unwrap();
        let mut ob = Offload::new(b.config(), false).unwrap();
        assert!(oa.threaded() && !ob.threaded());
        let ua = run(&mut a, &mut oa, 0..600);
        let ub = run(&mut b, &mut ob, 0..600);
        assert_eq!(ua, ub);
        assert!(a.stats.batch_updates > 100, "{:?}", a.stats);
        assert_eq!(a.stats, b.stats);
        assert_eq!(a.policy.params(), b.policy.params());
        assert_eq!(a.extra[0].policy.params(), b.extra[0].policy.params());
        assert_eq!(a.deployed().params(), b.deployed().params());
        // And not the inline schedule's.
        let mut c = Box::new(Two::new(two_heads(0), 5));
        for t in 0..600 {
            let (s, h) = tick(t);
            let tw = s.map(|v| -v);
            let mut x = [0.0];
            c.act(&s, &mut x);
            c.learn_with_twin(t, &s, &x, &h, Some((&tw, &[-1.0])));
        }
        assert_eq!(c.stats, a.stats, "the same steps, drawn alike");
        assert_ne!(c.policy.params(), a.policy.params());
    }

    /// The change one deferred periodic step makes (weights, Adam's
    /// moments) against the inline step taken on the same learner state.
    fn deferred_against_inline(cfg: LearnerConfig) {
        // Learnt alike up to tick 29 (inline); tick 30 takes only the
        // periodic step (no correction, b 10).
        let mut inline = cartpole::Learner::new(cfg, 7);
        let mut deferred = cartpole::Learner::new(cfg, 7);
        for t in 0..30 {
            let (s, h) = tick(t);
            for l in [&mut inline, &mut deferred] {
                let mut a = [0.0];
                l.act(&s, &mut a);
                l.learn(t, &s, &a, &h);
            }
        }
        let before = deferred.policy;
        let (m0, v0) = (deferred.adam_m, deferred.adam_v);
        let (s, _) = tick(31);
        inline.learn(30, &s, &[0.0], &[0.0]);
        let mut job = BatchJob::<4, 64, 64, 1, 0>::boxed();
        let rep = deferred.learn_deferred(30, &s, &[0.0], &[0.0], None, &mut job);
        assert_eq!((rep.updates, job.steps, job.tick), (1, 1, 30));
        assert_eq!(
            deferred.policy.params(),
            before.params(),
            "nothing added yet"
        );
        assert_eq!(
            deferred.opt_state, inline.opt_state,
            "the step is counted when drawn"
        );
        let mut scratch = JobScratch::<4, 64, 64, 1>::boxed();
        job.compute(deferred.config(), &mut scratch);
        // The change is the inline step's, to the bit; the same pairs drawn.
        let same_change = |d: &crate::nn::Mlp<4, 64, 64, 1>, w1: &[f32], w0: &[f32]| {
            for ((d, w1), w0) in d.params().iter().zip(w1).zip(w0) {
                assert_eq!(d.to_bits(), (*w1 - *w0).to_bits());
            }
        };
        same_change(&job.first.change, inline.policy.params(), before.params());
        assert!(job.first.change.params().iter().any(|d| *d != 0.0));
        let adam = cfg.optimizer.kind == crate::optim::OptimizerKind::Adam;
        if adam {
            same_change(&job.first.adam_m, inline.adam_m.params(), m0.params());
            same_change(&job.first.adam_v, inline.adam_v.params(), v0.params());
        }
        deferred.apply_change(&job);
        for ((w, w0), d) in deferred
            .policy
            .params()
            .iter()
            .zip(before.params())
            .zip(job.first.change.params())
        {
            assert_eq!(w.to_bits(), (*w0 + *d).to_bits());
        }
        if adam {
            for ((v, v0), d) in deferred
                .adam_v
                .params()
                .iter()
                .zip(v0.params())
                .zip(job.first.adam_v.params())
            {
                assert_eq!(v.to_bits(), (*v0 + *d).to_bits());
            }
        }
    }

    #[test]
    fn a_deferred_step_is_the_inline_step_added_d_ticks_later() {
        let mut cfg = cartpole::config();
        cfg.min_replay = 1;
        deferred_against_inline(cfg);
        let mut adam = cfg;
        adam.optimizer = OptimizerConfig::adam(1e-3);
        deferred_against_inline(adam);
        // Through an offload of D 4: the change lands on tick 34, not before.
        let mut cfg4 = cfg;
        cfg4.batch_delay = 4;
        let mut l = cartpole::Learner::new(cfg4, 7);
        let mut o = Offload::new(&cfg4, true).unwrap();
        let quiet = |t: u64| (tick(t).0, [0.0f32]);
        for t in 0..11 {
            let (s, h) = tick(t);
            o.learn(&mut l, t, &s, &[0.0], &h, None);
        }
        // Tick 10 drew a periodic step (and tick 9 a correction's).
        let w10 = l.policy;
        assert_eq!(o.pending(), 2);
        for t in 11..13 {
            let (s, h) = quiet(t);
            o.learn(&mut l, t, &s, &[0.0], &h, None);
        }
        assert_eq!(l.policy.params(), w10.params(), "nothing lands on 11, 12");
        let (s, h) = quiet(13);
        o.learn(&mut l, 13, &s, &[0.0], &h, None);
        assert_eq!(o.pending(), 1);
        assert_ne!(l.policy.params(), w10.params(), "tick 9's lands on 13");
        let w13 = l.policy;
        let (s, h) = quiet(14);
        o.learn(&mut l, 14, &s, &[0.0], &h, None);
        assert_eq!(o.pending(), 0);
        assert_ne!(l.policy.params(), w13.params(), "tick 10's lands on 14");
    }

    #[test]
    fn a_checkpoint_carries_the_jobs_in_flight_and_the_run_goes_on_alike() {
        let mut a = Box::new(Two::new(two_heads(10), 3));
        let mut oa = Offload::new(a.config(), true).unwrap();
        run(&mut a, &mut oa, 0..405);
        assert!(oa.pending() > 0);
        let meta = CheckpointMeta {
            tick: 405,
            seed: 3,
            ..Default::default()
        };
        let mut buf = vec![0u8; checkpoint::capacity_deferred::<4, 64, 64, 1, 200, 1>(10)];
        let n = checkpoint::snapshot_with(&*a, Some(&mut oa), "cartpole", &meta, &mut buf).unwrap();
        let n = checkpoint::seal(&mut buf, n).unwrap();
        let file = &buf[..n];
        let info = checkpoint::inspect(file).unwrap();
        assert_eq!(info.deferred_jobs, Some(oa.pending()));
        assert_eq!(info.config.batch_delay, 10);
        run(&mut a, &mut oa, 405..800);
        // A fresh learner and worker from the file.
        let mut b = Box::new(Two::new(cartpole::config(), 99));
        assert_eq!(
            checkpoint::restore(file, "cartpole", &mut *b).unwrap(),
            meta
        );
        let mut ob = Offload::new(b.config(), true).unwrap();
        assert!(ob.restore_from(file, &b).unwrap());
        assert_eq!(ob.pending(), info.deferred_jobs.unwrap());
        run(&mut b, &mut ob, 405..800);
        assert_eq!(a.policy.params(), b.policy.params());
        assert_eq!(a.extra[0].policy.params(), b.extra[0].policy.params());
        assert_eq!(a.deployed().params(), b.deployed().params());
        // Without the jobs in flight (a file without them) it goes on
        // otherwise: they matter.
        let mut c = Box::new(Two::new(cartpole::config(), 99));
        checkpoint::restore(file, "cartpole", &mut *c).unwrap();
        let mut oc = Offload::new(c.config(), true).unwrap();
        run(&mut c, &mut oc, 405..800);
        assert_ne!(a.policy.params(), c.policy.params());
        // A damaged count is refused by the CRC; a file of inline steps
        // holds none.
        let plain = checkpoint::capacity::<4, 64, 64, 1, 200, 1>();
        let mut pbuf = vec![0u8; plain];
        let n = checkpoint::write(&*c, "cartpole", &meta, &mut pbuf).unwrap();
        assert_eq!(checkpoint::inspect(&pbuf[..n]).unwrap().deferred_jobs, None);
        let mut od = Offload::new(c.config(), false).unwrap();
        assert!(!od.restore_from(&pbuf[..n], &c).unwrap());
    }

    #[test]
    fn batches_larger_than_a_job_holds_are_refused_by_name() {
        let mut c = cartpole::config();
        c.batch_delay = 10;
        c.batch_size = 500;
        let e = Offload::<4, 64, 64, 1, 0>::new(&c, false).err().unwrap();
        assert!(e.contains("--learner inline") && e.contains("500"), "{e}");
        c.batch_delay = 0;
        c.batch_size = 50;
        assert!(Offload::<4, 64, 64, 1, 0>::new(&c, false).is_err());
    }
}
