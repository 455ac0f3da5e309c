//! An experiment on the refined Car Racing settings with motion in the
//! head's input: the head sees [z_t, c*(z_t - z_{t-lag})] (512 inputs, z the
//! frozen encoder's latent), so the change between frames (speed, turn rate) is
//! given explicitly; prints the mean return per simulated minute and teacher-free
//! scores of snapshots on unseen tracks (docs/results.md has the figures).
//! `cargo run --release -p dcoach-agent --example car_racing_motion -- KEY=VALUE...`
//! Keys: seed (1), minutes (20), k (4000), e (0.2), dz (0.1), lag (2), c (1),
//! eval (10,15,20), tracks (10), lr (0.003), b (10), single (1: weight of the immediate step).
use dcoach_agent::encoder::LATENT;
use dcoach_agent::learner::{Learner, LearnerConfig};
use dcoach_agent::mapping::FeedbackMapping;
use dcoach_agent::pixel_desk::{world_config, EVAL_SEED_BASE};
use dcoach_agent::pixels::{load_encoder, PixelPipeline};
use dcoach_agent::preset::car_racing;
use dcoach_hw::TeacherSignals;
use dcoach_sims::car_racing::teacher::{PathFollower, PursuitParams};
use dcoach_sims::car_racing::CarRacing;
use dcoach_sims::{FeedbackModel, FeedbackSettings};

mod common;
use common::{per_minute_row, push_episode, score_line, Args};

const S2: usize = 2 * LATENT;
const K: usize = 20000;
type Pol = dcoach_agent::nn::Mlp<S2, 300, 300, 3>;

struct Hist {
    ring: [[f32; LATENT]; 8],
    n: usize,
}
impl Hist {
    fn clear(&mut self) {
        self.n = 0;
    }
    fn input(&mut self, z: &[f32; LATENT], lag: usize, c: f32, out: &mut [f32; S2]) {
        let i = self.n % 8;
        self.ring[i] = *z;
        let j = if self.n >= lag { (self.n - lag) % 8 } else { 0 };
        let old = if self.n >= lag { self.ring[j] } else { *z };
        self.n += 1;
        for d in 0..LATENT {
            out[d] = z[d];
            out[LATENT + d] = c * (z[d] - old[d]);
        }
    }
}

fn score(pipe: &mut PixelPipeline, pol: &Pol, seeds: &[u64], lag: usize, c: f32) -> Vec<f64> {
    let mut acts: Box<dcoach_agent::nn::Activations<S2, 300, 300, 3>> =
        Box::new(bytemuck::Zeroable::zeroed());
    let mut world = CarRacing::new(world_config(None), 0);
    let mut h = Hist {
        ring: [[0.0; LATENT]; 8],
        n: 0,
    };
    let mut z = [0.0f32; LATENT];
    let mut x = [0.0f32; S2];
    let mut out = Vec::new();
    for s in seeds {
        world.reset(*s);
        h.clear();
        loop {
            pipe.encode_rgb(world.frame(), &mut z);
            h.input(&z, lag, c, &mut x);
            pol.forward(&x, &mut acts);
            let a: [f32; 3] = car_racing::clip_action(&acts.y);
            if world.step(a).end.is_some() {
                break;
            }
        }
        out.push(world.episode_return);
    }
    out
}

fn run(a: &Args) {
    let num = |k: &str, d: f64| a.num(k, d);
    let weights = load_encoder("models/encoder-car-racing.dcm".as_ref()).unwrap();
    let seed = num("seed", 1.0) as u64;
    let minutes = num("minutes", 20.0);
    let lag = num("lag", 2.0) as usize;
    let c = num("c", 1.0) as f32;
    let e = num("e", 0.2) as f32;
    let dz = num("dz", 0.1);
    let tracks = num("tracks", 10.0) as u64;
    let evals = a.list("eval", "10,15,20");
    let mut cfg: LearnerConfig = car_racing::refined();
    cfg.optimizer.lr = num("lr", 0.003) as f32;
    cfg.buffer_capacity = num("k", 4000.0) as u32;
    cfg.error_magnitude = e;
    cfg.single_step = num("single", 1.0) as f32;
    cfg.buffer_update_interval = num("b", 10.0) as u32;
    let settings = FeedbackSettings {
        alpha: 0.6,
        tau: 1.5e-5,
        p_err: 0.0,
        dead_zone: [dz; dcoach_sims::MAX_DIMS],
    };
    let rate = car_racing::RATE_HZ;
    let ticks = (minutes * 60.0 * rate).round() as u64;
    let mut learner: Box<Learner<S2, 300, 300, 3, K>> = Box::new(Learner::new(cfg, seed));
    let mut pipe = PixelPipeline::boxed(weights);
    let mut epipe = PixelPipeline::boxed(weights);
    let mut world = CarRacing::with_run_seed(world_config(None), seed);
    let mut follower = PathFollower::new(PursuitParams::default());
    let mut model = FeedbackModel::new(settings, 3, seed);
    let mapping = FeedbackMapping::decoupled(3);
    let mut hist = Hist {
        ring: [[0.0; LATENT]; 8],
        n: 0,
    };
    let (mut z, mut x, mut act) = ([0.0f32; LATENT], [0.0f32; S2], [0.0f32; 3]);
    let mut sig = TeacherSignals::default();
    let mut per_min: Vec<Vec<f64>> = vec![Vec::new(); minutes.ceil() as usize];
    let mut next_eval = 0;
    let mut all = Vec::new();
    for t in 0..ticks {
        pipe.encode_rgb(world.frame(), &mut z);
        hist.input(&z, lag, c, &mut x);
        learner.act(&x, &mut act);
        let teacher = follower.action(&world.track, &world.car);
        model.correct(t, &teacher, &act, &mut sig);
        let mut h = [0.0f32; 3];
        mapping.correction(sig.held, &mut h);
        let st = world.step(act);
        learner.learn(t, &x, &act, &h);
        if st.end.is_some() {
            push_episode(&mut per_min, t, rate, world.episode_return);
            world.next_episode();
            follower.reset();
            hist.clear();
        }
        let minute_now = (t + 1) as f64 / rate / 60.0;
        if next_eval < evals.len() && minute_now >= evals[next_eval] - 1e-9 {
            let seeds: Vec<u64> = (0..tracks).map(|k| EVAL_SEED_BASE + k).collect();
            let s = score(&mut epipe, &learner.policy, &seeds, lag, c);
            let (line, m) = score_line(&s);
            println!("EVAL minute {:.1}: {line}", evals[next_eval]);
            all.push(m);
            next_eval += 1;
        }
    }
    println!(
        "TAUGHT per minute: {} | corrections {} | mean of evals {:.1}",
        per_minute_row(&per_min),
        learner.stats.corrections,
        all.iter().sum::<f64>() / all.len().max(1) as f64
    );
}

fn main() {
    let a = Args::from_env();
    common::on_big_stack(move || run(&a));
}
