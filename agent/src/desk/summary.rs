//! The outcome of a desk run and the one summary builder every world's run
//! calls, adding its own fields.

use super::options::DeskOptions;
use crate::files::write_atomic;
use crate::learner::LearnerConfig;
use crate::runtime::{RunReport, WorkStats};
use crate::session_log::end_name;
use dcoach_sims::FeedbackSettings;
use serde_json::{json, Value};

/// The outcome of a desk run.
#[derive(Debug, Clone)]
pub struct DeskResult {
    /// The summary as written to `--summary`.
    pub summary: Value,
    /// The runtime's report.
    pub report: RunReport,
    /// Returns of the final policy without teacher.
    pub final_returns: Vec<f64>,
    /// SHA-256 of the final policy parameters (little-endian f32).
    pub weights_sha256: String,
    /// What the run could not keep, each naming the file and the error
    /// (`--save`, `--summary`, the final checkpoint); empty when all was kept.
    pub unsaved: Vec<String>,
}

/// p50, p99, max and mean of `w`, microseconds.
pub fn stats_us(w: &WorkStats) -> Value {
    json!({
        "p50": w.quantile_ns(0.5) as f64 / 1e3,
        "p99": w.quantile_ns(0.99) as f64 / 1e3,
        "max": w.max_ns as f64 / 1e3,
        "mean": w.mean_ns() / 1e3,
    })
}

/// Mean of `v` (0 when empty).
pub fn mean(v: &[f64]) -> f64 {
    if v.is_empty() {
        0.0
    } else {
        v.iter().sum::<f64>() / v.len() as f64
    }
}

/// What every desk run's summary reports, whatever the world.
pub struct SummaryParts<'a> {
    /// The run's options.
    pub opts: &'a DeskOptions,
    /// Control rate, ticks per second.
    pub rate_hz: f64,
    /// The learner's settings.
    pub learner: &'a LearnerConfig,
    /// Buffer capacity `K` of the preset.
    pub buffer_capacity: usize,
    /// The learner's counters at the end.
    pub stats: &'a crate::learner::LearnerStats,
    /// The teacher's feedback settings.
    pub feedback: &'a FeedbackSettings,
    /// Corrections the teacher gave.
    pub given: u64,
    /// Corrections with a wrong dimension.
    pub wrong: u64,
    /// The runtime's report.
    pub report: &'a RunReport,
    /// Returns of the final policy without teacher.
    pub final_returns: &'a [f64],
    /// SHA-256 of the final policy.
    pub sha: &'a str,
    /// Where the session started (a fresh start or a resumed checkpoint).
    pub start: &'a crate::session::StartPoint,
    /// The session's checkpoint and log counters.
    pub session: &'a crate::session::SessionStats,
    /// Add each episode's `track_fraction` (worlds that measure progress).
    pub track_fraction: bool,
    /// The curve of the policy alone during the run (`alone::summary_json`).
    pub alone: Value,
}

/// The summary JSON every desk run writes; callers add their world's fields.
pub fn summary_json(p: &SummaryParts<'_>) -> Value {
    let (l, f, r) = (p.learner, p.feedback, p.report);
    let episodes: Vec<Value> = r
        .episodes
        .iter()
        .map(|e| {
            let mut v = json!({
                "return": e.ret,
                "steps": e.steps,
                "corrections": e.corrections,
                "end_minute": e.end_minute,
                "end": end_name(e.end),
            });
            if p.track_fraction {
                v["track_fraction"] = json!(e.progress.max(0.0));
            }
            v
        })
        .collect();
    json!({
        "env": p.opts.world.sim.name(),
        "seed": p.opts.run.seed,
        "steps": r.ticks,
        "sim_minutes": r.run_seconds / 60.0,
        "realtime": p.opts.world.realtime,
        "rate_hz": p.rate_hz,
        "config": {
            "optimizer": format!("{:?}", l.optimizer.kind),
            "lr": l.optimizer.lr,
            "buffer_capacity": p.buffer_capacity,
            "batch_size": l.batch_size,
            "buffer_update_interval": l.buffer_update_interval,
            "min_replay": l.min_replay,
            "error_magnitude": l.error_magnitude,
            "use_buffer": l.use_buffer,
            "single_step": l.single_step,
            "average_ticks": l.average_ticks,
            "twin_immediate_after": l.twin_immediate_after,
            "heads": l.heads.max(1),
            "turn_episodes": l.turn_episodes,
            "learner": if l.batch_delay > 0 { "offload" } else { "inline" },
            "batch_delay": l.batch_delay,
            "label_low_slack": &l.label_low_slack[..p.opts.world.sim.action_dim()],
            "alpha": f.alpha,
            "tau": f.tau,
            "p_err": f.p_err,
            "dead_zone": &f.dead_zone[..p.opts.world.sim.action_dim()],
        },
        "episodes": episodes,
        "corrections": p.stats.corrections,
        "corrections_wrong": p.wrong,
        "feedback_given": p.given,
        "updates": {"single": p.stats.single_updates, "batch": p.stats.batch_updates},
        "tick_work_us": stats_us(&r.work),
        "wake_lateness_us": stats_us(&r.lateness),
        "sense_us": stats_us(&r.sense),
        "agent_work_us": stats_us(&r.agent_work),
        "deadline_overruns": r.deadline_overruns,
        "batch_overruns": r.batch_overruns,
        "batch_wait_us": r.batch_wait_ns as f64 / 1e3,
        "sense_failures": r.sense_failures,
        "actuator_errors": r.actuator_errors,
        "input_errors": r.input_errors,
        "allocations_during_ticks": r.allocations_during_ticks,
        "frees_during_ticks": r.frees_during_ticks,
        "allocation_counting": r.allocation_counting,
        "final_policy_returns": p.final_returns,
        "final_policy_mean": mean(p.final_returns),
        "alone": p.alone,
        "weights_sha256": p.sha,
        "session": crate::session::summary_json(p.start, p.session, p.report.ticks, &p.report.stop),
    })
}

/// Writes `--save` (the policy file's bytes, or why they could not be made)
/// when asked, then the summary, each whatever became of the other (a full
/// disk must not cost the summary or the policy); the summary's `unsaved`
/// lists what was not kept, with what the session did not keep
/// ([`crate::session::SessionStats::not_kept`]).
pub fn finish(
    opts: &DeskOptions,
    policy: impl FnOnce() -> Result<Vec<u8>, String>,
    mut summary: Value,
    report: RunReport,
    final_returns: Vec<f64>,
    weights_sha256: String,
    session: &crate::session::SessionStats,
) -> DeskResult {
    let mut unsaved = Vec::new();
    if let Some(path) = &opts.run.save {
        if let Err(e) = policy().and_then(|b| write_atomic(path, &b).map_err(|e| e.to_string())) {
            unsaved.push(format!("--save {}: {e}", path.display()));
        }
    }
    unsaved.extend(session.not_kept());
    summary["unsaved"] = json!(unsaved);
    if let Some(path) = &opts.run.summary {
        let text = serde_json::to_string_pretty(&summary).unwrap_or_default();
        if let Err(e) = write_atomic(path, text.as_bytes()) {
            unsaved.push(format!("--summary {}: {e}", path.display()));
        }
    }
    DeskResult {
        summary,
        report,
        final_returns,
        weights_sha256,
        unsaved,
    }
}
