//! The session log: every tick's inputs and outputs as compact framed
//! records, plus the session's seeds and configuration, in size-bounded
//! segment files.
//!
//! A segment file is a 24-byte header then records:
//! ```text
//! header: magic b"DCOACHLG", u16 version (3), u16 0, u32 segment index, u64 session id
//! record: u32 n, u8 kind, n-1 payload bytes, u32 CRC-32 of kind and payload
//! ```
//! Kinds: 1 start (JSON: preset, shape, seed, learner and run settings, the
//! checkpoint resumed from), 2 tick (binary, below), 3 episode (binary),
//! 4 checkpoint written (JSON), 5 end (JSON: ticks, final weights SHA-256),
//! 6 records dropped (u64 count), 7 teacher-free score (JSON: tick, minute,
//! the policy's results alone; format 3). Every segment starts with a start record,
//! so each file describes itself. A record cut short by a crash ends the
//! file; everything before it reads.
//!
//! Tick payload, little-endian: `t u64, deadline_ns u64, stamp_ns u64,
//! sequence u32, held u32, events u16, flags u16 (1 learning, 2 sensing
//! failed, 4 emergency stop, 8 corrected), updates u8, end u8 (0 none,
//! 1 failed, 2 time limit, 3 completed, 4 teacher), reward f64,
//! prev_work_ns u64, S u16, A u16, S f32 state, A f32 action, A f32 h`,
//! then, when flag 16 (twin) is set, `S f32 twin state, A f32 twin sign`:
//! the mirrored observation the learner also learnt the correction from
//! (format 2; format 1 logs have no twins and still read).

use crate::frame::{Format, CRC32};
use crate::runtime::{EpisodeRecord, TickRecord};
use dcoach_hw::EpisodeEnd;
use serde_json::Value;
use std::path::{Path, PathBuf};

/// The segment file's first eight bytes.
pub const MAGIC: [u8; 8] = *b"DCOACHLG";
/// The format version this build writes and reads.
pub const FORMAT_VERSION: u16 = 3;
/// The oldest format version this build reads.
pub const OLDEST_VERSION: u16 = 1;
/// Bytes of the segment header.
pub const HEADER_LEN: usize = 24;

/// Record kinds.
pub mod kind {
    /// Session start (JSON).
    pub const START: u8 = 1;
    /// One tick (binary).
    pub const TICK: u8 = 2;
    /// One episode (binary).
    pub const EPISODE: u8 = 3;
    /// A checkpoint was written (JSON).
    pub const CHECKPOINT: u8 = 4;
    /// Session end (JSON).
    pub const END: u8 = 5;
    /// Records dropped because the queue was full (u64).
    pub const DROPPED: u8 = 6;
    /// A teacher-free score of the policy during a desk run (JSON, format 3).
    pub const SCORE: u8 = 7;
}

/// The session log's frame ([`crate::frame`]): a segment's header; each
/// record carries its own CRC-32.
pub const FORMAT: Format = Format {
    magic: MAGIC,
    name: "session log",
    damaged_fix: "the segment was cut short; the records before the damage still read",
    oldest: OLDEST_VERSION,
    newest: FORMAT_VERSION,
};

/// Flag bits of a tick record.
pub mod flags {
    /// Learning was enabled.
    pub const LEARNING: u16 = 1;
    /// Sensing failed.
    pub const SENSE_FAILED: u16 = 2;
    /// The emergency stop held the motors.
    pub const ESTOPPED: u16 = 4;
    /// The learner received a correction.
    pub const CORRECTED: u16 = 8;
    /// The record carries a mirror twin of the state.
    pub const TWIN: u16 = 16;
}

fn end_code(e: Option<EpisodeEnd>) -> u8 {
    match e {
        None => 0,
        Some(EpisodeEnd::Failed) => 1,
        Some(EpisodeEnd::TimeLimit) => 2,
        Some(EpisodeEnd::Completed) => 3,
        Some(EpisodeEnd::Teacher) => 4,
    }
}

fn end_of(c: u8) -> Option<EpisodeEnd> {
    match c {
        1 => Some(EpisodeEnd::Failed),
        2 => Some(EpisodeEnd::TimeLimit),
        3 => Some(EpisodeEnd::Completed),
        4 => Some(EpisodeEnd::Teacher),
        _ => None,
    }
}

/// The name of an episode end as logs and exports spell it.
pub fn end_name(e: Option<EpisodeEnd>) -> &'static str {
    match e {
        Some(EpisodeEnd::Failed) => "failed",
        Some(EpisodeEnd::TimeLimit) => "time_limit",
        Some(EpisodeEnd::Completed) => "completed",
        Some(EpisodeEnd::Teacher) => "teacher",
        None => "run_end",
    }
}

/// A tick as the control thread queues it: fixed size, no allocation.
#[derive(Debug, Clone, Copy)]
pub struct TickRow<const S: usize, const A: usize> {
    /// Global step.
    pub t: u64,
    /// Scheduled time, ns.
    pub deadline_ns: u64,
    /// Observation time, ns.
    pub stamp_ns: u64,
    /// Observation sequence number.
    pub sequence: u32,
    /// Held teacher signals.
    pub held: u32,
    /// Control events.
    pub events: u16,
    /// [`flags`] bits.
    pub flags: u16,
    /// Gradient steps taken.
    pub updates: u8,
    /// Episode end code.
    pub end: u8,
    /// Reward.
    pub reward: f64,
    /// Work time of the previous tick, ns.
    pub prev_work_ns: u64,
    /// The learner's input.
    pub state: [f32; S],
    /// The executed action.
    pub action: [f32; A],
    /// The correction.
    pub h: [f32; A],
    /// The mirror twin the learner also learnt from, and its label sign.
    pub twin: Option<([f32; S], [f32; A])>,
}

impl<const S: usize, const A: usize> TickRow<S, A> {
    /// Copies a runtime record (no allocation).
    pub fn from_record(r: &TickRecord<'_>) -> Self {
        let mut row = TickRow {
            t: r.t,
            deadline_ns: r.deadline.0,
            stamp_ns: r.stamp.time.0,
            sequence: r.stamp.sequence,
            held: r.held,
            events: r.events.0,
            flags: (if r.learning { flags::LEARNING } else { 0 })
                | (if r.sense_failed {
                    flags::SENSE_FAILED
                } else {
                    0
                })
                | (if r.estopped { flags::ESTOPPED } else { 0 })
                | (if r.learn.corrected {
                    flags::CORRECTED
                } else {
                    0
                })
                | (if r.twin.is_some() { flags::TWIN } else { 0 }),
            updates: r.learn.updates,
            end: end_code(r.end),
            reward: r.reward,
            prev_work_ns: r.prev_work_ns,
            state: [0.0; S],
            action: [0.0; A],
            h: [0.0; A],
            twin: r.twin.map(|(ts, m)| {
                (
                    core::array::from_fn(|i| ts[i]),
                    core::array::from_fn(|d| m[d]),
                )
            }),
        };
        row.state.copy_from_slice(&r.state[..S]);
        row.action.copy_from_slice(&r.action[..A]);
        row.h.copy_from_slice(&r.h[..A]);
        row
    }

    /// Appends the record payload (without framing) to `out`.
    pub fn encode(&self, out: &mut Vec<u8>) {
        out.extend_from_slice(&self.t.to_le_bytes());
        out.extend_from_slice(&self.deadline_ns.to_le_bytes());
        out.extend_from_slice(&self.stamp_ns.to_le_bytes());
        out.extend_from_slice(&self.sequence.to_le_bytes());
        out.extend_from_slice(&self.held.to_le_bytes());
        out.extend_from_slice(&self.events.to_le_bytes());
        out.extend_from_slice(&self.flags.to_le_bytes());
        out.push(self.updates);
        out.push(self.end);
        out.extend_from_slice(&self.reward.to_le_bytes());
        out.extend_from_slice(&self.prev_work_ns.to_le_bytes());
        out.extend_from_slice(&(S as u16).to_le_bytes());
        out.extend_from_slice(&(A as u16).to_le_bytes());
        for v in self.state.iter().chain(&self.action).chain(&self.h) {
            out.extend_from_slice(&v.to_le_bytes());
        }
        if let Some((ts, m)) = &self.twin {
            for v in ts.iter().chain(m) {
                out.extend_from_slice(&v.to_le_bytes());
            }
        }
    }
}

/// A tick read back from a log.
#[derive(Debug, Clone, PartialEq)]
pub struct LoggedTick {
    /// Global step.
    pub t: u64,
    /// Scheduled time, ns.
    pub deadline_ns: u64,
    /// Observation time, ns.
    pub stamp_ns: u64,
    /// Observation sequence number.
    pub sequence: u32,
    /// Held teacher signals.
    pub held: u32,
    /// Control events.
    pub events: u16,
    /// [`flags`] bits.
    pub flags: u16,
    /// Gradient steps taken.
    pub updates: u8,
    /// How the episode ended with this tick.
    pub end: Option<EpisodeEnd>,
    /// Reward.
    pub reward: f64,
    /// Work time of the previous tick, ns.
    pub prev_work_ns: u64,
    /// The learner's input.
    pub state: Vec<f32>,
    /// The executed action.
    pub action: Vec<f32>,
    /// The correction.
    pub h: Vec<f32>,
    /// The mirror twin of the state and its label sign, if the learner had one.
    pub twin: Option<(Vec<f32>, Vec<f32>)>,
}

impl LoggedTick {
    /// The policy computed the action this tick.
    pub fn acted(&self) -> bool {
        self.flags & (flags::SENSE_FAILED | flags::ESTOPPED) == 0
    }
    /// The learner ran this tick (Algorithm 1's step).
    pub fn learned(&self) -> bool {
        self.acted() && self.flags & flags::LEARNING != 0
    }
}

/// Appends the binary episode payload to `out`.
pub fn encode_episode(e: &EpisodeRecord, out: &mut Vec<u8>) {
    out.extend_from_slice(&e.index.to_le_bytes());
    out.extend_from_slice(&e.ret.to_le_bytes());
    out.extend_from_slice(&e.steps.to_le_bytes());
    out.extend_from_slice(&e.corrections.to_le_bytes());
    out.extend_from_slice(&e.end_minute.to_le_bytes());
    out.push(end_code(e.end));
    out.extend_from_slice(&e.progress.to_le_bytes());
}

/// Frames one record: length, kind, payload, CRC.
pub fn frame(kind: u8, payload: &[u8], out: &mut Vec<u8>) {
    out.extend_from_slice(&(payload.len() as u32 + 1).to_le_bytes());
    let start = out.len();
    out.push(kind);
    out.extend_from_slice(payload);
    let crc = CRC32.checksum(&out[start..]);
    out.extend_from_slice(&crc.to_le_bytes());
}

/// The segment header bytes.
pub fn segment_header(segment: u32, session: u64) -> [u8; HEADER_LEN] {
    let mut h = [0u8; HEADER_LEN];
    FORMAT.put_header(&mut h);
    h[12..16].copy_from_slice(&segment.to_le_bytes());
    h[16..24].copy_from_slice(&session.to_le_bytes());
    h
}

/// One record read back.
#[derive(Debug, Clone, PartialEq)]
pub enum LogEntry {
    /// Session start.
    Start(Value),
    /// One tick.
    Tick(LoggedTick),
    /// One episode.
    Episode(EpisodeRecord),
    /// A checkpoint was written.
    Checkpoint(Value),
    /// Session end.
    End(Value),
    /// Records lost because the queue was full.
    Dropped(u64),
    /// A teacher-free score of the policy (tick, minute, results).
    Score(Value),
    /// Damaged bytes skipped (a flipped byte, a torn write): `skipped`
    /// bytes from byte `at` of the segment; the records after them read.
    Damaged {
        /// Segment byte where the damage starts.
        at: usize,
        /// Bytes skipped to the next whole record.
        skipped: usize,
    },
}

/// A segment read back.
#[derive(Debug, Clone)]
pub struct Segment {
    /// Segment index within the session.
    pub index: u32,
    /// Session id.
    pub session: u64,
    /// The records in order.
    pub entries: Vec<LogEntry>,
    /// Why reading stopped before the end of the file (a crash cut the last
    /// record, or damage), if it did.
    pub stopped_early: Option<String>,
}

struct Cur<'a> {
    b: &'a [u8],
    at: usize,
}

impl Cur<'_> {
    fn n<const N: usize>(&mut self) -> Option<[u8; N]> {
        let s = self.b.get(self.at..self.at + N)?;
        self.at += N;
        s.try_into().ok()
    }
    fn u8(&mut self) -> Option<u8> {
        self.n::<1>().map(|b| b[0])
    }
    fn u16(&mut self) -> Option<u16> {
        self.n().map(u16::from_le_bytes)
    }
    fn u32(&mut self) -> Option<u32> {
        self.n().map(u32::from_le_bytes)
    }
    fn u64(&mut self) -> Option<u64> {
        self.n().map(u64::from_le_bytes)
    }
    fn f64(&mut self) -> Option<f64> {
        self.n().map(f64::from_le_bytes)
    }
    fn f32s(&mut self, k: usize) -> Option<Vec<f32>> {
        (0..k).map(|_| self.n().map(f32::from_le_bytes)).collect()
    }
}

fn decode_tick(p: &[u8]) -> Option<LoggedTick> {
    let mut c = Cur { b: p, at: 0 };
    let t = c.u64()?;
    let deadline_ns = c.u64()?;
    let stamp_ns = c.u64()?;
    let sequence = c.u32()?;
    let held = c.u32()?;
    let events = c.u16()?;
    let fl = c.u16()?;
    let updates = c.u8()?;
    let end = end_of(c.u8()?);
    let reward = c.f64()?;
    let prev_work_ns = c.u64()?;
    let s = c.u16()? as usize;
    let a = c.u16()? as usize;
    let state = c.f32s(s)?;
    let action = c.f32s(a)?;
    let h = c.f32s(a)?;
    let twin = if fl & flags::TWIN != 0 {
        Some((c.f32s(s)?, c.f32s(a)?))
    } else {
        None
    };
    if c.at != p.len() {
        return None;
    }
    Some(LoggedTick {
        t,
        deadline_ns,
        stamp_ns,
        sequence,
        held,
        events,
        flags: fl,
        updates,
        end,
        reward,
        prev_work_ns,
        state,
        action,
        h,
        twin,
    })
}

fn decode_episode(p: &[u8]) -> Option<EpisodeRecord> {
    let mut c = Cur { b: p, at: 0 };
    let e = EpisodeRecord {
        index: c.u32()?,
        ret: c.f64()?,
        steps: c.u32()?,
        corrections: c.u32()?,
        end_minute: c.f64()?,
        end: end_of(c.u8()?),
        progress: c.f64()?,
    };
    (c.at == p.len()).then_some(e)
}

/// The longest record read, bytes (the largest a session writes is a few KB).
pub const MAX_RECORD: usize = 1 << 20;

/// Why no record could be read at a position.
enum NoRecord {
    /// It runs past the end of the file (a crash or power loss while writing).
    Cut,
    /// Its length, checksum or contents are wrong (damage).
    Bad(&'static str),
}

/// The record at byte `at` of a segment and the position after it.
fn record_at(bytes: &[u8], at: usize) -> Result<(LogEntry, usize), NoRecord> {
    let nb = bytes.get(at..at + 4).ok_or(NoRecord::Cut)?;
    let n = u32::from_le_bytes(nb.try_into().unwrap_or([0; 4])) as usize;
    if n == 0 || n > MAX_RECORD {
        return Err(NoRecord::Bad("impossible length"));
    }
    let body = bytes.get(at + 4..at + 4 + n + 4).ok_or(NoRecord::Cut)?;
    let (content, crc) = body.split_at(n);
    if !(kind::START..=kind::SCORE).contains(&content[0]) {
        return Err(NoRecord::Bad("unknown kind"));
    }
    let stored = u32::from_le_bytes(crc.try_into().unwrap_or([0; 4]));
    if CRC32.checksum(content) != stored {
        return Err(NoRecord::Bad("checksum"));
    }
    let payload = &content[1..];
    let json = |p: &[u8]| serde_json::from_slice::<Value>(p).ok();
    let entry = match content[0] {
        kind::START => json(payload).map(LogEntry::Start),
        kind::TICK => decode_tick(payload).map(LogEntry::Tick),
        kind::EPISODE => decode_episode(payload).map(LogEntry::Episode),
        kind::CHECKPOINT => json(payload).map(LogEntry::Checkpoint),
        kind::END => json(payload).map(LogEntry::End),
        kind::SCORE => json(payload).map(LogEntry::Score),
        _ => payload
            .try_into()
            .ok()
            .map(|b| LogEntry::Dropped(u64::from_le_bytes(b))),
    };
    entry
        .map(|e| (e, at + 4 + n + 4))
        .ok_or(NoRecord::Bad("contents do not parse"))
}

/// Parses a segment file's bytes; `Err` when it is not a session log at all.
/// Damage in the middle (a flipped byte, a torn write) is skipped up to the
/// next record that reads whole and marked by a [`LogEntry::Damaged`]; a
/// last record cut short, or damage nothing readable follows, ends the
/// segment ([`Segment::stopped_early`]).
pub fn parse_segment(bytes: &[u8]) -> Result<Segment, String> {
    FORMAT
        .version(bytes, HEADER_LEN)
        .map_err(|e| e.of(&FORMAT).to_string())?;
    let index = u32::from_le_bytes(bytes[12..16].try_into().unwrap_or([0; 4]));
    let session = u64::from_le_bytes(bytes[16..24].try_into().unwrap_or([0; 8]));
    let mut entries = Vec::new();
    let mut at = HEADER_LEN;
    let mut stopped_early = None;
    while at < bytes.len() {
        match record_at(bytes, at) {
            Ok((e, next)) => {
                entries.push(e);
                at = next;
            }
            Err(why) => {
                // The next position a whole record reads from (a false match
                // needs a CRC-32 to agree by chance: 1 in 4 billion).
                match (at + 1..bytes.len()).find(|p| record_at(bytes, *p).is_ok()) {
                    Some(p) => {
                        entries.push(LogEntry::Damaged {
                            at,
                            skipped: p - at,
                        });
                        at = p;
                    }
                    None => {
                        stopped_early = Some(match why {
                            NoRecord::Cut => format!(
                                "the record at byte {at} is cut short: the session was writing it when it stopped (crash or power loss)"
                            ),
                            NoRecord::Bad(what) => format!(
                                "the record at byte {at} is damaged ({what}) and none of the {} bytes after it reads",
                                bytes.len() - at
                            ),
                        });
                        break;
                    }
                }
            }
        }
    }
    Ok(Segment {
        index,
        session,
        entries,
        stopped_early,
    })
}

/// The file name of segment `segment` of session `session`.
pub fn segment_name(session: u64, segment: u32) -> String {
    format!("session-{session:016x}-{segment:05}.dlog")
}

fn parse_name(name: &str) -> Option<(u64, u32)> {
    let rest = name.strip_prefix("session-")?.strip_suffix(".dlog")?;
    let (s, g) = rest.split_once('-')?;
    Some((u64::from_str_radix(s, 16).ok()?, g.parse().ok()?))
}

/// Every segment file in `dir` as (session, segment, path), sorted.
pub fn list_segments(dir: &Path) -> std::io::Result<Vec<(u64, u32, PathBuf)>> {
    let mut v = Vec::new();
    for e in std::fs::read_dir(dir)? {
        let e = e?;
        if let Some((s, g)) = e.file_name().to_str().and_then(parse_name) {
            v.push((s, g, e.path()));
        }
    }
    v.sort();
    Ok(v)
}

/// A whole session read back from its segments.
#[derive(Debug, Clone)]
pub struct SessionLog {
    /// The segments in order.
    pub segments: Vec<Segment>,
    /// The files read.
    pub files: Vec<PathBuf>,
}

impl SessionLog {
    /// Reads a session: `path` is a log directory (its newest session), or
    /// one segment file (that segment and the session's later ones).
    pub fn open(path: &Path) -> Result<Self, String> {
        let (dir, session, first) = if path.is_dir() {
            let segs = list_segments(path).map_err(|e| format!("{}: {e}", path.display()))?;
            let newest = segs.iter().map(|s| s.0).max().ok_or_else(|| {
                format!(
                    "{}: no session-*.dlog files in this directory",
                    path.display()
                )
            })?;
            let first = segs
                .iter()
                .filter(|s| s.0 == newest)
                .map(|s| s.1)
                .min()
                .unwrap_or(0);
            (path.to_path_buf(), newest, first)
        } else {
            let bytes = read_segment(path)?;
            let seg = parse_segment(&bytes).map_err(|e| format!("{}: {e}", path.display()))?;
            let dir = path
                .parent()
                .map(Path::to_path_buf)
                .unwrap_or_else(|| ".".into());
            (dir, seg.session, seg.index)
        };
        let mut segments = Vec::new();
        let mut files = Vec::new();
        let mut idx = first;
        loop {
            let p = dir.join(segment_name(session, idx));
            if !p.exists() {
                if segments.is_empty() && path.is_file() {
                    // A renamed single file.
                    let bytes = read_segment(path)?;
                    segments.push(parse_segment(&bytes)?);
                    files.push(path.to_path_buf());
                }
                break;
            }
            let bytes = read_segment(&p)?;
            segments.push(parse_segment(&bytes).map_err(|e| format!("{}: {e}", p.display()))?);
            files.push(p);
            idx += 1;
        }
        Ok(SessionLog { segments, files })
    }

    /// The copy of the checkpoint a resumed session started from, which the
    /// session wrote beside its log (`None`: not resumed, or no copy).
    pub fn resumed_from_copy(&self) -> Option<PathBuf> {
        let name = self.start()?["start"]["resumed_from"]["copy"]
            .as_str()?
            .to_string();
        Some(self.files.first()?.parent()?.join(name))
    }

    /// The first segment's start record.
    pub fn start(&self) -> Option<&Value> {
        self.entries().find_map(|e| match e {
            LogEntry::Start(v) => Some(v),
            _ => None,
        })
    }

    /// The end record, if the session closed cleanly.
    pub fn end(&self) -> Option<&Value> {
        self.entries().find_map(|e| match e {
            LogEntry::End(v) => Some(v),
            _ => None,
        })
    }

    /// Every record in order.
    pub fn entries(&self) -> impl Iterator<Item = &LogEntry> {
        self.segments.iter().flat_map(|s| s.entries.iter())
    }

    /// Each stretch of damage, in words: the file, where, how many bytes,
    /// and which ticks it cost; and each segment that ends early.
    pub fn damage(&self) -> Vec<String> {
        let mut out = Vec::new();
        let mut last_tick = None;
        for (f, seg) in self.files.iter().zip(&self.segments) {
            let mut pending: Option<(usize, usize)> = None;
            let mut note = |gap: (usize, usize), before: Option<u64>, after: Option<u64>| {
                let lost = match (before, after) {
                    (Some(b), Some(a)) if a == b + 2 => format!("tick {} lost", b + 1),
                    (Some(b), Some(a)) if a > b + 2 => format!("ticks {}..={} lost", b + 1, a - 1),
                    (_, Some(_)) => "no tick lost".to_string(),
                    (_, None) => "the ticks after it in this file lost".to_string(),
                };
                out.push(format!(
                    "{}: damaged at byte {}: {} bytes skipped, {lost}",
                    f.display(),
                    gap.0,
                    gap.1
                ));
            };
            for e in &seg.entries {
                match e {
                    LogEntry::Damaged { at, skipped } => {
                        if let Some(g) = pending.take() {
                            note(g, last_tick, None);
                        }
                        pending = Some((*at, *skipped));
                    }
                    LogEntry::Tick(t) => {
                        if let Some(g) = pending.take() {
                            note(g, last_tick, Some(t.t));
                        }
                        last_tick = Some(t.t);
                    }
                    _ => {}
                }
            }
            if let Some(g) = pending.take() {
                note(g, last_tick, None);
            }
            if let Some(why) = &seg.stopped_early {
                out.push(format!("{}: ends early: {why}", f.display()));
            }
        }
        out
    }

    /// Every tick in order.
    pub fn ticks(&self) -> impl Iterator<Item = &LoggedTick> {
        self.entries().filter_map(|e| match e {
            LogEntry::Tick(t) => Some(t),
            _ => None,
        })
    }
}

/// The bytes of the log segment at `path`, at most
/// [`crate::files::MAX_LOG_SEGMENT_BYTES`].
fn read_segment(path: &Path) -> Result<Vec<u8>, String> {
    crate::files::read_bounded(path, crate::files::MAX_LOG_SEGMENT_BYTES)
        .map_err(|e| format!("{}: {e}", path.display()))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn row(twin: bool) -> TickRow<2, 1> {
        TickRow {
            t: 7,
            deadline_ns: 1,
            stamp_ns: 2,
            sequence: 3,
            held: 0,
            events: 0,
            flags: flags::LEARNING | flags::CORRECTED | if twin { flags::TWIN } else { 0 },
            updates: 2,
            end: 0,
            reward: 0.5,
            prev_work_ns: 9,
            state: [0.25, -0.5],
            action: [0.1],
            h: [1.0],
            twin: twin.then_some(([-0.25, 0.5], [-1.0])),
        }
    }

    fn segment(version: u16, rows: &[TickRow<2, 1>]) -> Vec<u8> {
        let mut b = segment_header(0, 42).to_vec();
        b[8..10].copy_from_slice(&version.to_le_bytes());
        for r in rows {
            let mut p = Vec::new();
            r.encode(&mut p);
            frame(kind::TICK, &p, &mut b);
        }
        b
    }

    #[test]
    fn a_twin_round_trips_and_a_format_1_log_still_reads() {
        let seg = parse_segment(&segment(FORMAT_VERSION, &[row(true), row(false)])).unwrap();
        let ticks: Vec<&LoggedTick> = seg
            .entries
            .iter()
            .filter_map(|e| match e {
                LogEntry::Tick(t) => Some(t),
                _ => None,
            })
            .collect();
        assert_eq!(ticks.len(), 2);
        assert_eq!(ticks[0].twin, Some((vec![-0.25, 0.5], vec![-1.0])));
        assert_eq!(ticks[1].twin, None);
        assert_eq!(ticks[0].state, ticks[1].state);
        let old = parse_segment(&segment(1, &[row(false)])).unwrap();
        assert!(matches!(&old.entries[0], LogEntry::Tick(t) if t.h == [1.0] && t.twin.is_none()));
        let err = parse_segment(&segment(FORMAT_VERSION + 1, &[])).unwrap_err();
        assert!(err.contains("not supported"), "{err}");
    }
}
