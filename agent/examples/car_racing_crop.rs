//! Car Racing from pixels with the head seeing the latent beside a coarse
//! crop of the view around and ahead of the car: the shipped
//! `--settings refined` teaching (two heads taking turns, mirror twins into
//! the immediate step after 6 minutes, Adam, a weight average over 2,000
//! ticks; the sweep's shipped line) with the head's input widened by 64
//! block means of the gray frame. Scores the mean of both heads' averages,
//! made symmetric, on tracks 0..99, as `car_racing_sweep ... HEADS SYM` does.
//! `cargo run --release -p dcoach-agent --example car_racing_crop -- KEY=VALUE...`
//! Keys: seed (1), crop (0: the latent only, the sweep's run to the digit;
//! 1: the latent and the crop), cb (pixels per block side: 4; the crop is
//! 8×8 blocks, centred on the car's column), ctop (the crop's top row of
//! the 64×64 frame: 56 − 8·cb, so it ends at the indicator bar), cscale
//! (each block's mean gray, minus 0.5, times this: 20; the road is then
//! about −2, the grass +2.7, as large as the latent's typical entries), minutes (20), tracks
//! (100), tbase (0), motion (1: instead of the crop, the head also sees the
//! view's motion, the latent's change since four frames back, as
//! `--settings refined` does; the past runs on across teaching episodes, as
//! the runtime's camera stream does, and each scored track starts afresh:
//! `dcoach-robot --settings refined` and `dcoach eval` to the digit), e and dz (per dimension, the step and the dead zone:
//! 0.2,0.2,0.2 and 0.05,0.1,0), encoder (models/encoder-car-racing.dcm).

use dcoach_agent::encoder::{INPUT, LATENT, SIDE};
use dcoach_agent::learner::{Learner, LearnerConfig};
use dcoach_agent::mapping::FeedbackMapping;
use dcoach_agent::nn::{Activations, Mlp};
use dcoach_agent::optim::OptimizerKind;
use dcoach_agent::pixel_desk::world_config;
use dcoach_agent::pixels::{load_encoder, mirror_sign, symmetric_mean, PixelPipeline};
use dcoach_agent::preset::car_racing;
use dcoach_hw::TeacherSignals;
use dcoach_sims::car_racing::teacher::{PathFollower, PursuitParams};
use dcoach_sims::car_racing::{CarRacing, CarRacingConfig};
use dcoach_sims::{FeedbackModel, FeedbackSettings};

mod common;
use common::{per_minute_row, push_episode, score_line, Args};

/// Blocks per side of the crop.
const CB: usize = 8;
/// Crop features.
const C: usize = CB * CB;

/// Where the crop is and how its blocks are scaled.
#[derive(Clone, Copy)]
struct Crop {
    on: bool,
    block: usize,
    top: usize,
    scale: f32,
}

impl Crop {
    /// The features of one preprocessed frame: the latent (already in
    /// `f[..LATENT]`) and, past it, the crop's block means.
    fn fill<const F: usize>(&self, gray: &[f32; INPUT], f: &mut [f32; F]) {
        if !self.on {
            return;
        }
        let b = self.block;
        let left = SIDE / 2 - CB * b / 2;
        let norm = 1.0 / (b * b) as f32;
        for by in 0..CB {
            for bx in 0..CB {
                let mut s = 0.0f32;
                for dy in 0..b {
                    let row = (self.top + by * b + dy) * SIDE + left + bx * b;
                    s += gray[row..row + b].iter().sum::<f32>();
                }
                f[LATENT + by * CB + bx] = (s * norm - 0.5) * self.scale;
            }
        }
    }
}

/// What the head sees: the latent of the frame, and past it either the
/// crop ([`Crop`]) or, with `motion`, the view's motion as the runtime's
/// `PixelObserver` makes it (`PixelPipeline::features`: the latent's change
/// over `motion::MOTION_FRAMES` frames), mirrored views alike.
struct View {
    pipe: Box<PixelPipeline>,
    crop: Crop,
    motion: bool,
}

impl View {
    fn new(weights: dcoach_agent::encoder::EncoderWeights, crop: Crop, motion: bool) -> Self {
        View {
            pipe: PixelPipeline::boxed(weights),
            crop,
            motion,
        }
    }

    /// A new scored track: the view's past is forgotten.
    fn reset(&mut self) {
        self.pipe.reset_motion();
    }

    /// The features of `frame`, and of its mirror into `fm` when asked.
    fn observe<const F: usize>(
        &mut self,
        frame: &[u8],
        f: &mut [f32; F],
        fm: Option<&mut [f32; F]>,
    ) {
        if self.motion {
            self.pipe
                .frame
                .copy_from_slice(&frame[..dcoach_agent::preprocess::FRAME_BYTES]);
            // (The refined settings teach mirror twins: the mirror's motion too.)
            self.pipe.features(f, true);
            if let Some(fm) = fm {
                self.pipe.mirrored_features(fm);
            }
            return;
        }
        let z: &mut [f32; LATENT] = (&mut f[..LATENT]).try_into().unwrap();
        self.pipe.encode_rgb(frame, z);
        self.crop.fill(&self.pipe.gray, f);
        if let Some(fm) = fm {
            self.mirrored(fm);
        }
    }

    /// The mirrored view's features of the last frame.
    fn mirrored<const F: usize>(&mut self, fm: &mut [f32; F]) {
        if self.motion {
            self.pipe.mirrored_features(fm);
            return;
        }
        let zm: &mut [f32; LATENT] = (&mut fm[..LATENT]).try_into().unwrap();
        self.pipe.encode_mirrored(zm);
        self.crop.fill(&self.pipe.mirrored, fm);
    }
}

/// Teacher-free scores on `seeds` of the mean of `heads`, each made
/// symmetric, as `PixelDriver::act_heads` drives them.
fn score<const F: usize>(
    view: &mut View,
    heads: &[&Mlp<F, 300, 300, 3>],
    seeds: &[u64],
) -> Vec<f64> {
    let mut acts: Box<Activations<F, 300, 300, 3>> = Box::new(bytemuck::Zeroable::zeroed());
    let mut world = CarRacing::new(world_config(None), 0);
    let (mut f, mut fm) = ([0.0f32; F], [0.0f32; F]);
    let mut out = Vec::new();
    for &s in seeds {
        world.reset(s);
        view.reset();
        let mut total = 0.0;
        loop {
            view.observe(world.frame(), &mut f, Some(&mut fm));
            let mut sum = [0.0f32; 3];
            for h in heads {
                h.forward(&f, &mut acts);
                let y = acts.y;
                h.forward(&fm, &mut acts);
                let y = symmetric_mean(&y, &acts.y);
                for (a, v) in sum.iter_mut().zip(y) {
                    *a += v;
                }
            }
            let n = heads.len() as f32;
            let st = world.step(car_racing::clip_action(&sum.map(|v| v / n)));
            total += st.reward;
            if st.end.is_some() {
                break;
            }
        }
        out.push(total);
    }
    out
}

fn run<const F: usize>(a: &Args, crop: Crop, motion: bool) {
    let weights = load_encoder(a.get("encoder", "models/encoder-car-racing.dcm").as_ref())
        .unwrap_or_else(|e| panic!("{e}"));
    let seed = a.num("seed", 1.0) as u64;
    let minutes = a.num("minutes", 20.0);
    // The sweep's shipped line: k=8000 dz=0.05,0.1,0 alat=140 adam=1
    // single=1 lr=0.00003 b=10 e=0.2,0.2,0.2 ema=2000 gg=0.1 mirror=1
    // m2until=6 hmax=20 heads=2 alt=1.
    let mut cfg: LearnerConfig = car_racing::config();
    cfg.optimizer.lr = 0.00003;
    cfg.optimizer.kind = OptimizerKind::Adam;
    cfg.buffer_update_interval = 10;
    cfg.batch_size = 100;
    cfg.error_magnitude = 1.0;
    cfg.buffer_capacity = 8000;
    cfg.single_step = 1.0;
    cfg.average_ticks = 2000;
    cfg.twin_immediate_after = (6.0 * 60.0 * car_racing::RATE_HZ).round() as u32;
    cfg.heads = 2;
    cfg.turn_episodes = 1;
    let e = a.list("e", "0.2,0.2,0.2");
    let dz = a.list("dz", "0.05,0.1,0");
    let settings = FeedbackSettings {
        alpha: 0.6,
        tau: 1.5e-5,
        p_err: 0.0,
        dead_zone: [0.0; dcoach_sims::MAX_DIMS],
    };
    let tracks = a.num("tracks", 100.0) as u64;
    let tbase = a.num("tbase", 0.0) as u64;
    let rate = car_racing::RATE_HZ;
    let ticks = (minutes * 60.0 * rate).round() as u64;
    let mut learner: Box<Learner<F, 300, 300, 3, 20000, 2>> = Box::new(Learner::new(cfg, seed));
    let mut view = View::new(weights, crop, motion);
    let mut world = CarRacing::with_run_seed(
        CarRacingConfig {
            track_choice: 1,
            ..world_config(None)
        },
        seed,
    );
    let pp = PursuitParams {
        gas: 1.0,
        slip_max: 6.0,
        a_lat: 140.0,
        gas_gain: 0.1,
        decel: 0.0,
        horizon_max: 20.0,
        ..PursuitParams::default()
    };
    let mut follower = PathFollower::new(pp);
    let mut model = FeedbackModel::new(settings, 3, seed);
    let mapping = FeedbackMapping::decoupled(3);
    let (mut f, mut fm) = ([0.0f32; F], [0.0f32; F]);
    let mut act = [0.0f32; 3];
    let mut sig = TeacherSignals::default();
    let mut per_min: Vec<Vec<f64>> = vec![Vec::new(); minutes.ceil() as usize];
    let mut corrections = 0u64;
    let sign: [f32; 3] = mirror_sign();
    let mut episode = 0u64;
    let t0 = std::time::Instant::now();
    for t in 0..ticks {
        view.observe(world.frame(), &mut f, None);
        learner.act_turn(episode, &f, &mut act);
        let teacher = follower.action(&world.track, &world.car);
        model.correct(t, &teacher, &act, &mut sig);
        let mut h = [0.0f32; 3];
        mapping.correction(sig.held, &mut h);
        for d in 0..3 {
            if ((teacher[d] - act[d]).abs() as f64) <= dz[d] {
                h[d] = 0.0;
            }
            h[d] *= e[d] as f32;
        }
        let st = world.step(act);
        if h.iter().any(|v| *v != 0.0) {
            corrections += 1;
            view.mirrored(&mut fm);
            learner.learn_with_twin(t, &f, &act, &h, Some((&fm, &sign)));
        } else {
            learner.learn(t, &f, &act, &h);
        }
        if st.end.is_some() {
            push_episode(&mut per_min, t, rate, world.episode_return);
            // (The view's past runs on across episodes, as a camera's
            // stream does; each scored track starts afresh.)
            world.next_episode();
            episode += 1;
            follower.reset();
        }
    }
    let seeds: Vec<u64> = (0..tracks).map(|k| tbase + k).collect();
    let heads: Vec<_> = learner.deployed_heads().collect();
    let mut eval_view = View::new(weights, crop, motion);
    let s = score(&mut eval_view, &heads, &seeds);
    println!(
        "HEADS SYM minute {minutes:.1}: {} ({:.0} s wall)",
        score_line(&s).0,
        t0.elapsed().as_secs_f64()
    );
    let lost: Vec<String> = seeds
        .iter()
        .zip(&s)
        .filter(|(_, v)| **v < 850.0)
        .map(|(t, v)| format!("{t}:{v:.0}"))
        .collect();
    println!("  below 850: {}", lost.join(" "));
    println!(
        "TAUGHT per minute: {} | corrections {corrections} | batches {}",
        per_minute_row(&per_min),
        learner.stats.batch_updates
    );
}

fn main() {
    let a = Args::from_env();
    let on = a.num("crop", 0.0) != 0.0;
    let block = a.num("cb", 4.0) as usize;
    assert!((1..=8).contains(&block), "cb: 1..8 pixels");
    let top = a.num("ctop", (56 - CB * block) as f64) as usize;
    assert!(
        top + CB * block <= SIDE,
        "ctop: the crop must fit in the frame"
    );
    let crop = Crop {
        on,
        block,
        top,
        scale: a.num("cscale", 20.0) as f32,
    };
    let motion = a.num("motion", 0.0) != 0.0;
    assert!(!(on && motion), "crop and motion: one at a time");
    if on {
        common::on_big_stack(move || run::<{ LATENT + C }>(&a, crop, false));
    } else if motion {
        common::on_big_stack(move || run::<{ dcoach_agent::motion::MOTION_INPUT }>(&a, crop, true));
    } else {
        common::on_big_stack(move || run::<LATENT>(&a, crop, false));
    }
}
