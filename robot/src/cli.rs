//! The command line of `dcoach-robot` (clap): the flags of every build —
//! the run, its session, where the mini-batch steps are taken and the
//! robot's own modes — and `bench`. The desk flags are in `desk_cli`
//! (feature `desk`).

use clap::{Args, Parser, Subcommand};
use dcoach_agent::offload::LearnerMode;
use dcoach_agent::session::{DeskSession, ResumeMode};
use std::path::PathBuf;

/// What `--help` shows above the flags.
const ABOUT: &str = "\
dcoach-robot: teach a D-COACH policy from corrective feedback.

  dcoach-robot [--sim duckie] [OPTIONS]        a desk run, the simulated teacher
  dcoach-robot --config robot.toml [OPTIONS]   the real robot
  dcoach-robot --record-frames FILE.npy [--config robot.toml] [--frames N]
  dcoach-robot bench [--json FILE] [--quick]   time each preset's steps on this CPU

With no arguments: Duckie Racing on the lane simulator (right lane, the
shipped encoder), the simulated teacher, 10 simulated minutes; the policy
and the summary are written to a fresh folder runs/duckie-YYYYMMDD-HHMMSS/
(policy.dcm, summary.json; --out DIR for another).";

/// What `--help` shows below the flags.
const AFTER: &str = "\
SIGTERM or SIGINT stops the motors, writes a checkpoint and exits; a second
signal exits at once. Exit status 3: the run could not keep all of its
teaching (a checkpoint, --save or --summary not written: a full disk).
docs/usage.md describes every command.";

/// `dcoach-robot`'s command line.
#[derive(Parser)]
#[command(
    name = "dcoach-robot",
    about = ABOUT,
    after_help = AFTER,
    disable_version_flag = true,
    allow_negative_numbers = true,
    args_conflicts_with_subcommands = true
)]
pub struct Cli {
    /// `bench`, or none: a run.
    #[command(subcommand)]
    pub command: Option<Command>,
    /// The flags of every build.
    #[command(flatten)]
    pub run: RunArgs,
    /// The desk flags.
    #[cfg(feature = "desk")]
    #[command(flatten)]
    pub desk: crate::desk_cli::DeskArgs,
    /// The version, the CPU architecture and the kernel in use.
    #[arg(short = 'V', long)]
    pub version: bool,
}

/// Subcommands.
#[derive(Subcommand)]
pub enum Command {
    /// Time each preset's steps on this CPU and say whether each corrected
    /// tick fits its control period (`bench --help`).
    #[command(disable_help_flag = true)]
    Bench {
        /// `--json FILE`, `--quick`, `--help`.
        #[arg(trailing_var_arg = true, allow_hyphen_values = true)]
        args: Vec<String>,
    },
}

/// The flags of every build.
#[derive(Args)]
pub struct RunArgs {
    /// Run the real robot from robot.toml (V4L2 camera, motor HAT or serial
    /// controller, gamepad; a build with --features drivers). The robot
    /// waits for START (A); B emergency stop, X pause/resume learning, Y
    /// checkpoint, RB end the episode (also after 30 s), Back quit.
    #[arg(long, value_name = "FILE", help_heading = "The robot")]
    pub config: Option<PathBuf>,
    /// Record encoder training frames (.npy, (N, 64, 64)) from the robot's
    /// camera (with --config) or the Duckie simulator's exploring driver;
    /// then `dcoach train-encoder`.
    #[arg(long, value_name = "FILE", help_heading = "The robot")]
    pub record_frames: Option<PathBuf>,
    /// Frames to record.
    #[arg(long, value_name = "N", default_value_t = 12_000, value_parser = positive_frames, help_heading = "The robot")]
    pub frames: usize,
    /// Teaching time, minutes (simulated on a desk; the robot runs until
    /// Back or a signal without it) [default: 10 on a desk].
    #[arg(long, value_name = "M", value_parser = positive_minutes, help_heading = "Run")]
    pub minutes: Option<f64>,
    /// Seed of every random stream.
    #[arg(long, value_name = "S", default_value_t = 0, value_parser = num::<u64>("--seed", "a whole number"), help_heading = "Run")]
    pub seed: u64,
    /// Write the learned policy (a dcoach model file).
    #[arg(long, value_name = "FILE", help_heading = "Run")]
    pub save: Option<PathBuf>,
    /// Write a JSON summary of the run.
    #[arg(long, value_name = "FILE", help_heading = "Run")]
    pub summary: Option<PathBuf>,
    /// No per-episode lines.
    #[arg(long, help_heading = "Run")]
    pub quiet: bool,
    /// Where the mini-batch steps are taken: offload (a worker thread takes
    /// those drawn at tick t, on tick t's weights, and their change is added
    /// at t + D, D = --batch-delay) or inline (in the tick itself, the
    /// paper's Algorithm 1 to the letter) [default: offload for duckie and
    /// the robot, whose ticks are real time; inline for cartpole and
    /// car-racing, the paper's simulated-teacher experiments].
    #[arg(long, value_name = "MODE", value_parser = LearnerMode::parse, help_heading = "Run")]
    pub learner: Option<LearnerMode>,
    /// With --learner offload: ticks between drawing a mini-batch step and
    /// adding its change [default: 1, the worker has one control period
    /// for a job].
    #[arg(long, value_name = "D", value_parser = batch_delay, help_heading = "Run")]
    pub batch_delay: Option<u32>,
    /// Save checkpoints here; a restart resumes from the newest valid one
    /// (damaged ones are skipped, and said).
    #[arg(long, value_name = "DIR", help_heading = "Session")]
    pub checkpoint_dir: Option<PathBuf>,
    /// Seconds of run time between checkpoints (0: only on the pad's save
    /// button and at exit).
    #[arg(long, value_name = "S", default_value_t = 60.0, value_parser = checkpoint_every, help_heading = "Session")]
    pub checkpoint_every: f64,
    /// Checkpoints kept.
    #[arg(long, value_name = "N", default_value_t = 3, value_parser = keep, help_heading = "Session")]
    pub keep: usize,
    /// Resume from this checkpoint file.
    #[arg(
        long,
        value_name = "FILE",
        conflicts_with = "fresh",
        help_heading = "Session"
    )]
    pub resume: Option<PathBuf>,
    /// Start a new session even if the checkpoint folder holds checkpoints.
    #[arg(long, help_heading = "Session")]
    pub fresh: bool,
    /// Write the session log (every tick) here.
    #[arg(long, value_name = "DIR", help_heading = "Session")]
    pub log: Option<PathBuf>,
    /// Size of one log segment file, megabytes.
    #[arg(long, value_name = "MB", default_value_t = 64.0, value_parser = log_max_mb, help_heading = "Session")]
    pub log_max_mb: f64,
    /// Log segment files kept, the oldest deleted.
    #[arg(long, value_name = "N", default_value_t = 16, value_parser = num::<usize>("--log-keep", "a whole number"), help_heading = "Session")]
    pub log_keep: usize,
}

impl RunArgs {
    /// The session these flags ask for (checkpoints, log, resume).
    pub fn session(&self) -> DeskSession {
        let mut s = DeskSession::default();
        s.opts.checkpoint_dir = self.checkpoint_dir.clone();
        s.opts.checkpoint_every_s = self.checkpoint_every;
        s.opts.keep = self.keep;
        s.opts.log_dir = self.log.clone();
        s.opts.log_segment_bytes = (self.log_max_mb * 1_048_576.0) as u64;
        s.opts.log_keep_segments = self.log_keep;
        if let Some(p) = &self.resume {
            s.resume = ResumeMode::From(p.clone());
        } else if self.fresh {
            s.resume = ResumeMode::Fresh;
        }
        s
    }

    /// Refuses flag pairs that contradict each other.
    pub fn check(&self) -> Result<(), String> {
        if self.learner == Some(LearnerMode::Inline) && self.batch_delay.is_some() {
            return Err("--batch-delay is for --learner offload; drop one of the two".into());
        }
        Ok(())
    }
}

/// `s` as a number for `flag`, or the message naming both and `what`.
pub fn number<T: std::str::FromStr>(s: &str, flag: &str, what: &str) -> Result<T, String> {
    s.parse()
        .map_err(|_| format!("{flag}: \"{s}\" is not {what}"))
}

/// A parser of a `T` for `flag`, `what` naming it in the message.
pub fn num<T: std::str::FromStr>(
    flag: &'static str,
    what: &'static str,
) -> impl Fn(&str) -> Result<T, String> + Clone {
    move |s| number(s, flag, what)
}

fn positive_frames(s: &str) -> Result<usize, String> {
    match number(s, "--frames", "a whole number")? {
        0 => Err("--frames must be positive".into()),
        n => Ok(n),
    }
}

fn positive_minutes(s: &str) -> Result<f64, String> {
    let m: f64 = number(s, "--minutes", "a number of minutes")?;
    if m.is_nan() || m <= 0.0 {
        return Err("--minutes must be positive".into());
    }
    Ok(m)
}

fn batch_delay(s: &str) -> Result<u32, String> {
    match number(s, "--batch-delay", "a whole number of control steps")? {
        0 => Err(
            "--batch-delay: 0 ticks; use --learner inline to take the mini-batch steps in the tick"
                .into(),
        ),
        d => Ok(d),
    }
}

fn checkpoint_every(s: &str) -> Result<f64, String> {
    let e: f64 = number(s, "--checkpoint-every", "a number of seconds")?;
    if e.is_nan() || e < 0.0 {
        return Err("--checkpoint-every must be 0 or more seconds".into());
    }
    Ok(e)
}

fn keep(s: &str) -> Result<usize, String> {
    match number(s, "--keep", "a whole number")? {
        0 => Err("--keep must be at least 1".into()),
        n => Ok(n),
    }
}

fn log_max_mb(s: &str) -> Result<f64, String> {
    let mb: f64 = number(s, "--log-max-mb", "a number of megabytes")?;
    if mb.is_nan() || mb < 0.0625 {
        return Err("--log-max-mb must be at least 0.0625 (64 KiB)".into());
    }
    Ok(mb)
}
