//! Exact replay of a session log: re-runs Algorithm 1 on the logged inputs
//! (state, executed action, correction, step, learning flag) and checks the
//! policy reproduces every logged action and the final weights bit for bit.

use crate::checkpoint;
use crate::files::params_sha256;
use crate::learner::{Learner, LearnerConfig};
use crate::session_log::{LogEntry, SessionLog};

/// What a replay found.
#[derive(Debug, Clone)]
pub struct ReplayOutcome {
    /// Ticks re-run.
    pub ticks: u64,
    /// Ticks the learner ran.
    pub learned: u64,
    /// Corrections re-applied.
    pub corrections: u64,
    /// Ticks whose recomputed action differed from the logged one.
    pub action_mismatches: u64,
    /// Ticks whose learner report (corrected, updates) differed.
    pub report_mismatches: u64,
    /// First tick that differed in any way.
    pub first_mismatch: Option<u64>,
    /// SHA-256 of the replayed final policy.
    pub weights_sha256: String,
    /// The session's own final SHA-256 (its end record), if it closed cleanly.
    pub logged_sha256: Option<String>,
    /// Where the replay started ("seed N" or the checkpoint).
    pub started_from: String,
    /// Comparison with `--checkpoint`: (tick, bit-identical policy).
    pub checkpoint: Option<(u64, bool)>,
    /// Why the log ended early, if it did (a crash cut the last record).
    pub log_cut: Option<String>,
    /// The damage the replay stopped at (bytes skipped in the middle of the
    /// log, ticks lost), if any: then it is not exact.
    pub damaged: Option<String>,
}

impl ReplayOutcome {
    /// Every check passed (actions, reports, end record and checkpoint).
    pub fn exact(&self) -> bool {
        self.action_mismatches == 0
            && self.report_mismatches == 0
            && self
                .logged_sha256
                .as_ref()
                .is_none_or(|s| *s == self.weights_sha256)
            && self.checkpoint.is_none_or(|c| c.1)
            && self.damaged.is_none()
    }
}

/// Replays `log` with a learner of this preset. `from`: the checkpoint the
/// session resumed from (required when it did). `check`: a checkpoint to
/// compare with at its tick (e.g. the robot's last one).
pub fn replay<
    const S: usize,
    const H1: usize,
    const H2: usize,
    const A: usize,
    const K: usize,
    const X: usize,
>(
    log: &SessionLog,
    preset: &str,
    from: Option<&[u8]>,
    check: Option<&[u8]>,
) -> Result<ReplayOutcome, String> {
    replay_with::<S, H1, H2, A, K, X>(log, preset, from, check, &|_| {})
}

/// [`replay`], calling `progress(ticks)` every 1,000 ticks replayed (a
/// progress bar).
pub fn replay_with<
    const S: usize,
    const H1: usize,
    const H2: usize,
    const A: usize,
    const K: usize,
    const X: usize,
>(
    log: &SessionLog,
    preset: &str,
    from: Option<&[u8]>,
    check: Option<&[u8]>,
    progress: &(dyn Fn(u64) + Sync),
) -> Result<ReplayOutcome, String> {
    // Large learners are built on the stack first: give them room, as the
    // runtime's control thread does.
    std::thread::scope(|scope| {
        std::thread::Builder::new()
            .name("dcoach-replay".into())
            .stack_size(crate::learner::LEARNER_STACK)
            .spawn_scoped(scope, || {
                replay_on_this_thread::<S, H1, H2, A, K, X>(log, preset, from, check, progress)
            })
            .map_err(|e| format!("cannot start the replay thread: {e}"))?
            .join()
            .map_err(|_| "the replay thread panicked".to_string())?
    })
}

fn replay_on_this_thread<
    const S: usize,
    const H1: usize,
    const H2: usize,
    const A: usize,
    const K: usize,
    const X: usize,
>(
    log: &SessionLog,
    preset: &str,
    from: Option<&[u8]>,
    check: Option<&[u8]>,
    progress: &(dyn Fn(u64) + Sync),
) -> Result<ReplayOutcome, String> {
    let mut replayed = 0u64;
    let first = log.segments.first().ok_or("the log holds no segments")?;
    if first.index != 0 {
        return Err(format!(
            "the log starts at segment {} (earlier ones were rotated away); replay needs the whole session: raise --log-keep or --log-max-mb on the robot",
            first.index
        ));
    }
    let start = log.start().ok_or("the log has no start record")?;
    if start["preset"] != preset {
        return Err(format!(
            "the log is of preset {} but the replay uses \"{preset}\"",
            start["preset"]
        ));
    }
    let cfg: LearnerConfig = serde_json::from_value(start["learner_config"].clone())
        .map_err(|e| format!("the log's learner_config does not parse: {e}"))?;
    let seed = start["seed"]
        .as_u64()
        .ok_or("the log's start record has no seed")?;
    let mut learner = Box::new(Learner::<S, H1, H2, A, K, X>::new(cfg, seed));
    let resumed = &start["start"]["resumed_from"];
    let started_from = if resumed.is_null() {
        format!("seed {seed}")
    } else {
        let bytes = from.ok_or_else(|| {
            format!(
                "this session resumed from checkpoint {} (tick {}); pass it with --from",
                resumed["file"], resumed["tick"]
            )
        })?;
        let meta = checkpoint::restore(bytes, preset, &mut *learner)
            .map_err(|e| format!("--from: {e}"))?;
        let sha = params_sha256(learner.policy.params());
        if Some(meta.tick) != resumed["tick"].as_u64() || resumed["policy_sha256"] != sha.as_str() {
            return Err(format!(
                "--from is not the checkpoint this session resumed from (it holds tick {}, policy {}; the log names tick {}, policy {})",
                meta.tick, &sha[..16], resumed["tick"], resumed["policy_sha256"]
            ));
        }
        format!("checkpoint at tick {}", meta.tick)
    };
    // Deferred mini-batch steps are taken as each is drawn: the same
    // weights as the worker thread gives the run.
    let mut offload = match learner.config().batch_delay {
        0 => None,
        _ => {
            let mut o = crate::offload::Offload::new(learner.config(), false)?;
            if let Some(bytes) = from.filter(|_| !resumed.is_null()) {
                o.restore_from(bytes, &learner)
                    .map_err(|e| format!("--from: the deferred mini-batch steps: {e}"))?;
            }
            Some(o)
        }
    };
    let mut expect_t = start["start"]["tick"].as_u64().unwrap_or(0);
    // The episode the next tick belongs to (which head drives it).
    let mut episode = start["start"]["episode"].as_u64().unwrap_or(0);
    let check_at = match check {
        Some(b) => Some(
            checkpoint::inspect(b)
                .map_err(|e| format!("--checkpoint: {e}"))?
                .meta
                .tick,
        ),
        None => None,
    };
    let mut out = ReplayOutcome {
        ticks: 0,
        learned: 0,
        corrections: 0,
        action_mismatches: 0,
        report_mismatches: 0,
        first_mismatch: None,
        weights_sha256: String::new(),
        logged_sha256: log
            .end()
            .and_then(|e| e["weights_sha256"].as_str().map(String::from)),
        started_from,
        checkpoint: None,
        log_cut: log.segments.iter().find_map(|s| s.stopped_early.clone()),
        damaged: None,
    };
    let compare =
        |learner: &Learner<S, H1, H2, A, K, X>, tick: u64| -> Result<(u64, bool), String> {
            let bytes = check.unwrap_or(&[]);
            let mut p = vec![0f32; learner.policy.params().len()];
            checkpoint::read_policy(bytes, &mut p).map_err(|e| format!("--checkpoint: {e}"))?;
            let same = p
                .iter()
                .zip(learner.policy.params())
                .all(|(a, b)| a.to_bits() == b.to_bits());
            Ok((tick, same))
        };
    for e in log.entries() {
        match e {
            LogEntry::Damaged { .. } => {
                // The ticks in the damage are gone: the learner cannot be
                // followed past it.
                out.damaged = Some(log.damage().join("; "));
                break;
            }
            LogEntry::Dropped(n) => {
                return Err(format!(
                    "{n} records were dropped while logging (the I/O thread fell behind); this log cannot be replayed exactly"
                ))
            }
            LogEntry::Tick(tk) => {
                replayed += 1;
                if replayed.is_multiple_of(1000) {
                    progress(replayed);
                }
                if tk.t != expect_t {
                    return Err(format!("the log jumps from tick {expect_t} to {}", tk.t));
                }
                if check_at == Some(tk.t) && out.checkpoint.is_none() {
                    out.checkpoint = Some(compare(&learner, tk.t)?);
                }
                if tk.state.len() != S || tk.action.len() != A {
                    return Err(format!(
                        "tick {} has {} inputs and {} actions; this preset has {S} and {A}",
                        tk.t,
                        tk.state.len(),
                        tk.action.len()
                    ));
                }
                let s: [f32; S] = core::array::from_fn(|i| tk.state[i]);
                let a: [f32; A] = core::array::from_fn(|i| tk.action[i]);
                let h: [f32; A] = core::array::from_fn(|i| tk.h[i]);
                let mut bad = false;
                if tk.acted() {
                    let mut mine = [0f32; A];
                    learner.act_turn(episode, &s, &mut mine);
                    if mine.iter().zip(&a).any(|(x, y)| x.to_bits() != y.to_bits()) {
                        out.action_mismatches += 1;
                        bad = true;
                    }
                }
                if tk.learned() {
                    let twin = match &tk.twin {
                        Some((ts, m)) if ts.len() == S && m.len() == A => Some((
                            core::array::from_fn::<f32, S, _>(|i| ts[i]),
                            core::array::from_fn::<f32, A, _>(|d| m[d]),
                        )),
                        Some(_) => {
                            return Err(format!(
                                "tick {} has a twin of the wrong size for this preset",
                                tk.t
                            ))
                        }
                        None => None,
                    };
                    let twin = twin.as_ref().map(|(ts, m)| (ts, m));
                    let rep = match offload.as_mut() {
                        Some(o) => o.learn(&mut learner, tk.t, &s, &a, &h, twin),
                        None => learner.learn_with_twin(tk.t, &s, &a, &h, twin),
                    };
                    out.learned += 1;
                    if rep.corrected {
                        out.corrections += 1;
                    }
                    let logged_corr = tk.flags & crate::session_log::flags::CORRECTED != 0;
                    if rep.corrected != logged_corr || rep.updates != tk.updates {
                        out.report_mismatches += 1;
                        bad = true;
                    }
                }
                if bad && out.first_mismatch.is_none() {
                    out.first_mismatch = Some(tk.t);
                }
                out.ticks += 1;
                expect_t += 1;
                episode += tk.end.is_some() as u64;
            }
            _ => {}
        }
    }
    if check_at == Some(expect_t) && out.checkpoint.is_none() {
        out.checkpoint = Some(compare(&learner, expect_t)?);
    }
    if let (Some(at), None, None) = (check_at, out.checkpoint, &out.damaged) {
        return Err(format!(
            "--checkpoint holds tick {at}, outside this log's ticks {}..{expect_t}",
            start["start"]["tick"]
        ));
    }
    out.weights_sha256 = crate::files::learner_sha256(&learner);
    Ok(out)
}
