//! Crash-safe sessions: checkpoints and the session log, written by an I/O
//! thread fed from the control thread through fixed-capacity lock-free
//! queues.
//!
//! On the control thread, [`LogSink`] (a [`TickSink`]) copies each tick into
//! a fixed-size [`TickRow`] and queues it; [`CheckpointHook`] (a
//! [`LearnerHook`]) snapshots the learner at a tick boundary into one of two
//! buffers allocated at start-up (sized for the preset by
//! [`checkpoint::capacity`]) and hands the filled buffer over. Nothing there
//! allocates, locks or does I/O. The I/O thread frames and writes log records
//! (rotating segments so a long session cannot fill the disk), seals
//! checkpoints (CRC) and writes them atomically (temp, fsync, rename, fsync
//! of the directory), keeping the newest few, then returns the buffer.
//!
//! With the real clock a full queue drops the record (counted, logged); with
//! the simulated clock (`wait_when_full`) the control thread waits instead,
//! since simulated time has no deadline.

use crate::checkpoint::{self, CheckpointMeta};
use crate::files::write_atomic;
use crate::learner::Learner;
use crate::offload::Offload;
use crate::runtime::{EpisodeRecord, LearnerHook, TickEnd, TickRecord, TickSink};
use crate::session_log::{self, kind, TickRow};
use heapless::spsc::{Consumer, Producer, Queue};
use serde_json::{json, Value};
use std::io::Write;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::time::Duration;

/// Log queue slots (one less is usable).
const LOG_QUEUE: usize = 512;

/// Where and how often a session saves.
#[derive(Debug, Clone)]
pub struct SessionOptions {
    /// Checkpoint directory (`None`: no checkpoints).
    pub checkpoint_dir: Option<PathBuf>,
    /// Checkpoint interval, seconds of run time (simulated or real); 0: only
    /// on the save button and at the end.
    pub checkpoint_every_s: f64,
    /// Checkpoints kept (older ones are deleted), at least 1.
    pub keep: usize,
    /// Session log directory (`None`: no log).
    pub log_dir: Option<PathBuf>,
    /// Largest segment file, bytes (then a new segment starts).
    pub log_segment_bytes: u64,
    /// Segment files kept in the log directory (oldest deleted first).
    pub log_keep_segments: usize,
    /// Wait for the I/O thread instead of dropping when a queue is full
    /// (simulated clock only).
    pub wait_when_full: bool,
    /// Records other threads hand the log (the teacher-free scores of a desk
    /// run), written as they come.
    pub inbox: Option<std::sync::Arc<LogInbox>>,
    /// While checkpoints fail to be written (a full disk), hold the motors
    /// stopped and learn nothing until one is written again or the teacher
    /// ends the session (the robot, a person teaching); desk runs with a
    /// simulated teacher go on and report it.
    pub hold_when_unsaved: bool,
    /// Seconds of run time between retries while checkpoints fail.
    pub retry_every_s: f64,
    /// Whether the teaching is being kept, shared with whoever shows it (the
    /// teaching window's HUD).
    pub health: std::sync::Arc<SaveHealth>,
}

/// Whether the session's checkpoints are being written: set by the I/O
/// thread, read by the control thread (to hold the motors) and the HUD.
#[derive(Debug)]
pub struct SaveHealth {
    failing: AtomicBool,
    saved_tick: AtomicU64,
}

impl Default for SaveHealth {
    fn default() -> Self {
        SaveHealth {
            failing: AtomicBool::new(false),
            saved_tick: AtomicU64::new(u64::MAX),
        }
    }
}

impl SaveHealth {
    /// True while the newest checkpoint write failed (teaching since
    /// [`SaveHealth::saved_tick`] would be lost).
    pub fn failing(&self) -> bool {
        self.failing.load(Ordering::Acquire)
    }
    /// The tick the newest written checkpoint resumes at (`None`: none yet).
    pub fn saved_tick(&self) -> Option<u64> {
        match self.saved_tick.load(Ordering::Acquire) {
            u64::MAX => None,
            t => Some(t),
        }
    }
    fn written(&self, tick: u64) {
        self.saved_tick.store(tick, Ordering::Release);
        self.failing.store(false, Ordering::Release);
    }
    fn failed(&self) {
        self.failing.store(true, Ordering::Release);
    }
}

/// Records for the session log from threads other than the control thread
/// (never the control thread: it locks): kind and JSON text.
#[derive(Debug, Default)]
pub struct LogInbox(std::sync::Mutex<Vec<(u8, String)>>);

impl LogInbox {
    /// Queues a teacher-free score record ([`session_log::kind::SCORE`]).
    pub fn push_score(&self, rec: &Value) {
        if let Ok(mut q) = self.0.lock() {
            q.push((kind::SCORE, rec.to_string()));
        }
    }

    /// Takes every queued record.
    fn take(&self) -> Vec<(u8, String)> {
        self.0
            .lock()
            .map(|mut q| std::mem::take(&mut *q))
            .unwrap_or_default()
    }
}

impl Default for SessionOptions {
    fn default() -> Self {
        SessionOptions {
            checkpoint_dir: None,
            checkpoint_every_s: 60.0,
            keep: 3,
            log_dir: None,
            log_segment_bytes: 64 << 20,
            log_keep_segments: 16,
            wait_when_full: false,
            inbox: None,
            hold_when_unsaved: false,
            retry_every_s: 5.0,
            health: Default::default(),
        }
    }
}

/// Why a checkpoint was taken.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SaveReason {
    /// The interval elapsed.
    Interval,
    /// The teacher pressed the save button.
    Button,
    /// The session ended.
    Final,
    /// A signal (SIGTERM, SIGINT) stopped the session.
    Signal,
    /// The previous write failed (a full disk): trying again.
    Retry,
}

impl SaveReason {
    /// The name in logs.
    pub fn name(self) -> &'static str {
        match self {
            SaveReason::Interval => "interval",
            SaveReason::Button => "button",
            SaveReason::Final => "final",
            SaveReason::Signal => "signal",
            SaveReason::Retry => "retry",
        }
    }
}

enum LogItem<const S: usize, const A: usize> {
    Tick(TickRow<S, A>),
    Episode(EpisodeRecord),
    End(String),
}

struct CkJob {
    buf: Vec<u8>,
    len: usize,
    meta: CheckpointMeta,
    reason: SaveReason,
}

/// What the session's saving did.
#[derive(Debug, Clone, Default)]
pub struct SessionStats {
    /// Checkpoint snapshots taken on the control thread.
    pub snapshots: u64,
    /// Longest snapshot copy, ns.
    pub snapshot_max_ns: u64,
    /// Sum of snapshot copies, ns.
    pub snapshot_total_ns: u64,
    /// Ticks a due checkpoint waited for a free buffer (real clock).
    pub checkpoint_deferred: u64,
    /// Checkpoints written.
    pub checkpoints_written: u64,
    /// The newest checkpoint written.
    pub last_checkpoint: Option<PathBuf>,
    /// The tick the newest checkpoint written resumes at.
    pub last_checkpoint_tick: Option<u64>,
    /// Checkpoint writes that failed (each retried at the next due one).
    pub checkpoint_failures: u64,
    /// The last checkpoint asked for (the session's final one) failed: the
    /// teaching after [`SessionStats::last_checkpoint_tick`] is not kept.
    pub final_checkpoint_failed: bool,
    /// The newest checkpoint write's error, if it failed.
    pub last_checkpoint_error: Option<String>,
    /// The tick the newest checkpoint asked for (written or not) holds: at
    /// the end, the session's final tick.
    pub last_asked_tick: Option<u64>,
    /// Log records written.
    pub log_records: u64,
    /// Log records dropped because the queue was full.
    pub log_dropped: u64,
    /// Log segment files written.
    pub log_segments: u32,
    /// Log writes that failed (a full disk).
    pub log_failures: u64,
    /// The first failed log write's error.
    pub log_error: Option<String>,
    /// I/O errors (the first few), e.g. a full disk.
    pub errors: Vec<String>,
}

impl SessionStats {
    /// What the session did not keep, in words: the final checkpoint (and
    /// the tick the newest written one holds), the session log; empty when
    /// all was kept.
    pub fn not_kept(&self) -> Vec<String> {
        let mut v = Vec::new();
        if self.final_checkpoint_failed {
            v.push(format!(
                "the final checkpoint: {}; {}",
                self.last_checkpoint_error
                    .as_deref()
                    .unwrap_or("write failed"),
                match (&self.last_checkpoint, self.last_checkpoint_tick) {
                    (Some(p), Some(t)) => format!(
                        "the newest checkpoint written ({}) holds tick {t} of {}",
                        p.display(),
                        self.last_asked_tick.unwrap_or(t)
                    ),
                    _ => "no checkpoint of this run was written".into(),
                }
            ));
        }
        if self.log_failures > 0 {
            v.push(format!(
                "the session log: {} writes failed ({}); the log cannot replay the session",
                self.log_failures,
                self.log_error.as_deref().unwrap_or("write failed")
            ));
        }
        v
    }
}

/// The control thread's log side: a [`TickSink`] that queues fixed-size records.
pub struct LogSink<'q, const S: usize, const A: usize> {
    producer: Option<Producer<'q, LogItem<S, A>>>,
    dropped: &'q AtomicU64,
    wait: bool,
}

impl<const S: usize, const A: usize> LogSink<'_, S, A> {
    fn push(&mut self, mut item: LogItem<S, A>) {
        let Some(p) = self.producer.as_mut() else {
            return;
        };
        loop {
            match p.enqueue(item) {
                Ok(()) => return,
                Err(back) if self.wait => {
                    item = back;
                    std::thread::yield_now();
                }
                Err(_) => {
                    self.dropped.fetch_add(1, Ordering::Relaxed);
                    return;
                }
            }
        }
    }

    /// Queues the session's end record (off the tick: this allocates and may wait).
    pub fn finish(&mut self, end: &Value) {
        let text = end.to_string();
        let was = self.wait;
        self.wait = true;
        self.push(LogItem::End(text));
        self.wait = was;
    }
}

impl<const S: usize, const A: usize> TickSink for LogSink<'_, S, A> {
    fn record(&mut self, rec: &TickRecord<'_>) {
        if self.producer.is_some() {
            self.push(LogItem::Tick(TickRow::from_record(rec)));
        }
    }
    fn episode(&mut self, ep: &EpisodeRecord) {
        self.push(LogItem::Episode(*ep));
    }
}

/// The control thread's checkpoint side: a [`LearnerHook`] that snapshots
/// the learner into a preallocated buffer when due and hands it over.
pub struct CheckpointHook<
    'q,
    const S: usize,
    const H1: usize,
    const H2: usize,
    const A: usize,
    const K: usize,
    const X: usize,
> {
    full: Option<Producer<'q, CkJob>>,
    empty: Option<Consumer<'q, Vec<u8>>>,
    preset: &'static str,
    every_ns: u64,
    next_due_ns: u64,
    pending: Option<SaveReason>,
    wait: bool,
    meta: CheckpointMeta,
    health: std::sync::Arc<SaveHealth>,
    hold: bool,
    retry_ns: u64,
    next_retry_ns: u64,
    /// Snapshot statistics (control thread side).
    pub stats: SessionStats,
}

impl<
        const S: usize,
        const H1: usize,
        const H2: usize,
        const A: usize,
        const K: usize,
        const X: usize,
    > CheckpointHook<'_, S, H1, H2, A, K, X>
{
    fn take(
        &mut self,
        end: &TickEnd,
        learner: &Learner<S, H1, H2, A, K, X>,
        deferred: Option<&mut Offload<S, H1, H2, A, X>>,
        wait: bool,
    ) -> bool {
        let (Some(full), Some(empty)) = (self.full.as_mut(), self.empty.as_mut()) else {
            return true;
        };
        let mut buf = loop {
            if let Some(b) = empty.dequeue() {
                break b;
            }
            if !wait {
                self.stats.checkpoint_deferred += 1;
                return false;
            }
            std::thread::yield_now();
        };
        let t0 = std::time::Instant::now();
        self.meta.tick = end.next_tick;
        self.meta.episode = end.episode;
        self.meta.learning = end.learning;
        self.meta.unix_ms = std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .map(|d| d.as_millis() as u64)
            .unwrap_or(0);
        let deferred = deferred.map(|d| d as &mut dyn checkpoint::DeferredSteps<S, H1, H2, A, X>);
        let len =
            match checkpoint::snapshot_with(learner, deferred, self.preset, &self.meta, &mut buf) {
                Ok(n) => n,
                Err(_) => {
                    // Sized at start-up for this preset; cannot happen.
                    let _ = empty;
                    return true;
                }
            };
        let ns = t0.elapsed().as_nanos() as u64;
        self.stats.snapshots += 1;
        self.stats.snapshot_total_ns += ns;
        self.stats.snapshot_max_ns = self.stats.snapshot_max_ns.max(ns);
        let job = CkJob {
            buf,
            len,
            meta: self.meta,
            reason: self.pending.take().unwrap_or(SaveReason::Interval),
        };
        self.meta.sequence += 1;
        // Two buffers, four slots: the queue cannot be full.
        let _ = full.enqueue(job);
        true
    }

    /// Takes a checkpoint now (off the tick, after the run: waits for a free
    /// buffer). `end` says where the session stands.
    pub fn checkpoint_now(
        &mut self,
        end: &TickEnd,
        learner: &Learner<S, H1, H2, A, K, X>,
        deferred: Option<&mut Offload<S, H1, H2, A, X>>,
        reason: SaveReason,
    ) {
        self.pending = Some(reason);
        self.take(end, learner, deferred, true);
    }
}

impl<
        const S: usize,
        const H1: usize,
        const H2: usize,
        const A: usize,
        const K: usize,
        const X: usize,
    > LearnerHook<S, H1, H2, A, K, X> for CheckpointHook<'_, S, H1, H2, A, K, X>
{
    fn after_tick(
        &mut self,
        end: &TickEnd,
        learner: &Learner<S, H1, H2, A, K, X>,
        deferred: Option<&mut Offload<S, H1, H2, A, X>>,
    ) {
        if self.full.is_none() {
            return;
        }
        if end.save_requested {
            self.pending = Some(SaveReason::Button);
        }
        if self.every_ns > 0 && end.run_ns >= self.next_due_ns {
            self.pending.get_or_insert(SaveReason::Interval);
            self.next_due_ns = end.run_ns + self.every_ns;
        }
        // While writes fail, retry sooner than the interval (and with an
        // interval of 0 too): space may have been freed.
        if self.health.failing() && end.run_ns >= self.next_retry_ns {
            self.pending.get_or_insert(SaveReason::Retry);
            self.next_retry_ns = end.run_ns + self.retry_ns;
        }
        if self.pending.is_some() {
            let wait = self.wait;
            self.take(end, learner, deferred, wait);
        }
    }

    fn hold(&self) -> bool {
        self.hold && self.health.failing()
    }
}

/// Lists `ckpt-<sequence>.dck` files in `dir`, newest (highest sequence) first.
pub fn list_checkpoints(dir: &Path) -> std::io::Result<Vec<(u64, PathBuf)>> {
    let mut v = Vec::new();
    if !dir.exists() {
        return Ok(v);
    }
    for e in std::fs::read_dir(dir)? {
        let e = e?;
        let name = e.file_name();
        let Some(name) = name.to_str() else { continue };
        if let Some(seq) = name
            .strip_prefix("ckpt-")
            .and_then(|r| r.strip_suffix(".dck"))
            .and_then(|r| r.parse::<u64>().ok())
        {
            v.push((seq, e.path()));
        }
    }
    v.sort_by_key(|e| std::cmp::Reverse(e.0));
    Ok(v)
}

/// The file name of checkpoint `sequence`.
pub fn checkpoint_name(sequence: u64) -> String {
    format!("ckpt-{sequence:08}.dck")
}

/// Which checkpoint a session resumed from, and which newer ones were refused.
#[derive(Debug, Clone)]
pub struct Resumed {
    /// The file loaded.
    pub path: PathBuf,
    /// Its session counters.
    pub meta: CheckpointMeta,
    /// SHA-256 of its policy parameters.
    pub policy_sha256: String,
    /// Newer files refused, with the reason.
    pub refused: Vec<(PathBuf, String)>,
}

/// Loads the newest valid checkpoint of `preset` in `dir` into `learner`,
/// falling back to older ones when a file is damaged. `Ok(None)`: no
/// checkpoint files at all. A checkpoint of another preset is an error (the
/// wrong directory), and so is a directory whose every checkpoint is damaged.
pub fn resume_newest<
    const S: usize,
    const H1: usize,
    const H2: usize,
    const A: usize,
    const K: usize,
    const X: usize,
>(
    dir: &Path,
    preset: &str,
    learner: &mut Learner<S, H1, H2, A, K, X>,
) -> Result<Option<Resumed>, String> {
    Ok(newest_valid(dir, preset, learner)?.map(|(r, _)| r))
}

/// [`resume_newest`], with the bytes of the file it loaded.
fn newest_valid<
    const S: usize,
    const H1: usize,
    const H2: usize,
    const A: usize,
    const K: usize,
    const X: usize,
>(
    dir: &Path,
    preset: &str,
    learner: &mut Learner<S, H1, H2, A, K, X>,
) -> Result<Option<(Resumed, Vec<u8>)>, String> {
    let files = list_checkpoints(dir).map_err(|e| format!("{}: {e}", dir.display()))?;
    if files.is_empty() {
        return Ok(None);
    }
    let mut refused = Vec::new();
    for (_, path) in &files {
        let bytes = match crate::files::read_bounded(path, crate::files::MAX_MODEL_BYTES) {
            Ok(b) => b,
            Err(e) => {
                refused.push((path.clone(), e.to_string()));
                continue;
            }
        };
        match checkpoint::restore(&bytes, preset, learner) {
            Ok(meta) => {
                let r = Resumed {
                    path: path.clone(),
                    meta,
                    policy_sha256: crate::files::params_sha256(learner.policy.params()),
                    refused,
                };
                return Ok(Some((r, bytes)));
            }
            Err(e @ checkpoint::CheckpointError::PresetMismatch { .. }) => {
                return Err(format!("{}: {e}", path.display()))
            }
            Err(e) => refused.push((path.clone(), e.to_string())),
        }
    }
    let list: Vec<String> = refused
        .iter()
        .map(|(p, e)| format!("  {}: {e}", p.display()))
        .collect();
    Err(format!(
        "every checkpoint in {} is unusable:\n{}\nmove them away or pass --fresh to start a new session (the files are kept)",
        dir.display(),
        list.join("\n")
    ))
}

struct LogWriter {
    dir: PathBuf,
    session: u64,
    segment: u32,
    file: Option<std::io::BufWriter<std::fs::File>>,
    bytes: u64,
    max_bytes: u64,
    keep: usize,
    start: Value,
    scratch: Vec<u8>,
    frame: Vec<u8>,
}

impl LogWriter {
    fn open_segment(&mut self) -> std::io::Result<()> {
        if let Some(mut f) = self.file.take() {
            f.flush()?;
            f.get_ref().sync_all()?;
        }
        let path = self
            .dir
            .join(session_log::segment_name(self.session, self.segment));
        let mut f = std::io::BufWriter::with_capacity(256 << 10, std::fs::File::create(&path)?);
        f.write_all(&session_log::segment_header(self.segment, self.session))?;
        self.bytes = session_log::HEADER_LEN as u64;
        self.file = Some(f);
        let mut start = self.start.clone();
        start["segment"] = json!(self.segment);
        let text = start.to_string();
        self.write_raw(kind::START, text.as_bytes())?;
        self.prune()?;
        Ok(())
    }

    fn prune(&self) -> std::io::Result<()> {
        let segs = session_log::list_segments(&self.dir)?;
        let excess = segs.len().saturating_sub(self.keep.max(1));
        for (_, _, p) in segs.iter().take(excess) {
            std::fs::remove_file(p)?;
        }
        // Resume copies of sessions whose segments are all gone.
        let live: std::collections::BTreeSet<u64> = segs.iter().skip(excess).map(|s| s.0).collect();
        for e in std::fs::read_dir(&self.dir)?.flatten() {
            let n = e.file_name();
            let n = n.to_string_lossy();
            if let Some(id) = n
                .strip_prefix("session-")
                .and_then(|r| r.strip_suffix(".from.dck"))
                .and_then(|r| u64::from_str_radix(r, 16).ok())
            {
                if !live.contains(&id) {
                    let _ = std::fs::remove_file(e.path());
                }
            }
        }
        Ok(())
    }

    fn write_raw(&mut self, k: u8, payload: &[u8]) -> std::io::Result<()> {
        self.frame.clear();
        session_log::frame(k, payload, &mut self.frame);
        if let Some(f) = self.file.as_mut() {
            f.write_all(&self.frame)?;
        }
        self.bytes += self.frame.len() as u64;
        Ok(())
    }

    fn write(&mut self, k: u8, payload: &[u8]) -> std::io::Result<()> {
        if self.bytes + payload.len() as u64 + 9 > self.max_bytes
            && self.bytes > session_log::HEADER_LEN as u64 + 4096
        {
            self.segment += 1;
            self.open_segment()?;
        }
        self.write_raw(k, payload)
    }

    fn item<const S: usize, const A: usize>(&mut self, it: &LogItem<S, A>) -> std::io::Result<()> {
        let mut scratch = std::mem::take(&mut self.scratch);
        scratch.clear();
        let r = match it {
            LogItem::Tick(row) => {
                row.encode(&mut scratch);
                self.write(kind::TICK, &scratch)
            }
            LogItem::Episode(e) => {
                session_log::encode_episode(e, &mut scratch);
                self.write(kind::EPISODE, &scratch)
            }
            LogItem::End(text) => self.write(kind::END, text.as_bytes()),
        };
        self.scratch = scratch;
        r
    }

    fn flush(&mut self, sync: bool) -> std::io::Result<()> {
        if let Some(f) = self.file.as_mut() {
            f.flush()?;
            if sync {
                f.get_ref().sync_all()?;
            }
        }
        Ok(())
    }
}

/// Counts a failed log write; prints the first and every 1,000th, keeps the first 8.
fn note_err(stats: &mut SessionStats, what: &str, e: impl std::fmt::Display) {
    stats.log_failures += 1;
    let msg = format!("{what}: {e}");
    if stats.log_failures == 1 || stats.log_failures.is_multiple_of(1000) {
        eprintln!(
            "dcoach session: {msg} ({} log writes failed so far)",
            stats.log_failures
        );
    }
    if stats.log_error.is_none() {
        stats.log_error = Some(msg.clone());
    }
    if stats.errors.len() < 8 {
        stats.errors.push(msg);
    }
}

/// Runs `f` with the control thread's log sink and checkpoint hook while an
/// I/O thread writes; returns `f`'s result and what was saved. `start` is the
/// log's start record (seeds, configuration, the checkpoint resumed from);
/// `meta` seeds the checkpoints' counters (seed, resumes, first sequence).
pub fn with_session<
    const S: usize,
    const H1: usize,
    const H2: usize,
    const A: usize,
    const K: usize,
    const X: usize,
    R,
>(
    opts: &SessionOptions,
    preset: &'static str,
    start: Value,
    meta: CheckpointMeta,
    batch_delay: u32,
    f: impl FnOnce(&mut LogSink<'_, S, A>, &mut CheckpointHook<'_, S, H1, H2, A, K, X>) -> R,
) -> Result<(R, SessionStats), String> {
    if let Some(d) = &opts.checkpoint_dir {
        std::fs::create_dir_all(d).map_err(|e| format!("--checkpoint-dir {}: {e}", d.display()))?;
        // Temporary files of a write a crash interrupted.
        if let Ok(rd) = std::fs::read_dir(d) {
            for e in rd.flatten() {
                let n = e.file_name();
                let n = n.to_string_lossy();
                if n.starts_with(".ckpt-") && n.contains(".tmp") {
                    let _ = std::fs::remove_file(e.path());
                }
            }
        }
    }
    let mut log = match &opts.log_dir {
        Some(d) => {
            std::fs::create_dir_all(d).map_err(|e| format!("--log {}: {e}", d.display()))?;
            let session = std::time::SystemTime::now()
                .duration_since(std::time::UNIX_EPOCH)
                .map(|d| d.as_micros() as u64)
                .unwrap_or(0);
            let mut start = start;
            // The exact starting point of a resumed session travels with its log.
            if let Some(from) = start["start"]["resumed_from"]["path"]
                .as_str()
                .map(PathBuf::from)
            {
                let name = format!("session-{session:016x}.from.dck");
                std::fs::copy(&from, d.join(&name)).map_err(|e| {
                    format!("--log {}: copying {}: {e}", d.display(), from.display())
                })?;
                start["start"]["resumed_from"]["copy"] = json!(name);
            }
            let mut w = LogWriter {
                dir: d.clone(),
                session,
                segment: 0,
                file: None,
                bytes: 0,
                max_bytes: opts.log_segment_bytes.max(64 << 10),
                keep: opts.log_keep_segments.max(1),
                start,
                scratch: Vec::with_capacity(64 + 12 * (S + 2 * A)),
                frame: Vec::with_capacity(64 + 12 * (S + 2 * A)),
            };
            w.open_segment()
                .map_err(|e| format!("--log {}: {e}", d.display()))?;
            Some(w)
        }
        None => None,
    };
    let mut log_q: Box<Queue<LogItem<S, A>, LOG_QUEUE>> = Box::new(Queue::new());
    let mut full_q: Queue<CkJob, 4> = Queue::new();
    let mut empty_q: Queue<Vec<u8>, 4> = Queue::new();
    let dropped = AtomicU64::new(0);
    let done = AtomicBool::new(false);
    let (log_p, mut log_c) = log_q.split();
    let (full_p, mut full_c) = full_q.split();
    let (mut empty_p, empty_c) = empty_q.split();
    let ck_dir = opts.checkpoint_dir.clone();
    if ck_dir.is_some() {
        let cap = match batch_delay {
            0 => checkpoint::capacity::<S, H1, H2, A, K, X>(),
            d => checkpoint::capacity_deferred::<S, H1, H2, A, K, X>(d),
        };
        for _ in 0..2 {
            // Touch every page now, so the first snapshot does not page-fault
            // megabytes inside a tick.
            let mut b = vec![0u8; cap];
            b.fill(0xA5);
            let _ = empty_p.enqueue(b);
        }
    }
    let keep = opts.keep.max(1) as u64;
    let mut sink = LogSink {
        producer: log.is_some().then_some(log_p),
        dropped: &dropped,
        wait: opts.wait_when_full,
    };
    let every_ns = (opts.checkpoint_every_s.max(0.0) * 1e9) as u64;
    let mut hook = CheckpointHook::<S, H1, H2, A, K, X> {
        full: ck_dir.is_some().then_some(full_p),
        empty: ck_dir.is_some().then_some(empty_c),
        preset,
        every_ns,
        next_due_ns: every_ns,
        pending: None,
        wait: opts.wait_when_full,
        meta,
        health: opts.health.clone(),
        hold: opts.hold_when_unsaved,
        retry_ns: (opts.retry_every_s.max(0.1) * 1e9) as u64,
        next_retry_ns: 0,
        stats: SessionStats::default(),
    };
    let health = &*opts.health;
    let (r, io_stats) = std::thread::scope(|scope| {
        let io = std::thread::Builder::new()
            .name("dcoach-io".into())
            .spawn_scoped(scope, || {
                let mut st = SessionStats::default();
                let mut dropped_seen = 0u64;
                loop {
                    let finished = done.load(Ordering::Acquire);
                    let mut busy = false;
                    // The end record waits for the checkpoints queued before it.
                    let mut end_item = None;
                    while let Some(item) = log_c.dequeue() {
                        busy = true;
                        if matches!(item, LogItem::End(_)) {
                            end_item = Some(item);
                            continue;
                        }
                        if let Some(w) = log.as_mut() {
                            match w.item(&item) {
                                Ok(()) => st.log_records += 1,
                                Err(e) => note_err(&mut st, "session log", e),
                            }
                        }
                    }
                    if let Some(inbox) = &opts.inbox {
                        for (k, text) in inbox.take() {
                            busy = true;
                            if let Some(w) = log.as_mut() {
                                match w.write(k, text.as_bytes()) {
                                    Ok(()) => st.log_records += 1,
                                    Err(e) => note_err(&mut st, "session log", e),
                                }
                            }
                        }
                    }
                    let d = dropped.load(Ordering::Relaxed);
                    if d != dropped_seen {
                        if let Some(w) = log.as_mut() {
                            let _ = w.write(kind::DROPPED, &(d - dropped_seen).to_le_bytes());
                        }
                        dropped_seen = d;
                    }
                    while let Some(mut job) = full_c.dequeue() {
                        busy = true;
                        if let Some(dir) = &ck_dir {
                            st.last_asked_tick = Some(job.meta.tick);
                            let t0 = std::time::Instant::now();
                            let name = checkpoint_name(job.meta.sequence);
                            let path = dir.join(&name);
                            let res = checkpoint::seal(&mut job.buf, job.len)
                                .map_err(|e| e.to_string())
                                .and_then(|n| {
                                    write_atomic(&path, &job.buf[..n])
                                        .map(|_| n)
                                        .map_err(|e| e.to_string())
                                });
                            match res {
                                Ok(n) => {
                                    if health.failing() {
                                        eprintln!(
                                            "dcoach session: checkpoint {} written: teaching is kept again (tick {}, after {} failed writes)",
                                            path.display(),
                                            job.meta.tick,
                                            st.checkpoint_failures
                                        );
                                    }
                                    health.written(job.meta.tick);
                                    st.checkpoints_written += 1;
                                    st.last_checkpoint = Some(path.clone());
                                    st.last_checkpoint_tick = Some(job.meta.tick);
                                    st.final_checkpoint_failed = false;
                                    st.last_checkpoint_error = None;
                                    if job.meta.sequence >= keep {
                                        for (seq, p) in list_checkpoints(dir).unwrap_or_default() {
                                            if seq + keep <= job.meta.sequence {
                                                let _ = std::fs::remove_file(p);
                                            }
                                        }
                                    }
                                    let mut pol = vec![
                                            0f32;
                                            checkpoint::PresetShape::of::<S, H1, H2, A, K>(preset)
                                                .params()
                                        ];
                                    let sha = checkpoint::read_policy(&job.buf[..n], &mut pol)
                                        .map(|_| crate::files::params_sha256(&pol))
                                        .unwrap_or_default();
                                    if let Some(w) = log.as_mut() {
                                        let rec = json!({
                                            "file": name,
                                            "sequence": job.meta.sequence,
                                            "tick": job.meta.tick,
                                            "episode": job.meta.episode,
                                            "bytes": n,
                                            "reason": job.reason.name(),
                                            "policy_sha256": sha,
                                            "write_ms": t0.elapsed().as_secs_f64() * 1e3,
                                        });
                                        let _ =
                                            w.write(kind::CHECKPOINT, rec.to_string().as_bytes());
                                    }
                                }
                                Err(e) => {
                                    let first = !health.failing();
                                    health.failed();
                                    st.checkpoint_failures += 1;
                                    st.final_checkpoint_failed = true;
                                    let msg = format!("checkpoint {}: {e}", path.display());
                                    if first {
                                        // Each run of failures is reported at once.
                                        eprintln!(
                                            "dcoach session: TEACHING NOT SAVED: {msg}; {}; retrying{}",
                                            match health.saved_tick() {
                                                Some(t) => format!("the newest checkpoint holds tick {t}"),
                                                None => "no checkpoint written yet".into(),
                                            },
                                            if opts.hold_when_unsaved {
                                                "; motors held stopped until a checkpoint is written (free space) or the session is ended"
                                            } else {
                                                ""
                                            }
                                        );
                                    }
                                    if st.errors.len() < 8 {
                                        st.errors.push(msg.clone());
                                    }
                                    st.last_checkpoint_error = Some(msg);
                                }
                            }
                        }
                        let _ = empty_p.enqueue(job.buf);
                    }
                    if let (Some(item), Some(w)) = (end_item, log.as_mut()) {
                        match w.item(&item) {
                            Ok(()) => st.log_records += 1,
                            Err(e) => note_err(&mut st, "session log", e),
                        }
                    }
                    if let Some(w) = log.as_mut() {
                        if let Err(e) = w.flush(finished) {
                            note_err(&mut st, "session log", e);
                        }
                    }
                    if finished && !busy {
                        break;
                    }
                    if !busy {
                        std::thread::sleep(Duration::from_millis(2));
                    }
                }
                if let Some(w) = log.as_ref() {
                    st.log_segments = w.segment + 1;
                }
                st.log_dropped = dropped_seen;
                st
            })
            .map_err(|e| format!("cannot start the I/O thread: {e}"))?;
        let r = f(&mut sink, &mut hook);
        done.store(true, Ordering::Release);
        let st = io
            .join()
            .map_err(|_| "the I/O thread panicked".to_string())?;
        Ok::<_, String>((r, st))
    })?;
    let mut stats = io_stats;
    let c = &hook.stats;
    stats.snapshots = c.snapshots;
    stats.snapshot_max_ns = c.snapshot_max_ns;
    stats.snapshot_total_ns = c.snapshot_total_ns;
    stats.checkpoint_deferred = c.checkpoint_deferred;
    Ok((r, stats))
}

/// The next free checkpoint sequence number in `dir`.
pub fn next_sequence(dir: &Path) -> u64 {
    list_checkpoints(dir)
        .ok()
        .and_then(|v| v.first().map(|(s, _)| s + 1))
        .unwrap_or(0)
}

/// Whether a session continues from a checkpoint.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub enum ResumeMode {
    /// Resume from the newest valid checkpoint in the directory when there
    /// is one, else start fresh (what a restarted robot service wants).
    #[default]
    Auto,
    /// Start a new session; existing checkpoints are kept, new ones are
    /// numbered after them.
    Fresh,
    /// Resume from this checkpoint file.
    From(PathBuf),
}

/// A desk or robot session's saving settings.
#[derive(Debug, Clone, Default)]
pub struct DeskSession {
    /// Checkpoint and log settings.
    pub opts: SessionOptions,
    /// Resume policy.
    pub resume: ResumeMode,
    /// Set by a signal handler to stop the run (checked every tick).
    pub stop: Option<&'static AtomicBool>,
}

/// Where a session starts: step, episode and the checkpoint it resumed from.
#[derive(Debug, Clone, Default)]
pub struct StartPoint {
    /// Global step of the first tick.
    pub tick: u64,
    /// Episode index of the first episode.
    pub episode: u32,
    /// Learning enabled at the start (`None`: the run's default).
    pub learning: Option<bool>,
    /// Counters for the next checkpoint (seed, resumes, sequence).
    pub meta: CheckpointMeta,
    /// The checkpoint resumed from.
    pub resumed: Option<Resumed>,
    /// The bytes of that checkpoint when the learner defers its mini-batch
    /// steps (the jobs in flight are put back from them).
    pub deferred_from: Option<Vec<u8>>,
}

impl StartPoint {
    /// The start as the log's start record describes it.
    pub fn json(&self) -> Value {
        match &self.resumed {
            None => json!({"tick": self.tick, "episode": self.episode, "resumed_from": null}),
            Some(r) => json!({
                "tick": self.tick,
                "episode": self.episode,
                "resumed_from": {
                    "file": r.path.file_name().map(|n| n.to_string_lossy().into_owned()),
                    "path": r.path.display().to_string(),
                    "sequence": r.meta.sequence,
                    "tick": r.meta.tick,
                    "policy_sha256": r.policy_sha256,
                },
                "refused": r.refused.iter().map(|(p, e)| json!({"file": p.display().to_string(), "error": e})).collect::<Vec<_>>(),
            }),
        }
    }
}

/// Restores `learner` as `sess.resume` says (printing which checkpoint and
/// which damaged ones were skipped) and returns where the session starts.
pub fn prepare<
    const S: usize,
    const H1: usize,
    const H2: usize,
    const A: usize,
    const K: usize,
    const X: usize,
>(
    sess: &DeskSession,
    preset: &str,
    learner: &mut Learner<S, H1, H2, A, K, X>,
    seed: u64,
) -> Result<StartPoint, String> {
    let dir = sess.opts.checkpoint_dir.as_deref();
    let mut start = StartPoint {
        meta: CheckpointMeta {
            seed,
            sequence: dir.map(next_sequence).unwrap_or(0),
            ..Default::default()
        },
        ..Default::default()
    };
    let resumed = match (&sess.resume, dir) {
        (ResumeMode::Fresh, _) | (ResumeMode::Auto, None) => None,
        (ResumeMode::Auto, Some(d)) => newest_valid(d, preset, learner)?,
        (ResumeMode::From(p), _) => {
            let bytes = crate::files::read_bounded(p, crate::files::MAX_MODEL_BYTES)
                .map_err(|e| format!("--resume {}: {e}", p.display()))?;
            let meta = checkpoint::restore(&bytes, preset, learner)
                .map_err(|e| format!("--resume {}: {e}", p.display()))?;
            let r = Resumed {
                path: p.clone(),
                meta,
                policy_sha256: crate::files::params_sha256(learner.policy.params()),
                refused: Vec::new(),
            };
            Some((r, bytes))
        }
    };
    if let Some((r, bytes)) = resumed {
        for (p, e) in &r.refused {
            eprintln!(
                "dcoach: refused checkpoint {}: {e}; using the previous one",
                p.display()
            );
        }
        eprintln!(
            "dcoach: resumed from {} (tick {}, episode {}, {} corrections in the buffer)",
            r.path.display(),
            r.meta.tick,
            r.meta.episode,
            learner.buffer.len()
        );
        start.tick = r.meta.tick;
        start.episode = r.meta.episode;
        start.learning = Some(r.meta.learning);
        start.meta.seed = r.meta.seed;
        start.meta.resumes = r.meta.resumes + 1;
        // The very bytes restored (not the file read again): the jobs in
        // flight they hold go back when the offload starts.
        if learner.config().batch_delay > 0 {
            start.deferred_from = Some(bytes);
        }
        start.resumed = Some(r);
    }
    Ok(start)
}

/// A seed for the simulated world and teacher of a session resumed at step
/// `tick` (the world cannot be checkpointed, as a real one cannot: it starts
/// a fresh episode from this seed); `seed` itself at step 0.
pub fn resumed_seed(seed: u64, tick: u64) -> u64 {
    seed ^ tick.wrapping_mul(0x9E37_79B9_7F4A_7C15)
}

/// Runs the control loop with checkpoints and the session log as `sess`
/// says: resumes at `start`, prints through `printer`, lets `scorer` (or
/// `&mut ()`) see the learner after each tick's checkpoint hook, takes a final
/// checkpoint (reason `Signal` when the stop flag ended the run) and writes
/// the log's end record.
#[allow(clippy::too_many_arguments)]
pub fn run_session<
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
    hal: &mut crate::runtime::Hal<O, M, C, E, CK>,
    cfg: &crate::runtime::RunConfig,
    sess: &DeskSession,
    preset: &'static str,
    start_record: Value,
    start: &StartPoint,
    printer: &mut dyn TickSink,
    scorer: &mut dyn LearnerHook<S, H1, H2, A, K, X>,
) -> Result<(crate::runtime::RunReport, SessionStats), String>
where
    O: crate::runtime::Observer<S>,
    M: dcoach_hw::Actuator,
    C: dcoach_hw::CorrectionInput,
    E: dcoach_hw::EpisodeMonitor,
    CK: dcoach_hw::Clock,
{
    let ctl = crate::runtime::RunControl {
        start_tick: start.tick,
        start_episode: start.episode,
        learning: start.learning,
        stop: sess.stop,
    };
    let mut record = start_record;
    record["start"] = start.json();
    let delay = learner.config().batch_delay;
    let mut offload = match delay {
        0 => None,
        _ => {
            let mut o = Offload::new(learner.config(), true)?;
            if let Some(bytes) = &start.deferred_from {
                o.restore_from(bytes, learner)
                    .map_err(|e| format!("the deferred mini-batch steps of the checkpoint: {e}"))?;
            }
            Some(o)
        }
    };
    with_session::<S, H1, H2, A, K, X, _>(
        &sess.opts,
        preset,
        record,
        start.meta,
        delay,
        |log, hook| {
            let report = {
                let mut tee = crate::runtime::Tee(printer, log);
                let mut hooks = crate::runtime::HookPair(hook, scorer);
                let r = crate::runtime::run_with(
                    learner,
                    hal,
                    cfg,
                    &ctl,
                    &mut tee,
                    &mut hooks,
                    offload.as_mut(),
                );
                hooks.1.run_ended();
                r
            };
            let last_ep = report.episodes.last();
            let episode = match last_ep {
                Some(e) if e.end.is_none() => e.index,
                Some(e) => e.index + 1,
                None => start.episode,
            };
            let end = TickEnd {
                next_tick: start.tick + report.ticks,
                episode,
                run_ns: (report.run_seconds * 1e9) as u64,
                save_requested: false,
                learning: start.learning.unwrap_or(cfg.learning),
            };
            let reason = if report.stop == crate::runtime::StopReason::Stopped {
                SaveReason::Signal
            } else {
                SaveReason::Final
            };
            hook.checkpoint_now(&end, learner, offload.as_mut(), reason);
            log.finish(&json!({
                "ticks": report.ticks,
                "final_tick": end.next_tick,
                "stop": format!("{:?}", report.stop),
                "weights_sha256": crate::files::learner_sha256(learner),
                "corrections": learner.stats.corrections,
            }));
            report
        },
    )
}

/// The session part of a run summary: start, checkpoints, log, snapshot cost.
pub fn summary_json(
    start: &StartPoint,
    st: &SessionStats,
    ticks: u64,
    stop: &crate::runtime::StopReason,
) -> Value {
    json!({
        "start": start.json(),
        "final_tick": start.tick + ticks,
        "stop": format!("{stop:?}"),
        "checkpoints_written": st.checkpoints_written,
        "last_checkpoint": st.last_checkpoint.as_ref().map(|p| p.display().to_string()),
        "last_checkpoint_tick": st.last_checkpoint_tick,
        "checkpoint_failures": st.checkpoint_failures,
        "final_checkpoint_failed": st.final_checkpoint_failed,
        "last_checkpoint_error": st.last_checkpoint_error,
        "log_failures": st.log_failures,
        "checkpoint_deferred_ticks": st.checkpoint_deferred,
        "snapshot_us": {
            "count": st.snapshots,
            "max": st.snapshot_max_ns as f64 / 1e3,
            "mean": if st.snapshots > 0 { st.snapshot_total_ns as f64 / st.snapshots as f64 / 1e3 } else { 0.0 },
        },
        "log_records": st.log_records,
        "log_dropped": st.log_dropped,
        "log_segments": st.log_segments,
        "errors": st.errors,
    })
}
