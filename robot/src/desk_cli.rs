//! The desk flags of `dcoach-robot` (feature `desk`): the simulated world,
//! its teacher and the learner's overrides, turned into [`DeskOptions`];
//! and the desk run's closing lines.

use crate::cli::{num, number, RunArgs};
use clap::Args;
use dcoach_agent::desk::{self, DeskOptions, World};
use dcoach_agent::optim::OptimizerKind;
use dcoach_sims::duckie::DuckieTask;
use std::path::{Path, PathBuf};
use std::process::ExitCode;

/// The desk flags.
#[derive(Args)]
pub struct DeskArgs {
    /// Simulated world: duckie, cartpole, car-racing (pixels).
    #[arg(long, value_name = "WORLD", default_value = "duckie", value_parser = World::parse, help_heading = "World")]
    pub sim: World,
    /// Duckie: right-lane, or free (anywhere on the road).
    #[arg(long, value_name = "TASK", default_value = "right-lane", value_parser = DuckieTask::parse, help_heading = "World")]
    pub task: DuckieTask,
    /// Duckie: all (a layout drawn per episode), ring, rect, ell.
    #[arg(long, value_name = "NAME", value_parser = layout, help_heading = "World")]
    pub track: Option<Layout>,
    /// Frozen encoder for worlds seen through a camera (car-racing; duckie:
    /// default the shipped one, `pooled` for the fixed stand-in; `dcoach
    /// train-encoder` writes one).
    #[arg(long, value_name = "MODEL", help_heading = "World")]
    pub encoder: Option<PathBuf>,
    /// Pace ticks with the real clock (22.5 Hz for Cart-Pole).
    #[arg(long, help_heading = "World")]
    pub realtime: bool,
    /// Episodes to score the final policy without teacher.
    #[arg(long, value_name = "N", default_value_t = 10, value_parser = num::<u32>("--eval-episodes", "a whole number"), help_heading = "World")]
    pub eval_episodes: u32,
    /// The folder the run writes its policy (policy.dcm) and summary
    /// (summary.json) into, unless --save / --summary name other files
    /// [default: a fresh runs/WORLD-YYYYMMDD-HHMMSS/, UTC].
    #[arg(long, value_name = "DIR", help_heading = "Run")]
    pub out: Option<PathBuf>,
    /// Score the policy without the teacher every MINUTES of run time while
    /// it is taught, and at the start (the curve alone, printed as "alone"
    /// lines, in the summary and the session log); 0: only at the end.
    #[arg(long, value_name = "MINUTES", default_value_t = 1.0, value_parser = score_every, help_heading = "World")]
    pub score_every: f64,
    /// Episodes per score of the curve alone [default: duckie 3, one per
    /// layout; cartpole 5; car-racing 2 tracks].
    #[arg(long, value_name = "N", value_parser = num::<u32>("--score-episodes", "a whole number"), help_heading = "World")]
    pub score_episodes: Option<u32>,
    /// Car-racing: end an episode after N steps without a new tile (the
    /// authors' experiment option; default off).
    #[arg(long, value_name = "N", value_parser = num::<u32>("--no-progress-steps", "a whole number"), help_heading = "World")]
    pub no_progress_steps: Option<u32>,
    /// Car-racing: each teaching episode drives the hardest of N candidate
    /// tracks (most kerbed bends, roads closest side by side), so the hard
    /// bends come up more often; the evaluation tracks stay random
    /// [default: 1, a random track, also with --settings refined].
    #[arg(long, value_name = "N", value_parser = teaching_tracks, help_heading = "World")]
    pub teaching_tracks: Option<u32>,

    /// simulated: the world's privileged controller wrapped in the paper's
    /// feedback model.
    #[arg(long, value_name = "KIND", default_value = "simulated", value_parser = teacher, help_heading = "Teacher")]
    pub teacher: String,
    /// Probability that a correction is wrong.
    #[arg(long, value_name = "P", default_value_t = 0.0, value_parser = p_err, help_heading = "Teacher")]
    pub p_err: f64,
    /// Feedback probability at the start [default: 0.6].
    #[arg(long, value_name = "A", value_parser = num::<f64>("--alpha", "a probability"), help_heading = "Teacher")]
    pub alpha: Option<f64>,
    /// Feedback decay per step [default: the preset's].
    #[arg(long, value_name = "T", value_parser = num::<f64>("--tau", "a number"), help_heading = "Teacher")]
    pub tau: Option<f64>,
    /// No correction on a dimension while |a_teacher - a| <= D (default 0,
    /// the paper's teacher); D1,D2,.. gives one per action dimension.
    #[arg(long, value_name = "D", value_parser = dead_zone, help_heading = "Teacher")]
    pub dead_zone: Option<Numbers<f64>>,
    /// Car-racing: lateral acceleration the simulated teacher allows in
    /// bends, m/s² (its speed target is sqrt(A / curvature); default 230,
    /// refined 140).
    #[arg(long, value_name = "A", value_parser = lateral_accel, help_heading = "Teacher")]
    pub teacher_lateral_accel: Option<f64>,
    /// Car-racing: the simulated teacher's gas per m/s below its speed
    /// target, 1/(m/s) (default 0: full gas until the target; refined 0.1).
    #[arg(long, value_name = "G", value_parser = gas_gain, help_heading = "Teacher")]
    pub teacher_gas_gain: Option<f64>,
    /// Car-racing: the farthest bend the simulated teacher slows down for,
    /// metres (default 0: no limit; refined 20, about what the camera shows).
    #[arg(long, value_name = "M", value_parser = horizon_max, help_heading = "Teacher")]
    pub teacher_horizon_max: Option<f64>,

    /// paper, refined (car-racing), or a settings file FILE.toml that
    /// --print-settings wrote, whose values the other flags override.
    /// Car-racing paper: the authors' e 1, K 1000, a teacher who corrects
    /// every difference; refined: e 0.2, K 8000, Adam lr 3e-5, two heads
    /// that see the view's motion, learn the same corrections, each also
    /// mirrored, take turns at driving a track each, each averaged over 2000
    /// steps, their mean deployed; a teacher with dead zone 0.05 on steer
    /// and 0.1 on gas who takes bends at 140 m/s², slows only for bends
    /// within 20 m and eases off the gas near its speed target
    /// (docs/results.md).
    #[arg(long, value_name = "NAME|FILE", default_value = "paper", value_parser = settings, help_heading = "Learner")]
    pub settings: Refined,
    /// Print every setting of this run, each preset default filled in, as
    /// TOML (a file for --settings FILE.toml), and exit without running.
    #[arg(long, help_heading = "World")]
    pub print_settings: bool,
    /// Learning rate [default: the preset's: 0.003 cartpole and car-racing,
    /// 0.001 duckie, 3e-5 car-racing --settings refined].
    #[arg(long, value_name = "LR", value_parser = num::<f32>("--lr", "a number"), help_heading = "Learner")]
    pub lr: Option<f32>,
    /// The paper's ablation: no correction buffer.
    #[arg(long, help_heading = "Learner")]
    pub no_buffer: bool,
    /// Adam instead of the preset's optimiser (SGD; Adam in car-racing
    /// --settings refined).
    #[arg(long, help_heading = "Learner")]
    pub adam: bool,
    /// Plain SGD instead of the preset's optimiser.
    #[arg(long, help_heading = "Learner")]
    pub sgd: bool,
    /// e in label = action + e*h [default: the preset's, 1].
    #[arg(long, value_name = "E", value_parser = error_magnitude, help_heading = "Learner")]
    pub error_magnitude: Option<f32>,
    /// Correction buffer size, pairs [default: the preset's].
    #[arg(long, value_name = "K", value_parser = num::<u32>("--buffer-capacity", "a whole number"), help_heading = "Learner")]
    pub buffer_capacity: Option<u32>,
    /// Replay a mini-batch every B steps [default: the preset's].
    #[arg(long, value_name = "B", value_parser = replay_interval, help_heading = "Learner")]
    pub replay_interval: Option<u32>,
    /// Weight of Algorithm 1's immediate step on each new correction, [0, 1]
    /// (default 1; 0 learns it through replay only).
    #[arg(long, value_name = "W", value_parser = single_step, help_heading = "Learner")]
    pub single_step: Option<f32>,
    /// Score, save and deploy a running average of the policy's weights over
    /// about N control steps (the policy itself still acts while teaching;
    /// default: the preset's, 0 = off).
    #[arg(long, value_name = "N", value_parser = num::<u32>("--average-ticks", "a whole number"), help_heading = "Learner")]
    pub average_ticks: Option<u32>,
    /// Labels may go up to S below an action's lower bound (the action
    /// itself stays within it); S1,S2,.. gives one per action dimension
    /// (default 0, the paper's; car-racing 0,0,0.1 lets brake labels go to -0.1).
    #[arg(long, value_name = "S", value_parser = label_low_slack, help_heading = "Learner")]
    pub label_low_slack: Option<Numbers<f32>>,
    /// Car-racing: N policy heads (1 to 3) learn the same corrections, each
    /// from its own initial weights and mini-batches; the mean of all is
    /// scored, saved and deployed (default 1, the paper's; refined 2).
    #[arg(long, value_name = "N", value_parser = heads, help_heading = "Learner")]
    pub heads: Option<u8>,
    /// Car-racing, with --heads 2 or more: the heads take turns driving while
    /// teaching, N episodes (tracks) each (0: the first head always drives;
    /// default 0; refined 1).
    #[arg(long, value_name = "N", value_parser = num::<u32>("--turn-episodes", "a whole number of episodes"), help_heading = "Learner")]
    pub turn_episodes: Option<u32>,
    /// Car-racing, with --mirror on: mirror twins join only the buffer, not
    /// the immediate step, for the first N control steps (refined 7380 = 6
    /// simulated minutes).
    #[arg(long, value_name = "N", value_parser = num::<u32>("--twin-immediate-after", "a whole number of control steps"), help_heading = "Learner")]
    pub twin_immediate_after: Option<u32>,
    /// Car-racing: each correction also teaches the left-right mirrored view
    /// with the steering label negated (on|off; default on with --settings
    /// refined, off with the paper's).
    #[arg(long, value_name = "on|off", value_parser = on_off("--mirror"), help_heading = "Learner")]
    pub mirror: Option<bool>,
    /// Car-racing: the heads also see the view's motion, the latent's change
    /// over the last 4 frames, beside the latent (on|off; 512 inputs; default
    /// on with --settings refined, off with the paper's 256).
    #[arg(long, value_name = "on|off", value_parser = on_off("--motion"), help_heading = "Learner")]
    pub motion: Option<bool>,
}

/// A Duckie layout index (`None`: drawn per episode).
#[derive(Clone, Copy)]
pub struct Layout(Option<usize>);

/// A comma-separated list of numbers.
#[derive(Clone)]
pub struct Numbers<T>(Vec<T>);

/// `--settings`: the refined settings (true) or the paper's.
#[derive(Clone, Copy)]
pub struct Refined(bool);

fn layout(v: &str) -> Result<Layout, String> {
    let names: Vec<&str> = dcoach_sims::duckie::LAYOUTS.iter().map(|l| l.0).collect();
    if v == "all" {
        return Ok(Layout(None));
    }
    names
        .iter()
        .position(|n| *n == v)
        .map(|i| Layout(Some(i)))
        .ok_or_else(|| {
            format!(
                "--track: unknown layout \"{v}\"; expected all, {}",
                names.join(", ")
            )
        })
}

fn teacher(v: &str) -> Result<String, String> {
    if v != "simulated" {
        return Err(format!(
            "--teacher: \"{v}\" is not available on a desk run; expected: simulated"
        ));
    }
    Ok(v.into())
}

fn settings(v: &str) -> Result<Refined, String> {
    match v {
        "paper" => Ok(Refined(false)),
        "refined" => Ok(Refined(true)),
        v => Err(format!(
            "--settings: \"{v}\" is not a settings name; expected: paper (default), refined or a settings file FILE.toml"
        )),
    }
}

/// A parser of `on` or `off` for `flag`.
fn on_off(flag: &'static str) -> impl Fn(&str) -> Result<bool, String> + Clone {
    move |s| match s {
        "on" => Ok(true),
        "off" => Ok(false),
        v => Err(format!("{flag}: \"{v}\" is neither on nor off")),
    }
}

/// A number for `flag` that `check` accepts (its message, after the flag's
/// name, when it does not).
fn checked(s: &str, flag: &str, check: fn(f64) -> Result<f64, String>) -> Result<f64, String> {
    let v: f64 = number(s, flag, "a number")?;
    check(v).map_err(|e| format!("{flag}: {e}"))
}

fn lateral_accel(s: &str) -> Result<f64, String> {
    checked(
        s,
        "--teacher-lateral-accel",
        dcoach_sims::car_racing::check_lateral_accel,
    )
}

fn gas_gain(s: &str) -> Result<f64, String> {
    checked(
        s,
        "--teacher-gas-gain",
        dcoach_sims::car_racing::check_gas_gain,
    )
}

fn horizon_max(s: &str) -> Result<f64, String> {
    checked(
        s,
        "--teacher-horizon-max",
        dcoach_sims::car_racing::check_horizon_max,
    )
}

/// A comma-separated list of numbers for `flag`, each refused unless `ok`
/// (`range` names the allowed values in the message).
fn number_list<T: std::str::FromStr + Copy + std::fmt::Display>(
    s: &str,
    flag: &str,
    range: &str,
    ok: impl Fn(T) -> bool,
) -> Result<Numbers<T>, String> {
    s.split(',')
        .map(|v| {
            let d: T = number(v, flag, "a number or a comma-separated list of numbers")?;
            if ok(d) {
                Ok(d)
            } else {
                Err(format!("{flag}: {d} is outside {range}"))
            }
        })
        .collect::<Result<Vec<T>, String>>()
        .map(Numbers)
}

fn dead_zone(s: &str) -> Result<Numbers<f64>, String> {
    number_list(s, "--dead-zone", "[0, 2)", |d| (0.0..2.0).contains(&d))
}

fn label_low_slack(s: &str) -> Result<Numbers<f32>, String> {
    number_list(s, "--label-low-slack", "[0, 1]", |d| {
        (0.0..=1.0).contains(&d)
    })
}

fn p_err(s: &str) -> Result<f64, String> {
    let p: f64 = number(s, "--p-err", "a probability")?;
    if !(0.0..1.0).contains(&p) {
        return Err(format!("--p-err: {p} is outside [0, 1)"));
    }
    Ok(p)
}

fn error_magnitude(s: &str) -> Result<f32, String> {
    let e: f32 = number(s, "--error-magnitude", "a number")?;
    if !(e > 0.0 && e <= 2.0) {
        return Err(format!("--error-magnitude: {e} is outside (0, 2]"));
    }
    Ok(e)
}

fn replay_interval(s: &str) -> Result<u32, String> {
    match number(s, "--replay-interval", "a whole number")? {
        0 => Err("--replay-interval: 0 steps; give 1 or more".into()),
        b => Ok(b),
    }
}

fn single_step(s: &str) -> Result<f32, String> {
    let w: f32 = number(s, "--single-step", "a number")?;
    if !(0.0..=1.0).contains(&w) {
        return Err(format!("--single-step: {w} is outside [0, 1]"));
    }
    Ok(w)
}

fn heads(s: &str) -> Result<u8, String> {
    let max = dcoach_agent::preset::car_racing::Learner::MAX_HEADS;
    let n: u8 = number(s, "--heads", "a whole number")?;
    if !(1..=max).contains(&(n as usize)) {
        return Err(format!(
            "--heads: {n} heads; car-racing holds 1 to {max} (1: the paper's one policy)"
        ));
    }
    Ok(n)
}

fn teaching_tracks(s: &str) -> Result<u32, String> {
    let n: u32 = number(s, "--teaching-tracks", "a whole number from 1 to 16")?;
    if !(1..=16).contains(&n) {
        return Err(format!(
            "--teaching-tracks: {n} is not from 1 to 16 (1 = a random track per episode)"
        ));
    }
    Ok(n)
}

impl DeskArgs {
    /// The desk run these flags and `run` ask for, refusing flags that do
    /// not apply to the world.
    pub fn options(&self, run: &RunArgs) -> Result<DeskOptions, String> {
        if self.adam && self.sgd {
            return Err("--adam and --sgd: give one of them".into());
        }
        let o = DeskOptions {
            learner: dcoach_agent::desk::LearnerOverrides {
                use_buffer: !self.no_buffer,
                lr: self.lr,
                optimizer: match (self.adam, self.sgd) {
                    (true, _) => Some(OptimizerKind::Adam),
                    (_, true) => Some(OptimizerKind::Sgd),
                    _ => None,
                },
                error_magnitude: self.error_magnitude,
                buffer_capacity: self.buffer_capacity,
                replay_interval: self.replay_interval,
                single_step: self.single_step,
                average_ticks: self.average_ticks,
                twin_immediate_after: self.twin_immediate_after,
                heads: self.heads,
                turn_episodes: self.turn_episodes,
                mode: run.learner,
                batch_delay: run.batch_delay,
                label_low_slack: self.label_low_slack.as_ref().map(|n| n.0.clone()),
                mirror: self.mirror,
                motion: self.motion,
            },
            world: dcoach_agent::desk::WorldOptions {
                sim: self.sim,
                realtime: self.realtime,
                eval_episodes: self.eval_episodes,
                score_every: self.score_every,
                score_episodes: self.score_episodes,
                encoder: self.encoder.clone(),
                refined: self.settings.0,
                no_progress_steps: self.no_progress_steps,
                teaching_tracks: self.teaching_tracks,
                eval_threads: std::thread::available_parallelism().map_or(1, |n| n.get()),
                task: self.task,
                track: self.track.and_then(|l| l.0),
            },
            run: dcoach_agent::desk::RunOptions {
                minutes: run.minutes.unwrap_or(10.0),
                seed: run.seed,
                print_episodes: !run.quiet,
                summary: run.summary.clone(),
                save: run.save.clone(),
            },
            teacher: dcoach_agent::desk::TeacherOverrides {
                p_err: self.p_err,
                alpha: self.alpha,
                tau: self.tau,
                dead_zone: self.dead_zone.as_ref().map(|n| n.0.clone()),
                lateral_accel: self.teacher_lateral_accel,
                gas_gain: self.teacher_gas_gain,
                horizon_max: self.teacher_horizon_max,
            },
            session: run.session(),
        };
        let lens = [
            (o.teacher.dead_zone.as_ref().map(Vec::len), "--dead-zone"),
            (
                o.learner.label_low_slack.as_ref().map(Vec::len),
                "--label-low-slack",
            ),
        ];
        for (len, flag) in lens {
            if let Some(n) = len.filter(|n| *n > 1 && *n != o.world.sim.action_dim()) {
                return Err(format!(
                    "{flag}: {n} values, but --sim {} has {} action dimensions; give one value for all or one per dimension",
                    o.world.sim.name(),
                    o.world.sim.action_dim()
                ));
            }
        }
        for (set, flag) in [
            (o.teacher.lateral_accel.is_some(), "--teacher-lateral-accel"),
            (o.teacher.gas_gain.is_some(), "--teacher-gas-gain"),
            (o.teacher.horizon_max.is_some(), "--teacher-horizon-max"),
            (o.learner.mirror.is_some(), "--mirror"),
            (o.learner.motion.is_some(), "--motion"),
            (
                o.learner.twin_immediate_after.is_some(),
                "--twin-immediate-after",
            ),
            (o.learner.heads.is_some(), "--heads"),
            (o.learner.turn_episodes.is_some(), "--turn-episodes"),
            (o.world.teaching_tracks.is_some(), "--teaching-tracks"),
        ] {
            if set && o.world.sim != World::CarRacing {
                return Err(format!(
                    "{flag} is for --sim car-racing only (this run is --sim {}); drop the flag",
                    o.world.sim.name()
                ));
            }
        }
        if o.world.refined && o.world.sim != World::CarRacing {
            return Err(format!(
                "--settings refined is defined for --sim car-racing only (this run is {}); drop the flag or set --error-magnitude/--buffer-capacity/--dead-zone yourself",
                o.world.sim.name()
            ));
        }
        Ok(o)
    }
}

/// A folder name under `root` no earlier run used: `WORLD-YYYYMMDD-HHMMSS`
/// (UTC), with `-2`, `-3`, ... when a run of the same second has it.
pub fn fresh_run_dir(root: &Path, world: World, unix_s: u64) -> PathBuf {
    let (days, secs) = (unix_s / 86_400, unix_s % 86_400);
    // Civil date from days since 1970-01-01 (Howard Hinnant's algorithm).
    let z = days as i64 + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z - era * 146_097;
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let d = doy - (153 * mp + 2) / 5 + 1;
    let m = if mp < 10 { mp + 3 } else { mp - 9 };
    let y = yoe + era * 400 + i64::from(m <= 2);
    let base = format!(
        "{}-{y:04}{m:02}{d:02}-{:02}{:02}{:02}",
        world.name(),
        secs / 3600,
        secs / 60 % 60,
        secs % 60
    );
    let mut dir = root.join(&base);
    let mut k = 2;
    while dir.exists() {
        dir = root.join(format!("{base}-{k}"));
        k += 1;
    }
    dir
}

/// Puts the run's policy and summary into `out`, or into a fresh folder
/// under `runs/` when the flags do not name both files; returns the folder.
fn place_files(opts: &mut DeskOptions, out: Option<PathBuf>) -> Result<Option<PathBuf>, String> {
    let both = opts.run.save.is_some() && opts.run.summary.is_some();
    let dir = match out {
        Some(d) => d,
        None if both => return Ok(None),
        None => {
            let now = std::time::SystemTime::now()
                .duration_since(std::time::UNIX_EPOCH)
                .map_or(0, |d| d.as_secs());
            fresh_run_dir(Path::new("runs"), opts.world.sim, now)
        }
    };
    std::fs::create_dir_all(&dir).map_err(|e| {
        format!(
            "--out {}: {e}; give a folder this user can write, or --save FILE and --summary FILE",
            dir.display()
        )
    })?;
    opts.run.save.get_or_insert_with(|| dir.join("policy.dcm"));
    opts.run
        .summary
        .get_or_insert_with(|| dir.join("summary.json"));
    Ok(Some(dir))
}

/// Runs the desk world `opts` names and prints its closing lines; the files
/// go into `out` (or a fresh run folder, [`fresh_run_dir`]).
pub fn run(
    mut opts: DeskOptions,
    out: Option<PathBuf>,
    stop: &'static std::sync::atomic::AtomicBool,
) -> ExitCode {
    let folder = match place_files(&mut opts, out) {
        Ok(f) => f,
        Err(e) => {
            eprintln!("dcoach-robot: {e}");
            return ExitCode::FAILURE;
        }
    };
    for p in [&opts.run.save, &opts.run.summary].into_iter().flatten() {
        if let Some(d) = p.parent().filter(|d| !d.as_os_str().is_empty()) {
            let _ = std::fs::create_dir_all(d);
        }
    }
    eprintln!(
        "dcoach-robot: {} with the simulated teacher, {} minutes, seed {}, p_err {}, buffer {}, {} clock",
        opts.world.sim.name(),
        opts.run.minutes,
        opts.run.seed,
        opts.teacher.p_err,
        if opts.learner.use_buffer { "on" } else { "off" },
        if opts.world.realtime { "real" } else { "simulated" }
    );
    opts.session.stop = Some(stop);
    match desk::run(&opts) {
        Ok(r) => {
            let s = &r.summary;
            let resumed_at = s["session"]["start"]["tick"].as_u64().unwrap_or(0);
            if r.report.ticks == 0 && resumed_at > 0 {
                eprintln!(
                    "dcoach-robot: nothing taught: the session resumed at tick {resumed_at}, which already reaches --minutes {} (a total over the session's runs, not more minutes); give a larger --minutes, or --fresh for a new session",
                    opts.run.minutes
                );
            }
            println!(
                "done: {} steps, {:.2} minutes, {} episodes, {} corrections; final policy {} mean over {} {} without teacher",
                s["steps"],
                r.report.run_seconds / 60.0,
                r.report.episodes.len(),
                s["corrections"],
                // Duckie scores track %, the others the return (Car Racing's
                // episode lines show track % too, its score is the return).
                match s["final_track_fraction_mean"].is_f64() {
                    true => format!("{:.1} % of the track", s["final_policy_mean"].as_f64().unwrap_or(0.0)),
                    false => format!("return {:.1}", s["final_policy_mean"].as_f64().unwrap_or(0.0)),
                },
                r.final_returns.len(),
                if opts.world.sim == World::CarRacing { "tracks" } else { "episodes" }
            );
            if let Some(line) = curve_line(&s["alone"]) {
                println!("{line}");
            }
            println!(
                "tick work p50 {:.1} us, p99 {:.1} us, max {:.1} us; deadline overruns {}; allocations during ticks {}{}",
                s["tick_work_us"]["p50"].as_f64().unwrap_or(0.0),
                s["tick_work_us"]["p99"].as_f64().unwrap_or(0.0),
                s["tick_work_us"]["max"].as_f64().unwrap_or(0.0),
                s["deadline_overruns"],
                s["allocations_during_ticks"],
                if r.report.allocation_counting { "" } else { " (counting allocator not installed)" }
            );
            println!(
                "  of which sensing (camera or simulator, encoder) p50 {:.1} us, p99 {:.1} us; the rest (act, learn, record) p50 {:.1} us, p99 {:.1} us; learner {}",
                s["sense_us"]["p50"].as_f64().unwrap_or(0.0),
                s["sense_us"]["p99"].as_f64().unwrap_or(0.0),
                s["agent_work_us"]["p50"].as_f64().unwrap_or(0.0),
                s["agent_work_us"]["p99"].as_f64().unwrap_or(0.0),
                match s["config"]["batch_delay"].as_u64().unwrap_or(0) {
                    0 => "inline".to_string(),
                    d => format!(
                        "offload (D {d}; {} mini-batch jobs late, {:.1} ms waited)",
                        s["batch_overruns"],
                        s["batch_wait_us"].as_f64().unwrap_or(0.0) / 1e3
                    ),
                }
            );
            println!("weights sha256 {}", r.weights_sha256);
            let kept = |flag: &str| !r.unsaved.iter().any(|u| u.starts_with(flag));
            if let Some(p) = opts.run.save.as_ref().filter(|_| kept("--save")) {
                println!("policy saved to {}", p.display());
            }
            if let Some(p) = opts.run.summary.as_ref().filter(|_| kept("--summary")) {
                println!("summary written to {}", p.display());
            }
            if let Some(d) = &folder {
                println!(
                    "run folder {}: draw the curves with `dcoach plot {} --out curve.png`",
                    d.display(),
                    d.display()
                );
            }
            let ss = &s["session"];
            if ss["stop"] == "Stopped" {
                println!("stopped by a signal; motors stopped");
            }
            if let Some(p) = ss["last_checkpoint"].as_str() {
                // The tick the file itself holds, not the run's last.
                println!(
                    "checkpoint {p} at tick {} ({} written, {} failed, snapshot max {:.1} us)",
                    ss["last_checkpoint_tick"],
                    ss["checkpoints_written"],
                    ss["checkpoint_failures"],
                    ss["snapshot_us"]["max"].as_f64().unwrap_or(0.0)
                );
            }
            if r.unsaved.is_empty() {
                return ExitCode::SUCCESS;
            }
            for u in &r.unsaved {
                eprintln!("dcoach-robot: NOT KEPT: {u}");
            }
            eprintln!(
                "dcoach-robot: the run did not keep all of its teaching; free space (or fix the path) and resume from the newest checkpoint, which the lines above name"
            );
            ExitCode::from(dcoach_robot::robot::EXIT_NOT_KEPT)
        }
        Err(e) => {
            eprintln!("dcoach-robot: {e}");
            ExitCode::FAILURE
        }
    }
}

fn score_every(s: &str) -> Result<f64, String> {
    let m: f64 = crate::cli::number(s, "--score-every", "a number of minutes")?;
    if !m.is_finite() || m < 0.0 {
        return Err(format!(
            "--score-every: {s} minutes; give 0 (score only at the end) or a positive number"
        ));
    }
    Ok(m)
}

/// The curve alone in one line: the policy's mean without the teacher at
/// each scored minute (`None` when the run scored none).
fn curve_line(alone: &serde_json::Value) -> Option<String> {
    let curve = alone["curve"].as_array().filter(|c| !c.is_empty())?;
    let unit = if alone["metric"] == "track_percent" {
        " %"
    } else {
        ""
    };
    let points: Vec<String> = curve
        .iter()
        .map(|p| {
            format!(
                "{:.1}: {:.1}",
                p["minute"].as_f64().unwrap_or(0.0),
                p["mean"].as_f64().unwrap_or(0.0)
            )
        })
        .collect();
    Some(format!(
        "policy alone during the run (minute: mean{unit} over {} episodes): {}",
        alone["episodes"],
        points.join(", ")
    ))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_run_folder_is_named_by_world_and_utc_time_and_never_reused() {
        let root = std::env::temp_dir().join(format!("dcoach-runs-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&root);
        let a = fresh_run_dir(&root, World::Duckie, 1_797_613_932);
        assert_eq!(a, root.join("duckie-20261218-171212"));
        std::fs::create_dir_all(&a).unwrap();
        let b = fresh_run_dir(&root, World::Duckie, 1_797_613_932);
        assert_eq!(b, root.join("duckie-20261218-171212-2"));
        let leap = fresh_run_dir(&root, World::CartPole, 951_868_799);
        assert_eq!(leap, root.join("cartpole-20000229-235959"));
        let _ = std::fs::remove_dir_all(&root);
    }
}
