//! Desk runs from pixels: Car Racing seen through its 96×96 camera, the
//! frozen encoder, the 256-300-300-3 head (512-300-300-3 seeing the view's
//! motion too, `--motion`), and the path-following teacher
//! with the paper's feedback model, through the same runtime as the robot
//! (feature `desk`). Also the teacher-free scoring of a learned policy.

use super::options::{self, DeskOptions};
use super::summary::{self, DeskResult};
use crate::encoder::{EncoderWeights, LATENT};
use crate::learner::LearnerConfig;
use crate::mapping::FeedbackMapping;
use crate::model::{self, Deployment};
use crate::nn::{Activations, Mlp};
use crate::preset::car_racing;
use crate::rgb96_observer::{PixelObserver, PixelPipeline};
use crate::runtime::{Hal, RunConfig};
use bytemuck::Zeroable;
use dcoach_sims::car_racing::{
    CarRacing, CarRacingActuator, CarRacingCamera, CarRacingConfig, CarRacingMonitor,
    CarRacingTeacher, PursuitParams,
};
use dcoach_sims::FeedbackSettings;
use serde_json::json;
use std::borrow::Borrow;
use std::cell::RefCell;

/// First track seed of the teacher-free evaluation at the end of a desk run
/// (tracks `EVAL_SEED_BASE + k`; `dcoach eval` scores seeds 0.. by default).
pub const EVAL_SEED_BASE: u64 = 1_000_000;

/// What Car Racing's settings name (`--settings paper|refined`) decides, as
/// one value: the learner, the simulated teacher's feedback model and path
/// follower, the mirror twins, the view's motion and the teaching tracks.
/// [`Settings::of`] is a run's: its name's value, each flag overriding its
/// field.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Settings {
    /// The learner ([`car_racing::config`] or [`car_racing::refined`]).
    pub learner: LearnerConfig,
    /// The simulated teacher's feedback model (the refined one has a dead zone).
    pub feedback: FeedbackSettings,
    /// The simulated teacher's path follower (the refined one takes bends
    /// slower, slows only for bends near enough to see and eases off the
    /// gas near its speed target).
    pub teacher: PursuitParams,
    /// Each correction also teaches its left–right mirror.
    pub mirror: bool,
    /// The heads also see the view's motion ([`car_racing::MOTION_S`] inputs).
    pub motion: bool,
    /// Candidate tracks per teaching episode (1, a random track: the hardest
    /// of three measured no better on average).
    pub teaching_tracks: u32,
}

impl Settings {
    /// The authors' settings: e 1, K 1000, SGD, one head seeing the latent,
    /// a teacher who corrects every difference.
    pub fn paper() -> Self {
        Settings {
            learner: car_racing::config(),
            feedback: FeedbackSettings::CAR_RACING,
            teacher: PursuitParams::default(),
            mirror: false,
            motion: false,
            teaching_tracks: 1,
        }
    }

    /// This project's refined settings (docs/results.md).
    pub fn refined() -> Self {
        Settings {
            learner: car_racing::refined(),
            feedback: FeedbackSettings::CAR_RACING_REFINED,
            teacher: PursuitParams::refined(),
            mirror: true,
            motion: car_racing::REFINED_MOTION,
            teaching_tracks: 1,
        }
    }

    /// The settings `opts` runs: those its name stands for, each flag given
    /// overriding its field.
    pub fn of(opts: &DeskOptions) -> Self {
        let mut s = if opts.world.refined {
            Self::refined()
        } else {
            Self::paper()
        };
        options::apply_learner_flags(&mut s.learner, opts);
        s.feedback = options::feedback_settings(opts, s.feedback);
        let t = &opts.teacher;
        s.teacher = PursuitParams {
            a_lat: t.lateral_accel.unwrap_or(s.teacher.a_lat),
            gas_gain: t.gas_gain.unwrap_or(s.teacher.gas_gain),
            horizon_max: t.horizon_max.unwrap_or(s.teacher.horizon_max),
            ..s.teacher
        };
        s.mirror = opts.learner.mirror.unwrap_or(s.mirror);
        s.motion = opts.learner.motion.unwrap_or(s.motion);
        s.teaching_tracks = opts.world.teaching_tracks.unwrap_or(s.teaching_tracks);
        s
    }
}

/// Writes the simulated teacher's settings into a session record or a
/// summary's `config`, under the same keys in both.
fn put_teacher_params(v: &mut serde_json::Value, p: &PursuitParams) {
    v["teacher_lateral_accel"] = json!(p.a_lat);
    v["teacher_gas_gain"] = json!(p.gas_gain);
    v["teacher_horizon_max"] = json!(p.horizon_max);
}

/// The world options of a desk run (rendering on; the authors' optional
/// no-new-tile limit if asked for).
pub fn world_config(no_progress_steps: Option<u32>) -> CarRacingConfig {
    CarRacingConfig {
        render: true,
        no_progress_steps,
        ..Default::default()
    }
}

/// One track's result of a teacher-free evaluation.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TrackScore {
    /// Track seed.
    pub seed: u64,
    /// Gymnasium score (sum of rewards).
    pub score: f64,
    /// Env steps.
    pub steps: u32,
    /// Fraction of tiles visited.
    pub progress: f64,
}

/// A Car Racing policy driving from the camera without a teacher: the
/// frozen encoder's pipeline and the head's activations, allocated once; a
/// head of `S` = [`LATENT`] inputs sees the latent, one of
/// [`car_racing::MOTION_S`] also the view's motion.
pub struct PixelDriver<const S: usize = LATENT> {
    /// Preprocessing and encoder buffers.
    pub pipe: Box<PixelPipeline>,
    acts: Box<Activations<S, 300, 300, 3>>,
    /// The head's input from the last frame (its latent first).
    pub z: [f32; S],
    /// Drive the policy made left–right symmetric: the mean of its output on
    /// the view and the mirrored output on the mirrored view (one more
    /// encode and head pass per step).
    pub symmetric: bool,
    zm: [f32; S],
}

impl<const S: usize> PixelDriver<S> {
    /// A driver seeing through `encoder`.
    pub fn new(encoder: EncoderWeights) -> Self {
        PixelDriver {
            pipe: PixelPipeline::boxed(encoder),
            acts: Box::new(Zeroable::zeroed()),
            z: [0.0; S],
            symmetric: false,
            zm: [0.0; S],
        }
    }

    /// A driver seeing through `encoder`, driving as `deployment` says.
    pub fn deployed(encoder: EncoderWeights, deployment: Deployment) -> Self {
        let mut d = Self::new(encoder);
        d.symmetric = deployment == Deployment::Symmetric;
        d
    }

    /// A new track: the view's past is forgotten (heads that see motion).
    pub fn reset(&mut self) {
        self.pipe.reset_motion();
    }

    /// `a = clip(pi(encode(frame)))` to the Car Racing bounds, for a 96×96
    /// RGB frame.
    pub fn act(&mut self, policy: &Mlp<S, 300, 300, 3>, frame: &[u8]) -> [f32; 3] {
        self.act_heads(core::slice::from_ref(&policy), frame)
    }

    /// [`PixelDriver::act`] for an ensemble: the mean of the heads' outputs
    /// (each made symmetric if [`PixelDriver::symmetric`]), clipped.
    pub fn act_heads<P: Borrow<Mlp<S, 300, 300, 3>>>(
        &mut self,
        heads: &[P],
        frame: &[u8],
    ) -> [f32; 3] {
        self.pipe
            .frame
            .copy_from_slice(&frame[..crate::rgb96::FRAME_BYTES]);
        self.pipe.features(&mut self.z, self.symmetric);
        if self.symmetric {
            self.pipe.mirrored_features(&mut self.zm);
        }
        let mut sum = [0.0f32; 3];
        for h in heads {
            let policy = h.borrow();
            policy.forward(&self.z, &mut self.acts);
            let mut y = self.acts.y;
            if self.symmetric {
                policy.forward(&self.zm, &mut self.acts);
                y = crate::rgb96_observer::symmetric_mean(&y, &self.acts.y);
            }
            for (s, v) in sum.iter_mut().zip(y) {
                *s += v;
            }
        }
        let n = heads.len().max(1) as f32;
        car_racing::clip_action(&sum.map(|v| v / n))
    }
}

/// Reads a Car Racing pixel policy written by `dcoach-robot --save`: its
/// encoder, its heads (one, or more for an ensemble; boxed: 672 KB each) and
/// how it is to be driven.
pub fn load_policy(
    path: &std::path::Path,
) -> Result<(EncoderWeights, Vec<Box<car_racing::Policy>>, Deployment), String> {
    load_policy_as::<LATENT>(path)
}

/// The heads and encoder of a policy file, as [`load_policy`] reads them.
pub type LoadedPolicy<const S: usize> = (EncoderWeights, Vec<Box<Mlp<S, 300, 300, 3>>>, Deployment);

/// [`load_policy`] for heads of `S` inputs ([`LATENT`], or
/// [`car_racing::MOTION_S`] for heads that see the view's motion); a file of
/// other heads is refused, naming both shapes ([`policy_input`] tells which).
pub fn load_policy_as<const S: usize>(path: &std::path::Path) -> Result<LoadedPolicy<S>, String> {
    use crate::rgb96_observer::{decode_pixel_policy, pixel_policy_error, read_pixel_policy};
    let bytes = read_pixel_policy(path)?;
    let n = model::bundle_heads(&bytes)
        .map_err(|e| pixel_policy_error(path, e))?
        .max(1);
    let mut heads: Vec<Box<Mlp<S, 300, 300, 3>>> =
        (0..n).map(|_| Box::new(Zeroable::zeroed())).collect();
    let mut slices: Vec<&mut [f32]> = heads.iter_mut().map(|h| h.params_mut()).collect();
    let (enc, deployment) =
        decode_pixel_policy(path, &bytes, &car_racing::shape_of::<S>(), &mut slices)?;
    Ok((enc, heads, deployment))
}

/// The input size of the first head in the pixel policy at `path`
/// ([`LATENT`], or [`car_racing::MOTION_S`] for a head that sees the view's
/// motion), read from its header.
pub fn policy_input(path: &std::path::Path) -> Result<usize, String> {
    use crate::rgb96_observer::{pixel_policy_error, read_pixel_policy};
    let bytes = read_pixel_policy(path)?;
    let head = model::first_head_shape(&bytes).map_err(|e| pixel_policy_error(path, e))?;
    Ok(head.dims().first().copied().unwrap_or(0) as usize)
}

/// Scores `policy` seen through `encoder` on each track seed without a
/// teacher (Gymnasium's episode rules: 1000 steps, or the lap, or off the
/// playfield), on `threads` threads; results in seed order.
pub fn score_tracks(
    encoder: &EncoderWeights,
    policy: &car_racing::Policy,
    seeds: &[u64],
    threads: usize,
) -> Vec<TrackScore> {
    score_tracks_with(
        encoder,
        core::slice::from_ref(&policy),
        seeds,
        threads,
        Deployment::Alone,
    )
}

/// [`score_tracks`] for the mean of `heads` (one or more), driven as
/// `deployment` says ([`PixelDriver::deployed`]).
pub fn score_tracks_with<const S: usize, P: Borrow<Mlp<S, 300, 300, 3>> + Sync>(
    encoder: &EncoderWeights,
    heads: &[P],
    seeds: &[u64],
    threads: usize,
    deployment: Deployment,
) -> Vec<TrackScore> {
    score_tracks_counted(encoder, heads, seeds, threads, deployment, &|| {})
}

/// [`score_tracks_with`], calling `track_done` (from the scoring threads)
/// after each track, e.g. to move a progress bar.
pub fn score_tracks_counted<const S: usize, P: Borrow<Mlp<S, 300, 300, 3>> + Sync>(
    encoder: &EncoderWeights,
    heads: &[P],
    seeds: &[u64],
    threads: usize,
    deployment: Deployment,
    track_done: &(dyn Fn() + Sync),
) -> Vec<TrackScore> {
    let next = std::sync::atomic::AtomicUsize::new(0);
    let out = std::sync::Mutex::new(vec![None; seeds.len()]);
    std::thread::scope(|scope| {
        for _ in 0..threads.max(1).min(seeds.len().max(1)) {
            scope.spawn(|| {
                let mut driver = PixelDriver::deployed(*encoder, deployment);
                let mut world = CarRacing::new(world_config(None), 0);
                loop {
                    let i = next.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
                    if i >= seeds.len() {
                        break;
                    }
                    world.reset(seeds[i]);
                    driver.reset();
                    let mut score = 0.0;
                    loop {
                        let a = driver.act_heads(heads, world.frame());
                        let st = world.step(a);
                        score += st.reward;
                        if st.end.is_some() {
                            break;
                        }
                    }
                    out.lock().unwrap()[i] = Some(TrackScore {
                        seed: seeds[i],
                        score,
                        steps: world.steps,
                        progress: world.visited_count as f64 / world.n_tiles().max(1) as f64,
                    });
                    track_done();
                }
            });
        }
    });
    out.into_inner().unwrap().into_iter().flatten().collect()
}

/// Frames back a head of `S` inputs sees the view's motion over (0: none).
fn motion_frames<const S: usize>() -> usize {
    if S == car_racing::MOTION_S {
        crate::motion::MOTION_FRAMES
    } else {
        0
    }
}

/// Mean and population standard deviation.
pub fn mean_std(v: &[f64]) -> (f64, f64) {
    if v.is_empty() {
        return (f64::NAN, f64::NAN);
    }
    let n = v.len() as f64;
    let m = v.iter().sum::<f64>() / n;
    (
        m,
        (v.iter().map(|x| (x - m).powi(2)).sum::<f64>() / n).sqrt(),
    )
}

/// Runs one Car Racing desk session from pixels (`opts.world.encoder` required).
pub fn run_car_racing(opts: &DeskOptions) -> Result<DeskResult, String> {
    if Settings::of(opts).motion {
        run_car_racing_as::<{ car_racing::MOTION_S }>(opts)
    } else {
        run_car_racing_as::<{ car_racing::S }>(opts)
    }
}

/// [`run_car_racing`] with heads of `S` inputs (the latent, or the latent
/// and its motion).
fn run_car_racing_as<const S: usize>(opts: &DeskOptions) -> Result<DeskResult, String> {
    let enc_path = opts.world.encoder.as_ref().ok_or(
        "--sim car-racing needs --encoder MODEL (train one with `dcoach train-encoder`, or use models/encoder-car-racing.dcm)",
    )?;
    let weights =
        crate::rgb96_observer::load_encoder_for(enc_path, crate::model::TrainedFor::CarRacing)?;
    let rate = dcoach_sims::World::CarRacing.tick_rate_hz();
    let ticks = (opts.run.minutes * 60.0 * rate).round() as u64;
    options::check_buffer_capacity(opts, car_racing::K, "car-racing")?;
    let chosen = Settings::of(opts);
    let settings = chosen.feedback;
    let lcfg = chosen.learner;
    let teaching_tracks = chosen.teaching_tracks;
    let wcfg = CarRacingConfig {
        track_choice: teaching_tracks,
        ..world_config(opts.world.no_progress_steps)
    };
    let teacher_params = chosen.teacher;
    let mirror = chosen.mirror;
    let run_cfg = RunConfig {
        rate_hz: rate,
        max_ticks: Some(ticks),
        mapping: FeedbackMapping::decoupled(car_racing::A),
        learning: true,
        episode_capacity: ticks as usize + 1,
    };
    // A policy taught with mirror twins is deployed made symmetric: scored
    // so here, and its bundle records it so `dcoach eval` drives it alike.
    let deployment = if mirror {
        Deployment::Symmetric
    } else {
        Deployment::Alone
    };
    let plan = super::alone::schedule(opts, rate);
    let mut dsess = opts.session.clone();
    // Simulated time waits for the I/O thread.
    dsess.opts.wait_when_full = !opts.world.realtime;
    let scores = super::alone::Report {
        print: opts.run.print_episodes,
        inbox: dsess.opts.log_dir.is_some().then(Default::default),
    };
    dsess.opts.inbox = scores.inbox.clone();
    let weights = &weights;
    // The curve scores the first tracks of the final evaluation, one thread.
    let score = move |l: &mut car_racing::LearnerOf<S>, k: u32| {
        let seeds: Vec<u64> = (0..k as u64).map(|i| EVAL_SEED_BASE + i).collect();
        let heads: Vec<&Mlp<S, 300, 300, 3>> = l.deployed_heads().collect();
        let scores = score_tracks_with(weights, &heads, &seeds, 1, deployment);
        Ok(scores.iter().map(|s| s.score).collect())
    };
    // The learner (about 17 MB with room for three heads) is built and run on a
    // control thread with a large stack.
    let (learner, (report, session_stats), given, wrong, start, curve) =
        std::thread::scope(|scope| {
            let (dsess, scores) = (&dsess, &scores);
            let handle = std::thread::Builder::new()
                .name("dcoach-tick".into())
                .stack_size(crate::learner::LEARNER_STACK)
                .spawn_scoped(scope, move || {
                    let mut learner =
                        Box::new(car_racing::LearnerOf::<S>::new(lcfg, opts.run.seed));
                    let start =
                        crate::session::prepare(dsess, "car-racing", &mut learner, opts.run.seed)?;
                    let world_seed = crate::session::resumed_seed(opts.run.seed, start.tick);
                    let mut run_cfg = run_cfg;
                    run_cfg.max_ticks = Some(ticks.saturating_sub(start.tick));
                    let mut record = options::start_record(
                        "car-racing",
                        [
                            S,
                            car_racing::H1,
                            car_racing::H2,
                            car_racing::A,
                            car_racing::K,
                        ],
                        opts,
                        world_seed,
                        rate,
                        learner.config(),
                        &settings,
                        ticks,
                    )?;
                    record["encoder"] = json!(enc_path.display().to_string());
                    record["mirror"] = json!(mirror);
                    record["motion_frames"] = json!(motion_frames::<S>());
                    record["teaching_tracks"] = json!(teaching_tracks);
                    put_teacher_params(&mut record, &teacher_params);
                    record["encoder_sha256"] = json!(crate::files::params_sha256(weights.params()));
                    let world = RefCell::new(CarRacing::with_run_seed(wcfg, world_seed));
                    let mut teacher =
                        CarRacingTeacher::new(&world, teacher_params, settings, world_seed);
                    teacher.t = start.tick;
                    let mut observer = PixelObserver::new(CarRacingCamera::new(&world), *weights)?;
                    observer.mirror = mirror;
                    let mut hal = Hal {
                        observer,
                        actuator: CarRacingActuator::new(&world),
                        input: teacher,
                        monitor: CarRacingMonitor::new(&world),
                        clock: options::DeskClock::new(opts.world.realtime),
                    };
                    let (session, curve) = super::alone::with_scorer(
                        plan,
                        &mut learner,
                        start.tick,
                        rate,
                        dsess.opts.wait_when_full,
                        super::alone::Metric::Return,
                        scores,
                        score,
                        |learner, scorer| {
                            crate::console::with_printer(
                                opts.run.print_episodes,
                                super::alone::Metric::Return,
                                |sink| {
                                    crate::session::run_session(
                                        learner,
                                        &mut hal,
                                        &run_cfg,
                                        dsess,
                                        "car-racing",
                                        record,
                                        &start,
                                        sink,
                                        scorer,
                                    )
                                },
                            )
                        },
                    );
                    let (report, st) = session?;
                    let (given, wrong) = (hal.input.model.given, hal.input.model.wrong);
                    Ok::<_, String>((learner, (report, st), given, wrong, start, curve))
                })
                .map_err(|e| format!("cannot start the control thread: {e}"))?;
            handle
                .join()
                .map_err(|_| "the control thread panicked (motors were stopped)".to_string())?
        })?;

    // The final policy, without teacher, on tracks no run trains on.
    let seeds: Vec<u64> = (0..opts.world.eval_episodes as u64)
        .map(|k| EVAL_SEED_BASE + k)
        .collect();
    let heads: Vec<&Mlp<S, 300, 300, 3>> = learner.deployed_heads().collect();
    let scores = score_tracks_with(
        weights,
        &heads,
        &seeds,
        opts.world.eval_threads.max(1),
        deployment,
    );
    let final_returns: Vec<f64> = scores.iter().map(|s| s.score).collect();
    let sha = crate::files::learner_sha256(&learner);
    let policy = || {
        let es = EncoderWeights::shape();
        let ps = car_racing::shape_of::<S>();
        let mut buf = vec![
            0u8;
            model::bundle_len(
                &es,
                EncoderWeights::PARAMS,
                &ps,
                Mlp::<S, 300, 300, 3>::PARAMS,
                heads.len(),
                deployment
            )
        ];
        let params: Vec<&[f32]> = heads.iter().map(|h| h.params()).collect();
        let n = model::write_bundle(&es, weights.params(), &ps, &params, deployment, &mut buf)
            .map_err(|e| e.to_string())?;
        buf.truncate(n);
        Ok(buf)
    };
    let mut summary = summary::summary_json(&summary::SummaryParts {
        opts,
        rate_hz: rate,
        learner: &lcfg,
        buffer_capacity: learner.buffer.capacity(),
        stats: &learner.stats,
        feedback: &settings,
        given,
        wrong,
        report: &report,
        final_returns: &final_returns,
        sha: &sha,
        start: &start,
        session: &session_stats,
        track_fraction: false,
        alone: super::alone::summary_json(&curve, plan, super::alone::Metric::Return),
    });
    summary["config"]["encoder"] = json!(enc_path.display().to_string());
    summary["config"]["no_progress_steps"] = json!(opts.world.no_progress_steps);
    put_teacher_params(&mut summary["config"], &teacher_params);
    summary["config"]["settings"] = json!(if opts.world.refined {
        "refined"
    } else {
        "paper"
    });
    summary["config"]["mirror"] = json!(mirror);
    summary["config"]["motion_frames"] = json!(motion_frames::<S>());
    summary["config"]["teaching_tracks"] = json!(teaching_tracks);
    summary["deployed_symmetric"] = json!(deployment == Deployment::Symmetric);
    Ok(summary::finish(
        opts,
        policy,
        summary,
        report,
        final_returns,
        sha,
        &session_stats,
    ))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_settings_name_without_flags_is_its_value_and_a_flag_changes_one_field() {
        let mut o = DeskOptions {
            world: options::WorldOptions {
                sim: options::World::CarRacing,
                ..Default::default()
            },
            ..Default::default()
        };
        assert_eq!(Settings::of(&o), Settings::paper());
        o.world.refined = true;
        assert_eq!(Settings::of(&o), Settings::refined());
        o.learner.mirror = Some(false);
        let s = Settings::of(&o);
        assert!(!s.mirror);
        assert_eq!(Settings { mirror: true, ..s }, Settings::refined());
    }

    #[test]
    fn the_refined_teacher_takes_bends_slower_and_eases_off_and_the_flags_override_both() {
        let mut o = DeskOptions {
            world: options::WorldOptions {
                sim: options::World::CarRacing,
                ..Default::default()
            },
            ..Default::default()
        };
        let default = PursuitParams::default();
        assert_eq!(Settings::of(&o).teacher, default);
        o.world.refined = true;
        let r = Settings::of(&o).teacher;
        assert_eq!(r, PursuitParams::refined());
        assert!(r.a_lat < default.a_lat);
        assert!(r.gas_gain > 0.0);
        assert_eq!(default.gas_gain, 0.0, "the default teacher floors it");
        assert!(r.horizon_max > 0.0);
        assert_eq!(default.horizon_max, 0.0, "no preview limit by default");
        assert_eq!(
            PursuitParams {
                a_lat: default.a_lat,
                gas_gain: default.gas_gain,
                horizon_max: default.horizon_max,
                ..r
            },
            default
        );
        o.teacher.horizon_max = Some(0.0);
        assert_eq!(Settings::of(&o).teacher.horizon_max, 0.0);
        o.teacher.horizon_max = None;
        o.teacher.lateral_accel = Some(150.0);
        o.teacher.gas_gain = Some(0.0);
        assert_eq!(Settings::of(&o).teacher.a_lat, 150.0);
        assert_eq!(Settings::of(&o).teacher.gas_gain, 0.0);
        o.world.refined = false;
        o.teacher.gas_gain = Some(0.2);
        assert_eq!(Settings::of(&o).teacher.a_lat, 150.0);
        assert_eq!(Settings::of(&o).teacher.gas_gain, 0.2);
    }

    #[test]
    fn the_refined_settings_teach_two_heads_the_paper_one_and_the_flag_overrides_both() {
        let mut o = DeskOptions {
            world: options::WorldOptions {
                sim: options::World::CarRacing,
                ..Default::default()
            },
            ..Default::default()
        };
        assert_eq!(Settings::of(&o).learner.heads, 1);
        o.world.refined = true;
        assert_eq!(Settings::of(&o).learner.heads, car_racing::REFINED_HEADS);
        assert_eq!(car_racing::REFINED_HEADS, 2);
        // Taking turns at driving, a track each; the flag overrides it.
        assert_eq!(Settings::of(&o).learner.turn_episodes, 1);
        o.learner.turn_episodes = Some(0);
        assert_eq!(Settings::of(&o).learner.turn_episodes, 0);
        o.learner.heads = Some(1);
        assert_eq!(Settings::of(&o).learner.heads, 1);
        o.world.refined = false;
        o.learner.heads = Some(3);
        assert_eq!(Settings::of(&o).learner.heads, 3);
        assert_eq!(car_racing::Learner::MAX_HEADS, 3);
    }

    #[test]
    fn the_refined_heads_see_the_views_motion_the_papers_do_not_and_the_flag_overrides_both() {
        let mut o = DeskOptions {
            world: options::WorldOptions {
                sim: options::World::CarRacing,
                ..Default::default()
            },
            ..Default::default()
        };
        assert!(!Settings::of(&o).motion, "the paper's head sees the latent");
        o.world.refined = true;
        assert!(Settings::of(&o).motion);
        o.learner.motion = Some(false);
        assert!(!Settings::of(&o).motion);
        o.world.refined = false;
        o.learner.motion = Some(true);
        assert!(Settings::of(&o).motion);
        assert_eq!(motion_frames::<{ car_racing::MOTION_S }>(), 4);
        assert_eq!(motion_frames::<{ car_racing::S }>(), 0);
        assert_eq!(car_racing::MOTION_S, 2 * car_racing::S);
    }
}
