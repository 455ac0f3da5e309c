//! On the robot: the episode monitor of a real Duckiebot and, with the
//! driver features, the whole run from `robot.toml` (V4L2 camera, PCA9685 or
//! serial motors through the kinematics, gamepad, real clock, `SCHED_FIFO`).
//!
//! Episodes on the robot: the teacher's end-episode button or the time
//! limit ends one; the runtime then holds the motors stopped until the
//! START button (see [`dcoach_hw::EpisodeMonitor::waits_for_start`]), also
//! before the first episode. Learning pauses and resumes with the pad's
//! pause button; the emergency stop holds the motors until START.

use dcoach_hw::{EpisodeEnd, EpisodeMonitor, ErrorType, StepOutcome};

/// Episode bookkeeping of a real robot: a time limit in ticks; the runtime
/// adds the teacher's end-episode button and waits for START after each reset.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct RobotMonitor {
    limit_ticks: u32,
    ticks: u32,
    /// Episodes started.
    pub episodes: u32,
}

impl RobotMonitor {
    /// A monitor ending episodes after `seconds` at `rate_hz` ticks per second.
    pub fn new(rate_hz: f64, seconds: f64) -> Self {
        RobotMonitor {
            limit_ticks: (rate_hz * seconds).round().max(1.0) as u32,
            ticks: 0,
            episodes: 1,
        }
    }
    /// Ticks driven in the current episode.
    pub fn ticks(&self) -> u32 {
        self.ticks
    }
}

impl ErrorType for RobotMonitor {
    type Error = core::convert::Infallible;
}

impl EpisodeMonitor for RobotMonitor {
    fn outcome(&mut self) -> StepOutcome {
        self.ticks += 1;
        StepOutcome {
            reward: 0.0,
            end: (self.ticks >= self.limit_ticks).then_some(EpisodeEnd::TimeLimit),
            progress: -1.0,
        }
    }
    fn reset(&mut self) -> Result<(), Self::Error> {
        self.ticks = 0;
        self.episodes += 1;
        Ok(())
    }
    fn waits_for_start(&self) -> bool {
        true
    }
}

#[cfg(all(feature = "camera-v4l", feature = "gamepad"))]
pub use drivers::{robot_session, run_robot, RobotOptions};

/// How a robot run's error begins when it could not keep all of its
/// teaching (`dcoach-robot` then exits with status 3, as a desk run does).
pub const NOT_KEPT: &str = "the session did not keep all of its teaching";

/// The exit status of a run, desk or robot, that could not keep all of its
/// teaching (a full disk): its final checkpoint, policy, summary or log.
pub const EXIT_NOT_KEPT: u8 = 3;

#[cfg(all(feature = "camera-v4l", feature = "gamepad"))]
mod drivers {
    use super::*;
    use crate::config::{self, MotorsConfig, Preset};
    use dcoach_agent::duckie as preset;
    use dcoach_agent::gray_observer::{Features, GrayObserver};
    use dcoach_agent::mapping::FeedbackMapping;
    use dcoach_agent::runtime::{Hal, RunConfig};
    use dcoach_agent::session::DeskSession;
    use dcoach_hw::{DuckieDrive, WheelMotors};
    use std::path::{Path, PathBuf};

    /// Options of a robot run beyond `robot.toml`.
    #[derive(Debug, Clone)]
    pub struct RobotOptions {
        /// Seed of the initial weights and the mini-batch sampling.
        pub seed: u64,
        /// Stop after this many minutes (`None`: until QUIT or a signal).
        pub minutes: Option<f64>,
        /// Episode time limit, seconds.
        pub episode_seconds: f64,
        /// Write the learned policy here at the end (default: the
        /// checkpoint folder's `policy-<unix time>.dcm`).
        pub save: Option<PathBuf>,
        /// `SCHED_FIFO` priority of the control thread.
        pub priority: i32,
        /// Set by the SIGINT/SIGTERM handler: the run stops the motors and returns.
        pub stop: Option<&'static std::sync::atomic::AtomicBool>,
        /// Checkpoints, session log and resume (`--checkpoint-dir`, `--log`,
        /// ...); checkpoints default to robot.toml's `paths.checkpoint_dir`.
        pub session: DeskSession,
        /// Ticks between drawing a mini-batch step and adding its change,
        /// taken by a worker thread (0: in the tick, `--learner inline`;
        /// default [`dcoach_agent::learner::DEFAULT_BATCH_DELAY`], `--learner offload`).
        pub batch_delay: u32,
    }

    impl Default for RobotOptions {
        fn default() -> Self {
            RobotOptions {
                seed: 0,
                minutes: None,
                episode_seconds: 30.0,
                save: None,
                priority: 50,
                stop: None,
                session: Default::default(),
                batch_delay: dcoach_agent::learner::DEFAULT_BATCH_DELAY,
            }
        }
    }

    /// The session of a robot run: `--checkpoint-dir` and `--log`, else
    /// robot.toml's `paths.checkpoint_dir` and `paths.log_dir`; the stop
    /// flag; never waiting for the I/O thread (real time).
    pub fn robot_session(cfg: &config::RobotConfig, opts: &RobotOptions) -> DeskSession {
        let mut sess = opts.session.clone();
        if sess.opts.checkpoint_dir.is_none() {
            sess.opts.checkpoint_dir = Some(cfg.paths.checkpoint_dir.clone());
        }
        if sess.opts.log_dir.is_none() {
            sess.opts.log_dir = Some(cfg.paths.log_dir.clone());
        }
        sess.stop = sess.stop.or(opts.stop);
        sess.opts.wait_when_full = false;
        // A robot that cannot keep its teaching stops and waits (full disk).
        sess.opts.hold_when_unsaved = true;
        sess
    }

    /// Runs the Duckie preset on the robot described by `config_path`.
    pub fn run_robot(config_path: &Path, opts: &RobotOptions) -> Result<(), String> {
        let cfg = config::load(config_path).map_err(|e| e.to_string())?;
        if cfg.preset != Preset::Duckie {
            return Err(format!(
                "{}: preset \"{}\" cannot drive a robot; use preset = \"duckie\"",
                config_path.display(),
                cfg.preset.name()
            ));
        }
        let enc = cfg.paths.encoder.clone().ok_or_else(|| {
            format!(
                "{}: paths.encoder is required for the duckie preset",
                config_path.display()
            )
        })?;
        let features = Features::load(&enc)?;
        let cam_cfg = cfg.camera.clone().ok_or_else(|| {
            format!(
                "{}: a [camera] section is required for the duckie preset",
                config_path.display()
            )
        })?;
        match cfg.motors.clone() {
            #[cfg(feature = "motors-pca9685")]
            MotorsConfig::Pca9685(m) => {
                let motors =
                    dcoach_hw::pca9685::LinuxPca9685Motors::open(&m).map_err(|e| e.to_string())?;
                drive(&cfg, cam_cfg, features, motors, opts)
            }
            #[cfg(feature = "motors-serial")]
            MotorsConfig::Serial(m) => {
                let motors = dcoach_hw::serial::SerialMotors::open(m).map_err(|e| e.to_string())?;
                drive(&cfg, cam_cfg, features, motors, opts)
            }
            #[allow(unreachable_patterns)]
            _ => Err(
                "this build lacks the motor driver robot.toml names; build with --features drivers"
                    .into(),
            ),
        }
    }

    fn drive<W: WheelMotors + Send>(
        cfg: &config::RobotConfig,
        cam_cfg: dcoach_hw::settings::CameraConfig,
        features: Features,
        motors: W,
        opts: &RobotOptions,
    ) -> Result<(), String>
    where
        W::Error: Send,
    {
        let rate = cfg.tick_rate_hz;
        let run_cfg = RunConfig {
            rate_hz: rate,
            max_ticks: opts.minutes.map(|m| (m * 60.0 * rate).round() as u64),
            mapping: FeedbackMapping::decoupled(preset::A),
            learning: true,
            episode_capacity: 100_000,
        };
        let weights = features.weights().copied();
        let kin = cfg.kinematics;
        let gp_cfg = cfg.gamepad.clone();
        let policy = cfg.paths.policy.clone();
        let (learner, (report, saved)) = std::thread::scope(|scope| {
            std::thread::Builder::new()
                .name("dcoach-tick".into())
                .stack_size(64 << 20)
                .spawn_scoped(scope, move || {
                    let camera = dcoach_hw::camera::V4lCamera::open(&cam_cfg).map_err(|e| e.to_string())?;
                    let observer = GrayObserver::new(camera, features)?;
                    let input = match dcoach_hw::gamepad::Gamepad::open(gp_cfg.clone()) {
                        Ok(mut g) => {
                            // A path that is no joystick (/dev/zero, an evdev
                            // node) or never runs dry: refused before the
                            // motors could move, with the fix.
                            g.check().map_err(|e| e.to_string())?;
                            g
                        }
                        Err(e) => {
                            eprintln!("dcoach-robot: {e}; waiting for the gamepad (motors stay stopped until START)");
                            dcoach_hw::gamepad::Gamepad::new_disconnected(gp_cfg)
                        }
                    };
                    let mut lc = preset::config();
                    lc.batch_delay = opts.batch_delay;
                    let mut learner = Box::new(preset::Learner::new(lc, opts.seed));
                    if let Some(p) = &policy {
                        let (_, deployment) =
                            dcoach_agent::rgb96_observer::load_pixel_policy(p, &preset::shape(), learner.policy.params_mut())?;
                        if deployment != dcoach_agent::model::Deployment::Alone {
                            return Err(format!(
                                "policy {}: it is to be driven made symmetric (a Car Racing policy), which the Duckiebot does not do; pass a Duckie policy",
                                p.display()
                            ));
                        }
                        eprintln!("dcoach-robot: starting from the policy {}", p.display());
                    }
                    let rt = dcoach_agent::rt::setup(opts.priority);
                    eprintln!("dcoach-robot: control thread at {rate} Hz: {}", rt.describe());
                    eprintln!("dcoach-robot: press START (A) to drive; B emergency stop, X pause learning, RB end episode, Back quit");
                    let mut hal = Hal {
                        observer,
                        actuator: DuckieDrive::new(motors, kin),
                        input,
                        monitor: RobotMonitor::new(rate, opts.episode_seconds),
                        clock: dcoach_agent::clock::RealClock,
                    };
                    // Crash-safe session: resume from the newest valid checkpoint
                    // (it takes precedence over paths.policy), checkpoints at the
                    // interval, on the pad's save button and on SIGTERM; the log.
                    let sess = robot_session(cfg, opts);
                    let start = dcoach_agent::session::prepare(&sess, "duckie", &mut learner, opts.seed)?;
                    let record = serde_json::json!({
                        "preset": "duckie",
                        "shape": [preset::S, preset::H1, preset::H2, preset::A, preset::K],
                        "seed": opts.seed,
                        "env": "robot",
                        "rate_hz": rate,
                        "realtime": true,
                        "learner_config": serde_json::to_value(learner.config()).map_err(|e| e.to_string())?,
                        "policy_file": policy.as_ref().map(|p| p.display().to_string()),
                        "arch": std::env::consts::ARCH,
                        "version": env!("CARGO_PKG_VERSION"),
                    });
                    let report = dcoach_agent::console::with_printer(true, dcoach_agent::console::Metric::Return, |sink| {
                        dcoach_agent::session::run_session(
                            &mut *learner,
                            &mut hal,
                            &run_cfg,
                            &sess,
                            "duckie",
                            record,
                            &start,
                            sink,
                            &mut (),
                        )
                    })?;
                    Ok::<_, String>((learner, report))
                })
                .map_err(|e| format!("cannot start the control thread: {e}"))?
                .join()
                .map_err(|_| "the control thread panicked (the motors were stopped)".to_string())?
        })?;
        eprintln!(
            "dcoach-robot: stopped ({:?}) after {} ticks; {} sense failures, {} motor errors, {} gamepad errors (no correction taken: unplugged, flooding or not a joystick; `hw-check` says which); wake-up lateness p99 {:.0} us; tick work p99 {:.0} us; {} allocations during ticks",
            report.stop,
            report.ticks,
            report.sense_failures,
            report.actuator_errors,
            report.input_errors,
            report.lateness.quantile_ns(0.99) as f64 / 1e3,
            report.work.quantile_ns(0.99) as f64 / 1e3,
            report.allocations_during_ticks
        );
        let path = opts.save.clone().unwrap_or_else(|| {
            let t = std::time::SystemTime::now()
                .duration_since(std::time::UNIX_EPOCH)
                .map(|d| d.as_secs())
                .unwrap_or(0);
            cfg.paths.checkpoint_dir.join(format!("policy-{t}.dcm"))
        });
        if let Some(dir) = path.parent() {
            let _ = std::fs::create_dir_all(dir);
        }
        let bytes = dcoach_agent::gray_observer::policy_bytes(weights.as_ref(), &learner)?;
        let policy_saved = dcoach_agent::files::write_atomic(&path, &bytes);
        if policy_saved.is_ok() {
            eprintln!("dcoach-robot: policy saved to {}", path.display());
        }
        if saved.checkpoint_failures > 0 {
            eprintln!(
                "dcoach-robot: {} checkpoint writes failed this session; the newest checkpoint written holds tick {}",
                saved.checkpoint_failures,
                saved.last_checkpoint_tick.map_or("none".into(), |t| t.to_string())
            );
        }
        let mut lost = Vec::new();
        if let Err(e) = policy_saved {
            lost.push(format!("policy {}: {e}", path.display()));
        }
        lost.extend(saved.not_kept());
        if lost.is_empty() {
            return Ok(());
        }
        Err(format!(
            "{}: {}; free space and restart: it resumes from the newest checkpoint",
            super::NOT_KEPT,
            lost.join("; ")
        ))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[cfg(all(feature = "camera-v4l", feature = "gamepad"))]
    #[test]
    fn a_robot_session_logs_and_checkpoints_where_robot_toml_says_unless_the_flags_do() {
        let text = "preset = \"duckie\"\n[camera]\n[motors]\ndriver = \"serial\"\n[paths]\ncheckpoint_dir = \"/data/ck\"\nlog_dir = \"/data/logs\"\nencoder = \"/data/enc.dcm\"\n";
        let cfg = crate::config::parse(text, None).unwrap_or_else(|e| panic!("{e}"));
        let s = robot_session(&cfg, &RobotOptions::default());
        assert_eq!(
            s.opts.log_dir.as_deref(),
            Some(std::path::Path::new("/data/logs"))
        );
        assert_eq!(
            s.opts.checkpoint_dir.as_deref(),
            Some(std::path::Path::new("/data/ck"))
        );
        assert!(!s.opts.wait_when_full);
        assert!(
            s.opts.hold_when_unsaved,
            "a robot that cannot save must stop"
        );
        let mut o = RobotOptions::default();
        o.session.opts.log_dir = Some("elsewhere".into());
        assert_eq!(
            robot_session(&cfg, &o).opts.log_dir.as_deref(),
            Some(std::path::Path::new("elsewhere"))
        );
    }

    #[test]
    fn robot_episodes_end_at_the_time_limit_and_wait_for_start() {
        let mut m = RobotMonitor::new(30.0, 1.0);
        assert!(m.waits_for_start());
        for _ in 0..29 {
            assert_eq!(m.outcome().end, None);
        }
        assert_eq!(m.outcome().end, Some(EpisodeEnd::TimeLimit));
        m.reset().unwrap();
        assert_eq!(m.ticks(), 0);
        assert_eq!(m.episodes, 2);
    }
}
