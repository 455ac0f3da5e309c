//! The checkpoint file: everything needed to continue teaching (policy
//! weights, optimiser state and moments, the correction buffer, counters,
//! the learner's RNG state, the session's step and episode counters), in one
//! versioned, checksummed file, written into caller buffers (no allocation).
//!
//! Layout (all integers little-endian):
//! ```text
//! offset size  field
//! 0      8     magic b"DCOACHCK"
//! 8      2     format version (currently 9; 2 added the buffer capacity to the
//!              config, 3 its immediate-update switch, 4 the weight average,
//!              5 the step the mirror twins join the immediate step, 6 the
//!              labels' slack below the bounds, 7 the extra heads, 8 their
//!              turns at driving, 9 the deferred mini-batch steps; versions
//!              4 to 8 still load, without the settings they predate: one
//!              head before 7, the first head always driving before 8,
//!              mini-batch steps taken at once before 9)
//! 10     2     header length (64)
//! 12     24    preset name, UTF-8, NUL padded
//! 36     20    preset shape S, H1, H2, A, K (u32 each)
//! 56     8     payload length L (u64)
//! 64     L     payload:
//!                u32 n, n bytes postcard of (meta, config, optimiser state,
//!                stats, RNG), zero padded to a multiple of 4;
//!                u32 P, then P f32 policy, P f32 Adam m, P f32 Adam v,
//!                P f32 weight average;
//!                u32 len, u64 appended, len pairs of S + A f32 (oldest first);
//!                per extra head in use (config.heads - 1): u64 optimiser
//!                steps, f32 beta1^t, f32 beta2^t, u128 sampler state, then
//!                P f32 policy, Adam m, Adam v, weight average;
//!                u32 1 if the deferred mini-batch steps follow, else 0
//!                (`LearnerConfig::batch_delay`), then: u32 J jobs in
//!                flight, oldest first, each u64 tick drawn, u32 steps and
//!                per head in use P f32 weight change, P f32 Adam m change,
//!                P f32 Adam v change (zero with SGD)
//! 64+L   4     CRC-32 (ISO-HDLC, as zlib) of every byte before it
//! ```
//! Writing is split so the control thread only copies: [`snapshot`] fills
//! header and payload (a few memcpys), [`seal`] adds the CRC (done by the I/O
//! thread). Loading checks length, magic, version, total length, checksum
//! (a damaged file), then the preset (a file of another preset, naming both).

use crate::buffer::Correction;
use crate::frame::{Format, FrameError, CRC32};
use crate::learner::{BatchJob, Learner, LearnerConfig, LearnerStats};
use crate::nn::Mlp;
use crate::optim::OptimizerState;
use core::fmt;
use rand_pcg::Pcg64Mcg;
use serde::{Deserialize, Serialize};

/// The file's first eight bytes.
pub const MAGIC: [u8; 8] = *b"DCOACHCK";
/// The format version this build writes and reads.
pub const FORMAT_VERSION: u16 = 9;
/// The oldest format version this build reads.
pub const OLDEST_VERSION: u16 = 4;
/// Bytes before the payload.
pub const HEADER_LEN: usize = 64;
/// Bytes reserved for the postcard-encoded small state.
const BLOB_MAX: usize = 512;
/// Longest preset name, bytes.
pub const NAME_LEN: usize = 24;

/// The checkpoint's frame ([`crate::frame`]).
pub const FORMAT: Format = Format {
    magic: MAGIC,
    name: "checkpoint",
    damaged_fix: "an interrupted copy or a full disk; an older checkpoint is needed",
    oldest: OLDEST_VERSION,
    newest: FORMAT_VERSION,
};

/// The widest layer (and input) a checkpoint may claim.
pub const MAX_WIDTH: u32 = 1 << 16;
/// The largest correction buffer a checkpoint may claim, pairs.
pub const MAX_BUFFER: u32 = 1 << 24;

/// A preset's identity: name and learner shape.
#[derive(Clone, Copy, PartialEq, Eq)]
pub struct PresetShape {
    name: [u8; NAME_LEN],
    /// Input (state or latent) dimension.
    pub s: u32,
    /// First hidden width.
    pub h1: u32,
    /// Second hidden width.
    pub h2: u32,
    /// Action dimension.
    pub a: u32,
    /// Correction buffer capacity.
    pub k: u32,
}

impl PresetShape {
    /// The shape of `Learner<S, H1, H2, A, K>` under `name` (cut to 24 bytes).
    pub fn of<const S: usize, const H1: usize, const H2: usize, const A: usize, const K: usize>(
        name: &str,
    ) -> Self {
        let mut n = [0u8; NAME_LEN];
        let b = name.as_bytes();
        let len = b.len().min(NAME_LEN);
        n[..len].copy_from_slice(&b[..len]);
        PresetShape {
            name: n,
            s: S as u32,
            h1: H1 as u32,
            h2: H2 as u32,
            a: A as u32,
            k: K as u32,
        }
    }
    /// The preset's name.
    pub fn name(&self) -> &str {
        let end = self.name.iter().position(|b| *b == 0).unwrap_or(NAME_LEN);
        core::str::from_utf8(&self.name[..end]).unwrap_or("?")
    }
    /// Whether a learner of this shape can exist: 1 to [`MAX_DIMS`] action
    /// dimensions, widths 1 to [`MAX_WIDTH`], a buffer up to [`MAX_BUFFER`]
    /// pairs (a checked header can still hold any numbers).
    pub fn possible(&self) -> bool {
        let w = |v: u32| (1..=MAX_WIDTH).contains(&v);
        (1..=crate::mapping::MAX_DIMS as u32).contains(&self.a)
            && w(self.s)
            && w(self.h1)
            && w(self.h2)
            && self.k <= MAX_BUFFER
    }
    /// Policy parameter count.
    pub fn params(&self) -> usize {
        let (s, h1, h2, a) = (
            self.s as usize,
            self.h1 as usize,
            self.h2 as usize,
            self.a as usize,
        );
        s * h1 + h1 + h1 * h2 + h2 + h2 * a + a
    }
}

impl fmt::Debug for PresetShape {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        fmt::Display::fmt(self, f)
    }
}

impl fmt::Display for PresetShape {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "preset \"{}\" (policy {}-{}-{}-{}, buffer K {})",
            self.name(),
            self.s,
            self.h1,
            self.h2,
            self.a,
            self.k
        )
    }
}

/// Session counters stored beside the learner.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub struct CheckpointMeta {
    /// Global control step the session continues from (ticks done so far).
    pub tick: u64,
    /// Episode index the session continues from.
    pub episode: u32,
    /// Seed the session started from.
    pub seed: u64,
    /// Wall-clock time of the snapshot, ms since the Unix epoch (0: unknown).
    pub unix_ms: u64,
    /// Whether learning was enabled (not paused) at the snapshot.
    pub learning: bool,
    /// Times the session was resumed before this snapshot.
    pub resumes: u32,
    /// Sequence number of the checkpoint within its directory.
    pub sequence: u64,
}

/// What a valid checkpoint holds, read without a learner.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CheckpointInfo {
    /// The file's format version ([`OLDEST_VERSION`] to [`FORMAT_VERSION`]).
    pub version: u16,
    /// The preset the file was written for.
    pub preset: PresetShape,
    /// Session counters.
    pub meta: CheckpointMeta,
    /// The learner's settings.
    pub config: LearnerConfig,
    /// The optimiser's step counter and bias-correction products.
    pub optimizer: OptimizerState,
    /// The learner's counters.
    pub stats: LearnerStats,
    /// Pairs in the correction buffer.
    pub buffer_len: usize,
    /// Pairs ever appended to the buffer.
    pub buffer_appended: u64,
    /// Total file length, bytes.
    pub file_len: usize,
    /// Deferred mini-batch steps in flight, if the file holds their state.
    pub deferred_jobs: Option<usize>,
}

/// Why a checkpoint was refused.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum CheckpointError {
    /// The file's frame: its length, magic, version or checksum.
    Frame(FrameError),
    /// The weights (or their average, or the optimiser's moments) hold NaN
    /// or infinities.
    NotFinite,
    /// The header claims a learner that cannot exist (e.g. more action
    /// dimensions than any preset has).
    ImpossibleShape(PresetShape),
    /// A valid checkpoint of another preset.
    PresetMismatch {
        /// Preset in the file.
        file: PresetShape,
        /// Preset of this run.
        expected: PresetShape,
    },
    /// The payload does not parse although the checksum matches (written by
    /// an incompatible build).
    BadPayload,
    /// The file holds more heads than this build's preset has room for.
    TooManyHeads {
        /// Heads in the file.
        found: u8,
        /// Most heads this preset holds.
        max: usize,
    },
}

impl From<FrameError> for CheckpointError {
    fn from(e: FrameError) -> Self {
        CheckpointError::Frame(e)
    }
}

impl fmt::Display for CheckpointError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            CheckpointError::Frame(e) => fmt::Display::fmt(&e.of(&FORMAT), f),
            CheckpointError::PresetMismatch { file, expected } => write!(
                f,
                "checkpoint is for another preset: the file holds {file} but this run uses {expected}; pick a checkpoint directory of this preset or start fresh"
            ),
            CheckpointError::ImpossibleShape(p) => write!(
                f,
                "checkpoint header claims {p}, which no learner can have (action dimensions 1..={}, widths 1..={MAX_WIDTH}); the file is damaged or not a dcoach checkpoint",
                crate::mapping::MAX_DIMS
            ),
            CheckpointError::NotFinite => write!(
                f,
                "checkpoint holds NaN or infinite weights (the session's learning diverged); resume from an older checkpoint (--resume FILE)"
            ),
            CheckpointError::BadPayload => write!(
                f,
                "checkpoint payload is invalid although its checksum matches (written by an incompatible build)"
            ),
            CheckpointError::TooManyHeads { found, max } => write!(
                f,
                "checkpoint holds {found} heads but this preset has room for at most {max}; use the dcoach build that wrote it"
            ),
        }
    }
}

/// Bytes a checkpoint of `Learner<S, H1, H2, A, K, X>` occupies at most.
pub const fn capacity<
    const S: usize,
    const H1: usize,
    const H2: usize,
    const A: usize,
    const K: usize,
    const X: usize,
>() -> usize {
    let p = Mlp::<S, H1, H2, A>::PARAMS;
    HEADER_LEN + 4 + BLOB_MAX + 4 + 16 * p + 4 + 8 + 4 * K * (S + A) + X * head_len(p) + 4 + 4
}

/// Bytes a checkpoint of `Learner<S, H1, H2, A, K, X>` deferring its
/// mini-batch steps by `delay` ticks occupies at most ([`capacity`] and the
/// jobs in flight).
pub const fn capacity_deferred<
    const S: usize,
    const H1: usize,
    const H2: usize,
    const A: usize,
    const K: usize,
    const X: usize,
>(
    delay: u32,
) -> usize {
    let p = Mlp::<S, H1, H2, A>::PARAMS;
    capacity::<S, H1, H2, A, K, X>() + 4 + (delay as usize + 1) * job_len(1 + X, p)
}

/// Payload bytes of one deferred job of `heads` heads of `p` parameters.
const fn job_len(heads: usize, p: usize) -> usize {
    12 + heads * 12 * p
}

/// The deferred mini-batch steps a checkpoint holds: implemented by
/// `offload::Offload`.
pub trait DeferredSteps<
    const S: usize,
    const H1: usize,
    const H2: usize,
    const A: usize,
    const X: usize,
>
{
    /// Runs `f` on every job in flight, oldest first, each computed.
    fn visit(&mut self, f: &mut dyn FnMut(&BatchJob<S, H1, H2, A, X>));
}

/// Payload bytes of one extra head with `p` parameters.
const fn head_len(p: usize) -> usize {
    8 + 4 + 4 + 16 + 16 * p
}

type Blob = (
    CheckpointMeta,
    LearnerConfig,
    OptimizerState,
    LearnerStats,
    // The mini-batch sampler's state (`Pcg64Mcg::state`, always odd).
    u128,
);

/// Format 4's learner settings: [`LearnerConfig`] before `twin_immediate_after`
/// (and format 5's, before `label_low_slack`, without its last field).
#[derive(Deserialize)]
struct LearnerConfigV4 {
    optimizer: crate::optim::OptimizerConfig,
    error_magnitude: f32,
    batch_size: u16,
    buffer_update_interval: u32,
    min_replay: u16,
    buffer_capacity: u32,
    use_buffer: bool,
    action_low: [f32; crate::mapping::MAX_DIMS],
    action_high: [f32; crate::mapping::MAX_DIMS],
    single_step: f32,
    average_ticks: u32,
}

/// Decodes the payload's postcard part of a file of `version`.
fn decode_blob(version: u16, b: &[u8]) -> Result<Blob, CheckpointError> {
    if version == FORMAT_VERSION {
        return postcard::from_bytes(b).map_err(|_| CheckpointError::BadPayload);
    }
    // Postcard writes a struct's fields one after another, so format 5's
    // config reads as format 4's followed by `twin_immediate_after`, format
    // 6's as that followed by `label_low_slack`, format 7's as that followed
    // by `heads`. A field a format predates takes the behaviour it was
    // written with: twins in the immediate step from the start, labels
    // clipped to the bounds, one head.
    fn old<'a, C: Deserialize<'a>>(
        b: &'a [u8],
    ) -> Result<(CheckpointMeta, C, OptimizerState, LearnerStats, u128), CheckpointError> {
        postcard::from_bytes(b).map_err(|_| CheckpointError::BadPayload)
    }
    type Slack = [f32; crate::mapping::MAX_DIMS];
    let no_slack = [0.0; crate::mapping::MAX_DIMS];
    let (meta, (c, twin_immediate_after, label_low_slack, heads, turn_episodes), opt, stats, rng) =
        match version {
            8 => old::<(LearnerConfigV4, u32, Slack, u8, u32)>(b)?,
            7 => {
                let (m, (c, twin, slack, heads), o, st, r) =
                    old::<(LearnerConfigV4, u32, Slack, u8)>(b)?;
                (m, (c, twin, slack, heads, 0), o, st, r)
            }
            6 => {
                let (m, (c, twin, slack), o, st, r) = old::<(LearnerConfigV4, u32, Slack)>(b)?;
                (m, (c, twin, slack, 1, 0), o, st, r)
            }
            5 => {
                let (m, (c, twin), o, st, r) = old::<(LearnerConfigV4, u32)>(b)?;
                (m, (c, twin, no_slack, 1, 0), o, st, r)
            }
            _ => {
                let (m, c, o, st, r) = old::<LearnerConfigV4>(b)?;
                (m, (c, 0, no_slack, 1, 0), o, st, r)
            }
        };
    let config = LearnerConfig {
        optimizer: c.optimizer,
        error_magnitude: c.error_magnitude,
        batch_size: c.batch_size,
        buffer_update_interval: c.buffer_update_interval,
        min_replay: c.min_replay,
        buffer_capacity: c.buffer_capacity,
        use_buffer: c.use_buffer,
        action_low: c.action_low,
        action_high: c.action_high,
        single_step: c.single_step,
        average_ticks: c.average_ticks,
        twin_immediate_after,
        label_low_slack,
        heads,
        // Before format 8 the first head always drove while teaching.
        turn_episodes,
        // Before format 9 the mini-batch steps were taken at once.
        batch_delay: 0,
    };
    Ok((meta, config, opt, stats, rng))
}

struct Writer<'a> {
    out: &'a mut [u8],
    at: usize,
}

impl Writer<'_> {
    fn bytes(&mut self, b: &[u8]) {
        self.out[self.at..self.at + b.len()].copy_from_slice(b);
        self.at += b.len();
    }
    fn u32(&mut self, v: u32) {
        self.bytes(&v.to_le_bytes());
    }
    fn u64(&mut self, v: u64) {
        self.bytes(&v.to_le_bytes());
    }
    fn f32s(&mut self, v: &[f32]) {
        #[cfg(target_endian = "little")]
        self.bytes(bytemuck::cast_slice(v));
        #[cfg(not(target_endian = "little"))]
        for x in v {
            self.bytes(&x.to_le_bytes());
        }
    }
}

struct Reader<'a> {
    b: &'a [u8],
    at: usize,
}

impl<'a> Reader<'a> {
    fn take(&mut self, n: usize) -> Result<&'a [u8], CheckpointError> {
        if self.at + n > self.b.len() {
            return Err(CheckpointError::BadPayload);
        }
        let s = &self.b[self.at..self.at + n];
        self.at += n;
        Ok(s)
    }
    fn u32(&mut self) -> Result<u32, CheckpointError> {
        let s = self.take(4)?;
        Ok(u32::from_le_bytes([s[0], s[1], s[2], s[3]]))
    }
    fn u64(&mut self) -> Result<u64, CheckpointError> {
        let s = self.take(8)?;
        let mut a = [0u8; 8];
        a.copy_from_slice(s);
        Ok(u64::from_le_bytes(a))
    }
    fn f32s(&mut self, out: &mut [f32]) -> Result<(), CheckpointError> {
        let s = self.take(4 * out.len())?;
        for (o, c) in out.iter_mut().zip(s.chunks_exact(4)) {
            *o = f32::from_le_bytes([c[0], c[1], c[2], c[3]]);
        }
        Ok(())
    }
}

/// Copies the learner's whole state and `meta` into `out` (header and
/// payload, no CRC yet); returns the bytes used. Only copies: cheap enough
/// for a control tick. [`seal`] must follow before the bytes are a file.
pub fn snapshot<
    const S: usize,
    const H1: usize,
    const H2: usize,
    const A: usize,
    const K: usize,
    const X: usize,
>(
    learner: &Learner<S, H1, H2, A, K, X>,
    preset: &str,
    meta: &CheckpointMeta,
    out: &mut [u8],
) -> Result<usize, CheckpointError> {
    snapshot_with(learner, None, preset, meta, out)
}

/// [`snapshot`] with the learner's deferred mini-batch steps (waits for the
/// ones in flight; `out` of [`capacity_deferred`] bytes).
pub fn snapshot_with<
    const S: usize,
    const H1: usize,
    const H2: usize,
    const A: usize,
    const K: usize,
    const X: usize,
>(
    learner: &Learner<S, H1, H2, A, K, X>,
    deferred: Option<&mut dyn DeferredSteps<S, H1, H2, A, X>>,
    preset: &str,
    meta: &CheckpointMeta,
    out: &mut [u8],
) -> Result<usize, CheckpointError> {
    let shape = PresetShape::of::<S, H1, H2, A, K>(preset);
    let needed = match deferred {
        Some(_) => capacity_deferred::<S, H1, H2, A, K, X>(learner.cfg.batch_delay),
        None => capacity::<S, H1, H2, A, K, X>(),
    };
    if out.len() < needed {
        return Err(CheckpointError::Frame(FrameError::BufferTooSmall {
            needed,
        }));
    }
    let mut w = Writer { out, at: 0 };
    w.bytes(&MAGIC);
    w.bytes(&FORMAT_VERSION.to_le_bytes());
    w.bytes(&(HEADER_LEN as u16).to_le_bytes());
    w.bytes(&shape.name);
    for d in [shape.s, shape.h1, shape.h2, shape.a, shape.k] {
        w.u32(d);
    }
    w.u64(0); // payload length, filled below
    debug_assert_eq!(w.at, HEADER_LEN);
    let blob: Blob = (
        *meta,
        learner.cfg,
        learner.opt_state,
        learner.stats,
        learner.rng.state(),
    );
    let blob_at = w.at + 4;
    let n = postcard::to_slice(&blob, &mut w.out[blob_at..blob_at + BLOB_MAX])
        .map_err(|_| {
            CheckpointError::Frame(FrameError::BufferTooSmall {
                needed: needed + BLOB_MAX,
            })
        })?
        .len();
    w.u32(n as u32);
    w.at += n;
    let padded = n.next_multiple_of(4);
    w.out[w.at..blob_at + padded].fill(0);
    w.at = blob_at + padded;
    w.u32(Mlp::<S, H1, H2, A>::PARAMS as u32);
    w.f32s(learner.policy.params());
    w.f32s(learner.adam_m.params());
    w.f32s(learner.adam_v.params());
    w.f32s(learner.average.params());
    w.u32(learner.buffer.len() as u32);
    w.u64(learner.buffer.appended);
    for p in learner.buffer.iter_oldest_first() {
        w.f32s(&p.state);
        w.f32s(&p.label);
    }
    for h in &learner.extra[..learner.heads() - 1] {
        w.u64(h.opt_state.steps);
        w.f32s(&[h.opt_state.beta1_pow, h.opt_state.beta2_pow]);
        w.bytes(&h.rng.state().to_le_bytes());
        w.f32s(h.policy.params());
        w.f32s(h.adam_m.params());
        w.f32s(h.adam_v.params());
        w.f32s(h.average.params());
    }
    match deferred {
        None => w.u32(0),
        Some(d) => {
            w.u32(1);
            let jobs_at = w.at;
            w.u32(0);
            let heads = learner.heads();
            let mut jobs = 0u32;
            let limit = learner.cfg.batch_delay as usize + 1;
            let mut room = true;
            d.visit(&mut |job| {
                if jobs as usize == limit {
                    room = false;
                    return;
                }
                jobs += 1;
                w.u64(job.tick);
                w.u32(job.steps as u32);
                for j in 0..heads {
                    let jh = job.head(j);
                    w.f32s(jh.change.params());
                    w.f32s(jh.adam_m.params());
                    w.f32s(jh.adam_v.params());
                }
            });
            if !room {
                return Err(CheckpointError::Frame(FrameError::BufferTooSmall {
                    needed,
                }));
            }
            w.out[jobs_at..jobs_at + 4].copy_from_slice(&jobs.to_le_bytes());
        }
    }
    let payload = (w.at - HEADER_LEN) as u64;
    w.out[56..64].copy_from_slice(&payload.to_le_bytes());
    Ok(w.at)
}

/// Appends the CRC to a [`snapshot`] of `len` bytes in `buf`; returns the
/// file length.
pub fn seal(buf: &mut [u8], len: usize) -> Result<usize, CheckpointError> {
    if buf.len() < len + 4 {
        return Err(CheckpointError::Frame(FrameError::BufferTooSmall {
            needed: len + 4,
        }));
    }
    let crc = CRC32.checksum(&buf[..len]);
    buf[len..len + 4].copy_from_slice(&crc.to_le_bytes());
    Ok(len + 4)
}

/// [`snapshot`] then [`seal`]: a complete checkpoint file in `out`.
pub fn write<
    const S: usize,
    const H1: usize,
    const H2: usize,
    const A: usize,
    const K: usize,
    const X: usize,
>(
    learner: &Learner<S, H1, H2, A, K, X>,
    preset: &str,
    meta: &CheckpointMeta,
    out: &mut [u8],
) -> Result<usize, CheckpointError> {
    let n = snapshot(learner, preset, meta, out)?;
    seal(out, n)
}

fn preset_of(b: &[u8]) -> PresetShape {
    let u = |at: usize| u32::from_le_bytes([b[at], b[at + 1], b[at + 2], b[at + 3]]);
    let mut name = [0u8; NAME_LEN];
    name.copy_from_slice(&b[12..12 + NAME_LEN]);
    PresetShape {
        name,
        s: u(36),
        h1: u(40),
        h2: u(44),
        a: u(48),
        k: u(52),
    }
}

/// Checks a checkpoint (length, magic, version, checksum) and reads what it
/// holds, without a learner.
pub fn inspect(bytes: &[u8]) -> Result<CheckpointInfo, CheckpointError> {
    let version = FORMAT.version(bytes, HEADER_LEN + 4)?;
    let mut l = [0u8; 8];
    l.copy_from_slice(&bytes[56..64]);
    let payload = u64::from_le_bytes(l);
    let expected = (HEADER_LEN as u64)
        .saturating_add(payload)
        .saturating_add(4)
        .min(usize::MAX as u64) as usize;
    FORMAT.check_sealed(bytes, expected)?;
    let e = expected - 4;
    let preset = preset_of(bytes);
    if !preset.possible() {
        return Err(CheckpointError::ImpossibleShape(preset));
    }
    let mut r = Reader {
        b: &bytes[..e],
        at: HEADER_LEN,
    };
    let n = r.u32()? as usize;
    let blob = r.take(n)?;
    let (meta, config, optimizer, stats, _rng) = decode_blob(version, blob)?;

    r.take(n.next_multiple_of(4) - n)?;
    let p = r.u32()? as usize;
    if p != preset.params() {
        return Err(CheckpointError::BadPayload);
    }
    let arrays = r.take(16 * p)?;
    // Weights, average and optimiser moments: a diverged run's NaN must not
    // be resumed into motor commands.
    if arrays
        .chunks_exact(4)
        .any(|c| !f32::from_le_bytes([c[0], c[1], c[2], c[3]]).is_finite())
    {
        return Err(CheckpointError::NotFinite);
    }
    let buffer_len = r.u32()? as usize;
    let buffer_appended = r.u64()?;
    let pair = 4 * (preset.s as usize + preset.a as usize);
    let extra = config.heads.max(1) as usize - 1;
    let before = buffer_len * pair + extra * head_len(p);
    if buffer_len > preset.k as usize || r.b.len() - r.at < before {
        return Err(CheckpointError::BadPayload);
    }
    r.take(before)?;
    let deferred_jobs = if version < 9 {
        None
    } else {
        match r.u32()? {
            0 => None,
            1 => {
                let jobs = r.u32()? as usize;
                if jobs > config.batch_delay as usize + 1
                    || (r.b.len() - r.at) as u64 != jobs as u64 * job_len(extra + 1, p) as u64
                {
                    return Err(CheckpointError::BadPayload);
                }
                r.at = r.b.len();
                Some(jobs)
            }
            _ => return Err(CheckpointError::BadPayload),
        }
    };
    if r.at != r.b.len() {
        return Err(CheckpointError::BadPayload);
    }
    Ok(CheckpointInfo {
        version,
        preset,
        meta,
        config,
        optimizer,
        stats,
        buffer_len,
        buffer_appended,
        file_len: bytes.len(),
        deferred_jobs,
    })
}

/// Offset of the first of the four parameter arrays in a valid checkpoint.
fn params_at(bytes: &[u8]) -> usize {
    let n = u32::from_le_bytes([
        bytes[HEADER_LEN],
        bytes[HEADER_LEN + 1],
        bytes[HEADER_LEN + 2],
        bytes[HEADER_LEN + 3],
    ]) as usize;
    HEADER_LEN + 4 + n.next_multiple_of(4) + 4
}

/// The policy parameters of a valid checkpoint (`out` sized to the preset's
/// parameter count), e.g. to compare with a replay.
pub fn read_policy(bytes: &[u8], out: &mut [f32]) -> Result<(), CheckpointError> {
    let info = inspect(bytes)?;
    if out.len() != info.preset.params() {
        return Err(CheckpointError::BadPayload);
    }
    let mut r = Reader {
        b: bytes,
        at: params_at(bytes),
    };
    r.f32s(out)
}

/// Restores `learner` from a checkpoint of preset `preset`; returns the
/// session counters. The learner is only changed when the file is valid and
/// of this preset.
pub fn restore<
    const S: usize,
    const H1: usize,
    const H2: usize,
    const A: usize,
    const K: usize,
    const X: usize,
>(
    bytes: &[u8],
    preset: &str,
    learner: &mut Learner<S, H1, H2, A, K, X>,
) -> Result<CheckpointMeta, CheckpointError> {
    let info = inspect(bytes)?;
    let expected = PresetShape::of::<S, H1, H2, A, K>(preset);
    if info.preset != expected {
        return Err(CheckpointError::PresetMismatch {
            file: info.preset,
            expected,
        });
    }
    if info.config.heads as usize > Learner::<S, H1, H2, A, K, X>::MAX_HEADS {
        return Err(CheckpointError::TooManyHeads {
            found: info.config.heads,
            max: Learner::<S, H1, H2, A, K, X>::MAX_HEADS,
        });
    }
    let n = u32::from_le_bytes([
        bytes[HEADER_LEN],
        bytes[HEADER_LEN + 1],
        bytes[HEADER_LEN + 2],
        bytes[HEADER_LEN + 3],
    ]) as usize;
    let version = u16::from_le_bytes([bytes[8], bytes[9]]);
    let (_, _, _, _, rng) = decode_blob(version, &bytes[HEADER_LEN + 4..HEADER_LEN + 4 + n])?;
    let mut r = Reader {
        b: &bytes[..bytes.len() - 4],
        at: params_at(bytes),
    };
    r.f32s(learner.policy.params_mut())?;
    r.f32s(learner.adam_m.params_mut())?;
    r.f32s(learner.adam_v.params_mut())?;
    r.f32s(learner.average.params_mut())?;
    let len = r.u32()? as usize;
    let appended = r.u64()?;
    learner.cfg = Learner::<S, H1, H2, A, K, X>::fitted(info.config);
    learner
        .buffer
        .set_capacity(learner.cfg.buffer_capacity as usize);
    learner.opt_state = info.optimizer;
    learner.stats = info.stats;
    learner.rng = Pcg64Mcg::new(rng);
    struct Pairs<'r, 'b, const S: usize, const A: usize> {
        r: &'r mut Reader<'b>,
        left: usize,
    }
    impl<const S: usize, const A: usize> Iterator for Pairs<'_, '_, S, A> {
        type Item = Correction<S, A>;
        fn next(&mut self) -> Option<Self::Item> {
            if self.left == 0 {
                return None;
            }
            self.left -= 1;
            let mut c = Correction {
                state: [0.0; S],
                label: [0.0; A],
            };
            // Lengths were checked by `inspect`.
            let _ = self.r.f32s(&mut c.state);
            let _ = self.r.f32s(&mut c.label);
            Some(c)
        }
        fn size_hint(&self) -> (usize, Option<usize>) {
            (self.left, Some(self.left))
        }
    }
    impl<const S: usize, const A: usize> ExactSizeIterator for Pairs<'_, '_, S, A> {}
    learner.buffer.restore(
        Pairs::<S, A> {
            r: &mut r,
            left: len,
        },
        appended,
    );
    for h in learner.extra[..info.config.heads.max(1) as usize - 1].iter_mut() {
        let steps = r.u64()?;
        let mut pows = [0.0f32; 2];
        r.f32s(&mut pows)?;
        let mut st = [0u8; 16];
        st.copy_from_slice(r.take(16)?);
        h.opt_state = OptimizerState {
            steps,
            beta1_pow: pows[0],
            beta2_pow: pows[1],
        };
        h.rng = Pcg64Mcg::new(u128::from_le_bytes(st));
        r.f32s(h.policy.params_mut())?;
        r.f32s(h.adam_m.params_mut())?;
        r.f32s(h.adam_v.params_mut())?;
        r.f32s(h.average.params_mut())?;
    }
    Ok(info.meta)
}

/// Reads deferred job `k` (0: the oldest in flight) of a valid checkpoint
/// holding `jobs` of them (`CheckpointInfo::deferred_jobs`) for `heads`
/// heads into `job`, computed: tick, steps and the changes.
pub fn read_deferred_job<
    const S: usize,
    const H1: usize,
    const H2: usize,
    const A: usize,
    const X: usize,
>(
    bytes: &[u8],
    jobs: usize,
    heads: usize,
    k: usize,
    job: &mut BatchJob<S, H1, H2, A, X>,
) -> Result<(), CheckpointError> {
    let len = job_len(heads, Mlp::<S, H1, H2, A>::PARAMS);
    let end = bytes
        .len()
        .checked_sub(4)
        .ok_or(CheckpointError::BadPayload)?;
    let first = end
        .checked_sub(jobs * len)
        .filter(|_| k < jobs && heads <= 1 + X)
        .ok_or(CheckpointError::BadPayload)?;
    let mut r = Reader {
        b: &bytes[..end],
        at: first + k * len,
    };
    job.tick = r.u64()?;
    job.steps = match r.u32()? {
        n @ 1..=2 => n as u8,
        _ => return Err(CheckpointError::BadPayload),
    };
    job.heads = heads as u8;
    for j in 0..heads {
        let jh = job.head_mut(j);
        r.f32s(jh.change.params_mut())?;
        r.f32s(jh.adam_m.params_mut())?;
        r.f32s(jh.adam_v.params_mut())?;
    }
    job.computed = true;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::preset::cartpole;

    /// The preset with the weight average on, so that it is carried too.
    fn averaged() -> LearnerConfig {
        let mut c = cartpole::config();
        c.average_ticks = 50;
        c
    }

    fn taught(seed: u64, steps: u64) -> cartpole::Learner {
        taught_with(averaged(), seed, steps)
    }

    fn taught_with(cfg: LearnerConfig, seed: u64, steps: u64) -> cartpole::Learner {
        let mut l = cartpole::Learner::new(cfg, seed);
        let mut s = [0.1f32, -0.2, 0.05, 0.3];
        for t in 0..steps {
            let mut a = [0.0];
            l.act(&s, &mut a);
            let h = [if t % 3 == 0 { 1.0 } else { 0.0 }];
            l.learn(t, &s, &a, &h);
            s = [s[1], s[2], s[3], -s[0] * 0.9 + 0.01];
        }
        l
    }

    /// Both learners act and learn on the same states and corrections for
    /// the ticks `ticks`; every step's outcome must be the same.
    fn learn_in_step(
        a: &mut cartpole::Learner,
        b: &mut cartpole::Learner,
        ticks: core::ops::Range<u64>,
    ) {
        for t in ticks {
            let s = [t as f32 * 1e-3, 0.1, -0.1, 0.2];
            let h = [if t % 2 == 0 { -1.0 } else { 0.0 }];
            let (mut xa, mut xb) = ([0.0], [0.0]);
            a.act(&s, &mut xa);
            b.act(&s, &mut xb);
            assert_eq!(a.learn(t, &s, &xa, &h), b.learn(t, &s, &xb, &h));
        }
    }

    /// `bytes` (a format 9 file of one head, no turns, no deferred steps)
    /// rewritten as format `version` (4 to 8) wrote it: the config without
    /// `batch_delay` and the payload without the deferred steps' flag (and,
    /// before 8, without `turn_episodes`; before 7, without `heads`; before 6,
    /// without `label_low_slack`; for 4, without `twin_immediate_after`),
    /// that version, lengths and CRC redone.
    #[cfg(feature = "std")]
    fn as_format(bytes: &[u8], version: u16) -> std::vec::Vec<u8> {
        let n = u32::from_le_bytes(bytes[HEADER_LEN..HEADER_LEN + 4].try_into().unwrap()) as usize;
        let (meta, c, opt, stats, rng): Blob =
            postcard::from_bytes(&bytes[HEADER_LEN + 4..HEADER_LEN + 4 + n]).unwrap();
        assert_eq!((c.heads, c.turn_episodes, c.batch_delay), (1, 0, 0));
        // Postcard writes a tuple's fields one after another: the config's
        // last field, `batch_delay`, is a varint (0: one zero byte), before
        // it `turn_episodes`, a varint too; before that `heads`, one byte (1); before that `label_low_slack`,
        // eight f32 zeros, 32 zero bytes; before that
        // `twin_immediate_after`, a varint (0: one zero byte).
        let mut zeros = 0;
        if version <= 5 {
            assert_eq!(c.label_low_slack, [0.0; crate::mapping::MAX_DIMS]);
            zeros += 32;
        }
        if version == 4 {
            assert_eq!(c.twin_immediate_after, 0);
            zeros += 1;
        }
        let mut tmp = [0u8; BLOB_MAX];
        let full = postcard::to_slice(&(meta, c), &mut tmp).unwrap().len();
        assert_eq!(
            (tmp[full - 3], tmp[full - 2], tmp[full - 1]),
            (1, 0, 0),
            "heads, turn_episodes, batch_delay"
        );
        let end = match version {
            8 => full - 1,
            7 => full - 2,
            _ => full - 3,
        };
        let head = end - zeros;
        assert!(tmp[head..end].iter().all(|b| *b == 0));
        let tail = postcard::to_slice(&(opt, stats, rng), &mut tmp[head..])
            .unwrap()
            .len();
        let blob = &tmp[..head + tail];
        let mut out = bytes[..HEADER_LEN].to_vec();
        out[8..10].copy_from_slice(&version.to_le_bytes());
        out.extend_from_slice(&(blob.len() as u32).to_le_bytes());
        out.extend_from_slice(blob);
        out.resize(out.len().next_multiple_of(4), 0);
        // Without the deferred steps' flag (none: a u32 0) before the CRC.
        assert_eq!(bytes[bytes.len() - 8..bytes.len() - 4], [0; 4]);
        out.extend_from_slice(&bytes[HEADER_LEN + 4 + n.next_multiple_of(4)..bytes.len() - 8]);
        let payload = (out.len() - HEADER_LEN) as u64;
        out[56..64].copy_from_slice(&payload.to_le_bytes());
        let crc = CRC32.checksum(&out);
        out.extend_from_slice(&crc.to_le_bytes());
        out
    }

    #[cfg(feature = "std")]
    #[test]
    fn format_4_to_8_checkpoints_still_load_and_continue_alike() {
        for (version, twin) in [(4u16, 0u32), (5, 7), (6, 7), (7, 7), (8, 7)] {
            let mut a = taught(3, 400);
            let mut c = a.cfg;
            c.twin_immediate_after = twin;
            a.set_config(c);
            let meta = CheckpointMeta {
                tick: 400,
                seed: 3,
                ..Default::default()
            };
            let mut buf = [0u8; capacity::<4, 64, 64, 1, 200, 0>()];
            let n = write(&a, "cartpole", &meta, &mut buf).unwrap();
            let old = as_format(&buf[..n], version);
            assert_eq!(u16::from_le_bytes([old[8], old[9]]), version);
            assert!(old.len() <= n, "fields fewer");
            let info = inspect(&old).unwrap();
            assert_eq!(info.config, a.cfg, "version {version}");
            let mut b = cartpole::Learner::new(cartpole::config(), 99);
            assert_eq!(restore(&old, "cartpole", &mut b).unwrap(), meta);
            assert_eq!(b.cfg.twin_immediate_after, twin);
            assert_eq!(b.cfg.label_low_slack, [0.0; crate::mapping::MAX_DIMS]);
            learn_in_step(&mut a, &mut b, 400..500);
            assert_eq!(a.policy.params(), b.policy.params());
            // Versions before 4 are refused by name.
            let mut older = old.clone();
            older[8..10].copy_from_slice(&3u16.to_le_bytes());
            let e = inspect(&older).unwrap_err();
            assert_eq!(
                e,
                CheckpointError::Frame(FrameError::UnsupportedVersion { found: 3 })
            );
            assert!(e.to_string().contains("versions 4 to 9"), "{e}");
        }
    }

    #[test]
    fn the_extra_heads_are_carried_and_a_learner_without_room_refuses_them() {
        type Three = Learner<4, 64, 64, 1, 200, 2>;
        let mut c = averaged();
        c.heads = 2;
        // They take turns driving (an episode every 50 steps here), and go on
        // taking them after the resume.
        c.turn_episodes = 1;
        let mut a = Box::new(Three::new(c, 3));
        let step = |l: &mut Three, t: u64| {
            let s = [t as f32 * 1e-3, 0.1, -0.1, 0.2];
            let h = [if t.is_multiple_of(2) { -1.0 } else { 0.0 }];
            let mut x = [0.0];
            l.act_turn(t / 50, &s, &mut x);
            l.learn(t, &s, &x, &h)
        };
        for t in 0..300 {
            step(&mut a, t);
        }
        let meta = CheckpointMeta {
            tick: 300,
            seed: 3,
            ..Default::default()
        };
        let mut buf = std::vec![0u8; capacity::<4, 64, 64, 1, 200, 2>()];
        let n = write(&*a, "cartpole", &meta, &mut buf).unwrap();
        // One head more than a one-head file: its state and four arrays.
        let mut one = Box::new(Three::new(averaged(), 3));
        for t in 0..300 {
            step(&mut one, t);
        }
        let mut b1 = std::vec![0u8; capacity::<4, 64, 64, 1, 200, 2>()];
        let n1 = write(&*one, "cartpole", &meta, &mut b1).unwrap();
        assert_eq!(n - n1, head_len(cartpole::Policy::PARAMS));
        let info = inspect(&buf[..n]).unwrap();
        assert_eq!((info.config.heads, info.config.turn_episodes), (2, 1));
        let mut b = Box::new(Three::new(averaged(), 99));
        assert_eq!(restore(&buf[..n], "cartpole", &mut *b).unwrap(), meta);
        assert_eq!(b.heads(), 2);
        assert_eq!(a.extra[0].policy.params(), b.extra[0].policy.params());
        for t in 300..500 {
            assert_eq!(step(&mut a, t), step(&mut b, t));
        }
        assert_eq!(a.policy.params(), b.policy.params());
        assert_eq!(a.extra[0].policy.params(), b.extra[0].policy.params());
        assert_eq!(a.extra[0].average.params(), b.extra[0].average.params());
        assert_ne!(a.extra[0].policy.params(), a.policy.params());
        // A damaged extra head is caught by the checksum.
        let mut bad = buf[..n].to_vec();
        bad[n - 100] ^= 1;
        assert!(matches!(
            inspect(&bad),
            Err(CheckpointError::Frame(FrameError::Checksum { .. }))
        ));
        // More heads asked for than the type holds: it uses (and records)
        // all it holds, and its checkpoint reads back.
        let mut nine = averaged();
        nine.heads = 9;
        let mut all = Box::new(Three::new(nine, 3));
        assert_eq!((all.heads(), all.config().heads), (3, 3));
        for t in 0..50 {
            step(&mut all, t);
        }
        let n3 = write(&*all, "cartpole", &meta, &mut b1).unwrap();
        assert_eq!(inspect(&b1[..n3]).unwrap().config.heads, 3);
        let mut back = Box::new(Three::new(averaged(), 99));
        restore(&b1[..n3], "cartpole", &mut *back).unwrap();
        assert_eq!(back.heads(), 3);
        assert_eq!(back.extra[1].policy.params(), all.extra[1].policy.params());
        // A learner with room for one head refuses the file by name.
        let mut plain = cartpole::Learner::new(cartpole::config(), 1);
        let e = restore(&buf[..n], "cartpole", &mut plain).unwrap_err();
        assert_eq!(e, CheckpointError::TooManyHeads { found: 2, max: 1 });
        assert!(e.to_string().contains("2 heads"), "{e}");
    }

    #[test]
    fn round_trip_continues_bit_for_bit() {
        // Wraps the 200-pair ring (600 steps, 200 corrections).
        let mut a = taught(3, 700);
        let meta = CheckpointMeta {
            tick: 700,
            episode: 4,
            seed: 3,
            ..Default::default()
        };
        let mut buf = [0u8; capacity::<4, 64, 64, 1, 200, 0>()];
        let n = write(&a, "cartpole", &meta, &mut buf).unwrap();
        let mut b = cartpole::Learner::new(cartpole::config(), 99);
        assert_eq!(restore(&buf[..n], "cartpole", &mut b).unwrap(), meta);
        assert_eq!(b.cfg, a.cfg);
        assert_eq!(a.policy.params(), b.policy.params());
        assert_eq!(a.average.params(), b.average.params());
        assert_ne!(a.average.params(), a.policy.params());
        learn_in_step(&mut a, &mut b, 700..900);
        assert_eq!(a.policy.params(), b.policy.params());
        assert_eq!(a.deployed().params(), b.deployed().params());
        assert_eq!(a.stats, b.stats);
    }

    #[test]
    fn a_sealed_header_claiming_an_impossible_shape_is_refused_not_a_panic() {
        // Consistent in every length (8-8-248-9 has cartpole's 4545
        // parameters; the buffer is empty) and resealed: only the action
        // count (9 > MAX_DIMS) is impossible.
        let l = taught(1, 0);
        let mut buf = [0u8; capacity::<4, 64, 64, 1, 200, 0>()];
        let n = write(&l, "cartpole", &CheckpointMeta::default(), &mut buf).unwrap();
        for (at, v) in [(36, 8u32), (40, 8), (44, 248), (48, 9)] {
            buf[at..at + 4].copy_from_slice(&v.to_le_bytes());
        }
        crate::frame::seal(&mut buf, n - 4);
        let e = inspect(&buf[..n]).unwrap_err();
        assert!(
            matches!(e, CheckpointError::ImpossibleShape(p) if p.a == 9),
            "{e:?}"
        );
        assert!(e.to_string().contains("action dimensions 1..=8"), "{e}");
        let mut p = vec![0f32; 4545];
        assert!(read_policy(&buf[..n], &mut p).is_err());
        // The same file with a possible shape passes.
        buf[48..52].copy_from_slice(&1u32.to_le_bytes());
        buf[44..48].copy_from_slice(&64u32.to_le_bytes());
        buf[36..44].copy_from_slice(&[4, 0, 0, 0, 64, 0, 0, 0]);
        crate::frame::seal(&mut buf, n - 4);
        assert!(inspect(&buf[..n]).is_ok());
        // A NaN weight, resealed: refused.
        let at = params_at(&buf[..n]) + 4 * 7;
        buf[at..at + 4].copy_from_slice(&f32::NAN.to_le_bytes());
        crate::frame::seal(&mut buf, n - 4);
        assert_eq!(inspect(&buf[..n]).unwrap_err(), CheckpointError::NotFinite);
        let mut l2 = cartpole::Learner::new(cartpole::config(), 3);
        assert!(restore(&buf[..n], "cartpole", &mut l2).is_err());
    }

    #[test]
    fn the_label_slack_is_carried() {
        let mut c = averaged();
        c.label_low_slack[0] = 0.25;
        let mut a = taught_with(c, 4, 300);
        let meta = CheckpointMeta::default();
        let mut buf = [0u8; capacity::<4, 64, 64, 1, 200, 0>()];
        let n = write(&a, "cartpole", &meta, &mut buf).unwrap();
        assert_eq!(inspect(&buf[..n]).unwrap().config.label_low_slack[0], 0.25);
        let mut b = cartpole::Learner::new(cartpole::config(), 99);
        restore(&buf[..n], "cartpole", &mut b).unwrap();
        assert_eq!(b.cfg, a.cfg);
        learn_in_step(&mut a, &mut b, 300..400);
        assert_eq!(a.policy.params(), b.policy.params());
    }

    #[test]
    fn damage_and_other_presets_are_refused() {
        let l = taught(1, 50);
        let mut buf = [0u8; capacity::<4, 64, 64, 1, 200, 0>()];
        let n = write(&l, "cartpole", &CheckpointMeta::default(), &mut buf).unwrap();
        let mut fresh = cartpole::Learner::new(cartpole::config(), 5);
        let before = *fresh.policy.params().first().unwrap();
        assert!(matches!(
            restore(&buf[..n - 10], "cartpole", &mut fresh),
            Err(CheckpointError::Frame(FrameError::Truncated { .. }))
        ));
        let mut flipped = buf;
        flipped[n / 2] ^= 0x10;
        assert!(matches!(
            restore(&flipped[..n], "cartpole", &mut fresh),
            Err(CheckpointError::Frame(FrameError::Checksum { .. }))
        ));
        let err = restore(&buf[..n], "cartpole-x", &mut fresh).unwrap_err();
        assert!(matches!(err, CheckpointError::PresetMismatch { .. }));
        let mut other = crate::learner::Learner::<4, 32, 32, 1, 200>::new(cartpole::config(), 1);
        let err = restore(&buf[..n], "cartpole", &mut other).unwrap_err();
        match err {
            CheckpointError::PresetMismatch { file, expected } => {
                assert_eq!((file.h1, expected.h1), (64, 32));
            }
            e => panic!("{e:?}"),
        }
        assert_eq!(*fresh.policy.params().first().unwrap(), before);
    }
}
