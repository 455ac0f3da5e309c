//! Car Racing from pixels without the runtime, for sweeping the learner's
//! settings quickly: the same encoder, head, path-following teacher and
//! feedback model as `dcoach-robot --sim car-racing`, with knobs the preset
//! fixes. Prints the mean return per simulated minute and teacher-free
//! scores of snapshots on unseen tracks.
//! `cargo run --release -p dcoach-agent --example car_racing_sweep -- KEY=VALUE...`
//! Keys: encoder (models/encoder-car-racing.dcm), seed (1), minutes (20),
//! lr (0.003), adam (0|1), k (buffer capacity, ≤ 20000: 1000), e (steer,gas,brake: 1,1,1),
//! dz (dead zone per dimension of |a_teacher - a|: 0,0,0), alpha (0.6),
//! tau (1.5e-5), b (10), n (100), eval (minutes to score at: 10,20),
//! tracks (20), tbase (first scoring track: 1000000), threads (1), single (weight of Algorithm 1's immediate step: 1),
//! vband (m/s: pedal feedback only while the speed is off the teacher's
//! target by more than this; 0 = off), consolidate (replay-only steps after
//! teaching, then a last score of the deployed policy, made symmetric with
//! symeval: 0), norm (standardise the latent per
//! dimension with statistics of five teacher tracks: 0|1), smin (0.05: the
//! smallest s.d. used by norm), lrend and lrfrom (lr falls linearly from
//! minute lrfrom to lrend at the end; lrend 0 = constant), ema (the learner's
//! weight average over this many ticks, scored too: 0), gas and slip (the
//! teacher's gas below its speed target and traction-control slip limit:
//! 1, 6), alat and hk (the teacher's lateral acceleration in bends, m/s², and
//! its curvature preview, s: 230, 0.45), gg (the teacher's gas per m/s below
//! its speed target, 0 = full gas: 0), bg (its brake per m/s above the
//! target: 0.05), hmax (its longest curvature preview, m, 0 = none: 0),
//! decel (its braking-distance profile, m/s², 0 = off: 0), lak and lamax
//! (its steering lookahead per unit speed, s, and longest, m: 0.4, 30) and teacher_only
//! (score the teacher alone on the tracks from tbase and stop: 0|1), pert (probability per step
//! that the teacher pushes the car: a burst of plen (30) steps of random
//! actions, a new one every 10, during which the teacher gives no
//! corrections; 0 = never) and pstop (share of pushes that are a full brake
//! instead: 0; pbrake adds that many steps of full brake after each push,
//! leaving the car standing where the push took it: 0), actavg (the weight
//! average drives while teaching, so the teacher corrects the policy that
//! is deployed: 0|1), raw (also score the policy itself, not only its
//! average: 1), anoise (s.d. per dimension of a correlated noise added to
//! the executed action while teaching, DART-style; the teacher corrects the
//! policy's own action: 0,0,0), arho (its step-to-step correlation: 0.9)
//! and ens (minutes at which to keep a copy of the deployed policy; after the
//! last, the average of their outputs is scored: none), emas (more weight
//! averages over these many ticks, scored beside the learner's: none) and
//! tail (a uniform average of the weights from this minute on, scored too:
//! off), mirror (each correction also teaches its left–right mirror: the
//! mirrored view with the steering label negated: 0|1; 2: the mirror joins
//! the buffer only, never the immediate step), m2until (with mirror 1: the
//! twins join the immediate step from this minute on, the buffer only
//! before, `LearnerConfig::twin_immediate_after`; `--settings refined`: 6;
//! here 0), symeval (also score
//! the deployed policy made symmetric: the mean of its action and the
//! mirrored action on the mirrored view: 0|1), symact (the policy made
//! symmetric drives while teaching: 0|1), heads (up to 3: more heads of
//! other seeds learn the same corrections, `LearnerConfig::heads`,
//! `--heads`; the mean of all is scored, also made symmetric: 1), drivemean
//! (with heads 2 or more, their mean drives while teaching instead of the
//! first head, `Learner::act_mean`: 0|1), alt (with heads 2 or more, they
//! take turns driving, this many episodes each, `LearnerConfig::turn_episodes`,
//! `--turn-episodes`; `--settings refined`: 1; here 0), dump (ticks at
//! which to write the gray frame beside its mirror to /tmp/mirror_T.pgm),
//! lowm (per dimension, how far a label may go below the action's lower
//! bound, `LearnerConfig::label_low_slack`, `--label-low-slack`: 0,0,0),
//! zscale (multiply the latent by this, through the encoder's last layer: 1),
//! zstats (print the latent's mean, max, non-zero count and L2 norm every
//! 200 of the first 2000 ticks: 0|1), shift (pixels: each correction also
//! puts into the buffer its view moved sideways by ±s for each s listed, the
//! car and the indicator bar left in place, `Learner::remember`: none) and
//! kshift (the steering label moved towards the road per pixel of shift:
//! 0.02), own (1: a second one-head learner of the second head's seed drives
//! every other track and each learner learns only the corrections of its
//! own tracks; 2: both learn every correction, the second from the latent
//! of enc2; the mean of the two, each made symmetric, is scored: 0),
//! enc2 (the second learner's encoder: none, the first one's latent) and
//! eplen (the teacher ends each teaching episode after this many steps, a
//! new track follows: 0 = at the track's own end), keep (brake rehearsal:
//! up to this many corrections asking for more brake (to a label of at
//! least kb: 0) are kept aside with their mirror twins, and after each other
//! correction, with probability kq (0.1), one kept at random goes into the buffer again,
//! `Learner::remember`, so hard-brake lessons outlive the ring: 0 = off) and
//! lost (the teacher ends a teaching episode once the car has been off the
//! road or driven against the track for this many steps in a row: 0 = never),
//! hard (teaching tracks: each episode drives the hardest of this many
//! candidate tracks, `CarRacingConfig::track_choice`, `--teaching-tracks`: 1)
//! hardstats (print the teaching tracks' mean `Track::hardness` also
//! with hard 1: 0|1), bigt and bige (per dimension: where the teacher's
//! action is more than bigt from the policy's, a correction steps bige
//! instead of e, as a teacher pushing the stick further would: 0,0,0 = off).

use dcoach_agent::encoder::{LATENT, SIDE};
use dcoach_agent::learner::{Learner, LearnerConfig};
use dcoach_agent::mapping::FeedbackMapping;
use dcoach_agent::model::Deployment;
use dcoach_agent::optim::OptimizerKind;
use dcoach_agent::pixel_desk::{score_tracks, score_tracks_with, world_config, EVAL_SEED_BASE};
use dcoach_agent::pixels::{load_encoder, mirror_sign, symmetric_mean, PixelPipeline};
use dcoach_agent::preprocess::mirror_gray;
use dcoach_agent::preset::car_racing;
use dcoach_hw::TeacherSignals;
use dcoach_sims::car_racing::teacher::{evaluate_teacher, PathFollower, PursuitParams};
use dcoach_sims::car_racing::{CarRacing, CarRacingConfig};
use dcoach_sims::{FeedbackModel, FeedbackSettings};

mod common;
use common::{per_minute_row, push_episode, score_line, Args};

fn run<const K: usize>(a: &Args) {
    let mut weights = load_encoder(a.get("encoder", "models/encoder-car-racing.dcm").as_ref())
        .unwrap_or_else(|e| panic!("{e}"));
    // Scaling the last conv layer by c > 0 scales the latent by c (ReLU is
    // positively homogeneous).
    let zscale = a.num("zscale", 1.0) as f32;
    let last = dcoach_agent::encoder::Conv::<8, 4>::PARAMS;
    let n = dcoach_agent::encoder::EncoderWeights::PARAMS;
    for p in &mut weights.params_mut()[n - last..] {
        *p *= zscale;
    }
    let seed = a.num("seed", 1.0) as u64;
    let minutes = a.num("minutes", 20.0);
    let mut cfg: LearnerConfig = car_racing::config();
    cfg.optimizer.lr = a.num("lr", 0.003) as f32;
    if a.num("adam", 0.0) != 0.0 {
        cfg.optimizer.kind = OptimizerKind::Adam;
    }
    cfg.buffer_update_interval = a.num("b", 10.0) as u32;
    cfg.batch_size = a.num("n", 100.0) as u16;
    cfg.error_magnitude = 1.0;
    cfg.buffer_capacity = a.num("k", 1000.0) as u32;
    cfg.single_step = a.num("single", 1.0) as f32;
    cfg.average_ticks = a.num("ema", 0.0) as u32;
    // Labels may go this far below each dimension's lower bound (the
    // executed action stays within the bounds).
    for (d, m) in a.list("lowm", "0,0,0").iter().enumerate() {
        cfg.label_low_slack[d] = *m as f32;
    }
    // The refined settings' schedule is m2until=6; mirror=2 never lets the
    // twin into the immediate step.
    cfg.twin_immediate_after = if a.num("mirror", 0.0) == 2.0 {
        u32::MAX
    } else {
        (a.num("m2until", 0.0) * 60.0 * car_racing::RATE_HZ).round() as u32
    };
    let e = a.list("e", "1,1,1");
    let dz = a.list("dz", "0,0,0");
    let bigt = a.list("bigt", "0,0,0");
    let bige = a.list("bige", "0,0,0");
    let settings = FeedbackSettings {
        alpha: a.num("alpha", 0.6),
        tau: a.num("tau", 1.5e-5),
        p_err: 0.0,
        dead_zone: [0.0; dcoach_sims::MAX_DIMS],
    };
    let evals: Vec<f64> = a.list("eval", "10,20");
    let tracks = a.num("tracks", 20.0) as u64;
    let tbase = a.num("tbase", EVAL_SEED_BASE as f64) as u64;
    let threads = a.num("threads", 1.0) as usize;
    let rate = car_racing::RATE_HZ;
    let ticks = (minutes * 60.0 * rate).round() as u64;

    // heads=N (up to 3): N heads learn the same corrections
    // (`LearnerConfig::heads`, `--heads`); the mean of all is scored too.
    cfg.heads = a.num("heads", 1.0) as u8;
    // alt=N: the heads take turns driving while teaching, N episodes each
    // (`LearnerConfig::turn_episodes`, `--turn-episodes`).
    cfg.turn_episodes = a.num("alt", 0.0) as u32;
    let mut learner: Box<Learner<LATENT, 300, 300, 3, K, 2>> = Box::new(Learner::new(cfg, seed));
    // own=1: a second one-head learner (of the second head's seed) drives
    // every other track and learns only the corrections of its own tracks,
    // as a separate run would; the first learns only those of its own.
    let own = a.num("own", 0.0);
    let mut other: Option<Box<Learner<LATENT, 300, 300, 3, K, 2>>> = (own != 0.0).then(|| {
        let mut c = cfg;
        c.heads = 1;
        c.turn_episodes = 0;
        Box::new(Learner::new(
            c,
            seed.wrapping_add(dcoach_agent::learner::HEAD_SEED_STEP),
        ))
    });
    let mut pipe = PixelPipeline::boxed(weights);
    // own=2: both learners learn every correction, the second from the
    // latent of enc2 (without enc2: the first encoder's, not encoded twice).
    let enc2 = a.get("enc2", "");
    let weights2 = if enc2.is_empty() {
        weights
    } else {
        load_encoder(enc2.as_ref()).unwrap_or_else(|e| panic!("{e}"))
    };
    let mut pipe2 = (own > 0.0 && !enc2.is_empty()).then(|| PixelPipeline::boxed(weights2));
    let mut z2 = [0.0f32; LATENT];
    let mut z2_m = [0.0f32; LATENT];
    // Teaching tracks: the hardest of `hard` candidates per episode.
    let hard = a.num("hard", 1.0) as u32;
    let mut world = CarRacing::with_run_seed(
        CarRacingConfig {
            track_choice: hard,
            ..world_config(None)
        },
        seed,
    );
    // The teaching tracks' mean hardness, worked out only when printed.
    let hard_stats = hard > 1 || a.num("hardstats", 0.0) != 0.0;
    let hardness = |w: &CarRacing| if hard_stats { w.track.hardness() } else { 0.0 };
    let mut hard_sum = hardness(&world);
    let pp = PursuitParams {
        gas: a.num("gas", 1.0),
        slip_max: a.num("slip", 6.0),
        a_lat: a.num("alat", PursuitParams::default().a_lat),
        horizon_k: a.num("hk", PursuitParams::default().horizon_k),
        gas_gain: a.num("gg", 0.0),
        brake_gain: a.num("bg", PursuitParams::default().brake_gain),
        decel: a.num("decel", 0.0),
        horizon_max: a.num("hmax", 0.0),
        la_max: a.num("lamax", PursuitParams::default().la_max),
        la_k: a.num("lak", PursuitParams::default().la_k),
        ..PursuitParams::default()
    };
    if a.num("teacher_only", 0.0) != 0.0 {
        teacher_alone(pp, tbase, tracks);
        return;
    }
    let mut follower = PathFollower::new(pp);
    let mut model = FeedbackModel::new(settings, 3, seed);
    let mapping = FeedbackMapping::decoupled(3);
    let mut z = [0.0f32; LATENT];
    let mut act = [0.0f32; 3];
    let mut sig = TeacherSignals::default();
    let mut per_min: Vec<Vec<f64>> = vec![Vec::new(); minutes.ceil() as usize];
    let mut corrections = 0u64;
    let mut next_eval = 0usize;
    let t0 = std::time::Instant::now();
    let (zm, zs) = if a.num("norm", 0.0) != 0.0 {
        latent_stats(&mut pipe, a.num("smin", 0.05) as f32)
    } else {
        ([0.0f32; LATENT], [1.0f32; LATENT])
    };
    let norm = a.num("norm", 0.0) != 0.0;
    let vband = a.num("vband", 0.0);
    let (pert, plen, pstop) = (
        a.num("pert", 0.0),
        a.num("plen", 30.0) as u32,
        a.num("pstop", 0.0),
    );
    let pbrake = a.num("pbrake", 0.0) as u32;
    let act_avg = a.num("actavg", 0.0) != 0.0;
    let drive_mean = a.num("drivemean", 0.0) != 0.0;
    let mut episode = 0u64;
    // Read once, not on every tick.
    let bc = a.num("bc", 0.0) != 0.0;
    let zstats = a.num("zstats", 0.0) != 0.0;
    let anoise = a.list("anoise", "0,0,0");
    let arho = a.num("arho", 0.9);
    let mut onoise = [0.0f64; 3];
    let emas: Vec<f64> = if a.get("emas", "").is_empty() {
        Vec::new()
    } else {
        a.list("emas", "")
    };
    let tail = a.num("tail", -1.0);
    let mut tail_n = 0.0f64;
    let mut extra: Vec<Box<car_racing::Policy>> = (0..emas.len() + (tail >= 0.0) as usize)
        .map(|_| boxed_copy(&learner.policy))
        .collect();
    let snaps: Vec<f64> = if a.get("ens", "").is_empty() {
        Vec::new()
    } else {
        a.list("ens", "")
    };
    let mut next_snap = 0usize;
    let mut ensemble: Vec<Box<car_racing::Policy>> = Vec::new();
    let score_raw = a.num("raw", 1.0) != 0.0;
    let mirror = a.num("mirror", 0.0);
    let symeval = a.num("symeval", 0.0) != 0.0;
    let symact = a.num("symact", 0.0) != 0.0;
    let dump: Vec<f64> = if a.get("dump", "").is_empty() {
        Vec::new()
    } else {
        a.list("dump", "")
    };
    let shifts: Vec<f64> = if a.get("shift", "").is_empty() {
        Vec::new()
    } else {
        a.list("shift", "")
    };
    let kshift = a.num("kshift", 0.02) as f32;
    // eplen=N: the teacher ends each teaching episode after N steps (a new
    // track then, as the runtime's END_EPISODE does; 0: the track's own end).
    let eplen = a.num("eplen", 0.0) as u32;
    // lost=N: the teacher ends the teaching episode (a new track follows)
    // once the car has been off the road, or driven against the track
    // faster than 5 m/s, for N steps in a row, as a person would reset a
    // car that is lost (0: never).
    let lost = a.num("lost", 0.0) as u32;
    let (mut off_run, mut back_run, mut lost_eps) = (0u32, 0u32, 0u64);
    let mut lost_follower: Option<PathFollower> = None;
    let keep = a.num("keep", 0.0) as usize;
    let (kq, kb) = (a.num("kq", 0.1), a.num("kb", 0.0) as f32);
    let mut kept: Vec<([f32; LATENT], [f32; LATENT], [f32; 3])> = Vec::new();
    let mut kept_next = 0usize;
    let mut rehearsed = 0u64;
    let mut krng = <rand_pcg::Pcg64Mcg as rand::SeedableRng>::seed_from_u64(seed ^ 0x0B_4A6E_5EED);
    let mut gray_m = [0.0f32; dcoach_agent::encoder::INPUT];
    let mut z_m = [0.0f32; LATENT];
    let sign: [f32; 3] = mirror_sign();
    let mut prng =
        <rand_pcg::Pcg64Mcg as rand::SeedableRng>::seed_from_u64(seed ^ 0x005E_ED0F_9E57);
    let mut push_left = 0u32;
    let mut push_act = [0.0f32; 3];
    let mut pushes = 0u64;

    let (lr0, lr_end, lr_from) = (
        cfg.optimizer.lr,
        a.num("lrend", 0.0) as f32,
        a.num("lrfrom", 0.0),
    );
    for t in 0..ticks {
        if lr_end > 0.0 {
            let m = t as f64 / rate / 60.0;
            if m >= lr_from {
                let f = ((m - lr_from) / (minutes - lr_from)).min(1.0) as f32;
                let mut c = *learner.config();
                c.optimizer.lr = lr0 + f * (lr_end - lr0);
                learner.set_config(c);
            }
        }
        pipe.encode_rgb(world.frame(), &mut z);
        for d in 0..LATENT {
            z[d] = (z[d] - zm[d]) / zs[d];
        }
        match pipe2.as_mut() {
            Some(p2) => p2.encode_rgb(world.frame(), &mut z2),
            None if own > 0.0 => z2 = z,
            None => {}
        }
        if zstats && t < 2000 && t % 200 == 0 {
            let m = z.iter().sum::<f32>() / LATENT as f32;
            let mx = z.iter().cloned().fold(0.0f32, f32::max);
            let nz = z.iter().filter(|v| **v > 0.0).count();
            let l2 = z.iter().map(|v| v * v).sum::<f32>().sqrt();
            println!("z t={t}: mean {m:.3} max {mx:.3} nonzero {nz} l2 {l2:.2}");
        }
        if act_avg {
            learner.act_deployed(&z, &mut act);
        } else if drive_mean {
            // The heads' mean drives while teaching (labels around it).
            learner.act_mean(&z, &mut act);
        } else if symact {
            // The policy made symmetric drives while teaching too.
            learner.act(&z, &mut act);
            pipe.encode_mirrored(&mut z_m);
            let mut am = [0.0f32; 3];
            learner.act(&z_m, &mut am);
            act = symmetric_mean(&act, &am);
        } else if let Some(o) = other.as_mut().filter(|_| !episode.is_multiple_of(2)) {
            o.act(&z2, &mut act);
        } else {
            learner.act_turn(episode, &z, &mut act);
        }
        let teacher = follower.action(&world.track, &world.car);
        model.correct(t, &teacher, &act, &mut sig);
        let mut h = [0.0f32; 3];
        mapping.correction(sig.held, &mut h);
        if vband > 0.0 {
            // Speed feedback: pedal corrections only while the speed is off
            // the teacher's target by more than the band, towards full gas
            // (too slow) or the teacher's braking (too fast).
            let err = world.car.speed() - follower.v_target;
            let target = if err < -vband {
                Some([1.0f32, 0.0])
            } else if err > vband {
                Some([0.0f32, teacher[2].max(0.1)])
            } else {
                None
            };
            for d in 1..3 {
                h[d] = match target {
                    Some(t) if sig.held != 0 && (t[d - 1] - act[d]).abs() as f64 > dz[d] => {
                        (t[d - 1] - act[d]).signum()
                    }
                    _ => 0.0,
                };
            }
        }
        for d in 0..3 {
            if bc && sig.held != 0 {
                h[d] = teacher[d] - act[d];
                continue;
            }
            if ((teacher[d] - act[d]).abs() as f64) <= dz[d] {
                h[d] = 0.0;
            }
            let err = (teacher[d] - act[d]).abs() as f64;
            h[d] *= if bigt[d] > 0.0 && err > bigt[d] {
                bige[d]
            } else {
                e[d]
            } as f32;
        }
        let mut exec = act;
        if anoise.iter().any(|v| *v > 0.0) {
            use rand::RngExt;
            for d in 0..3 {
                let u1: f64 = prng.random_range(1e-12..1.0);
                let u2: f64 = prng.random_range(0.0..1.0);
                let xi = (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos();
                onoise[d] = arho * onoise[d] + (1.0 - arho * arho).sqrt() * anoise[d] * xi;
                exec[d] = (act[d] as f64 + onoise[d]).clamp(
                    car_racing::ACTION_LOW[d] as f64,
                    car_racing::ACTION_HIGH[d] as f64,
                ) as f32;
            }
        }
        if pert > 0.0 {
            use rand::RngExt;
            if push_left == 0 && prng.random::<f64>() < pert {
                push_left = plen + pbrake;
                pushes += 1;
                if prng.random::<f64>() < pstop {
                    push_act = [0.0, 0.0, 1.0];
                } else {
                    // Not the brake: a random action is drawn below.
                    push_act = [0.0; 3];
                }
            }
            if push_left > 0 {
                if push_left <= pbrake {
                    push_act = [0.0, 0.0, 1.0];
                } else if push_act != [0.0, 0.0, 1.0]
                    && (plen + pbrake - push_left).is_multiple_of(10)
                {
                    push_act = [
                        prng.random_range(-1.0f32..=1.0),
                        prng.random_range(0.0f32..=1.0),
                        prng.random_range(0.0f32..=1.0),
                    ];
                }
                push_left -= 1;
                exec = push_act;
                h = [0.0; 3];
            }
        }
        if h.iter().any(|v| *v != 0.0) {
            corrections += 1;
        }
        if dump.contains(&(t as f64)) {
            mirror_gray(&pipe.gray, &mut gray_m);
            let path = format!("/tmp/mirror_{t}.pgm");
            let mut img = format!("P5 {} {} 255\n", 2 * SIDE + 4, SIDE).into_bytes();
            for y in 0..SIDE {
                for x in 0..2 * SIDE + 4 {
                    let v = match x {
                        x if x < SIDE => pipe.gray[y * SIDE + x],
                        x if x < SIDE + 4 => 1.0,
                        x => gray_m[y * SIDE + x - SIDE - 4],
                    };
                    img.push((v * 255.0).round() as u8);
                }
            }
            std::fs::write(&path, img).unwrap();
            println!("wrote {path}: action {act:?} teacher {teacher:?}");
        }
        let st = world.step(exec);
        if let Some(o) = other.as_mut() {
            let corrected = mirror > 0.0 && h.iter().any(|v| *v != 0.0);
            if corrected {
                pipe.encode_mirrored(&mut z_m);
                match pipe2.as_mut() {
                    Some(p2) => p2.encode_mirrored(&mut z2_m),
                    None => z2_m = z_m,
                }
            }
            // own=1: each learns the corrections of its own tracks only
            // (the other one still replays and averages on every tick).
            let odd = !episode.is_multiple_of(2);
            let (first_learns, other_learns) = (own >= 2.0 || !odd, own >= 2.0 || odd);
            let none = [0.0f32; 3];
            let twin = (corrected && first_learns).then_some((&z_m, &sign));
            let h1 = if first_learns { &h } else { &none };
            learner.learn_with_twin(t, &z, &act, h1, twin);
            let twin2 = (corrected && other_learns).then_some((&z2_m, &sign));
            let h2 = if other_learns { &h } else { &none };
            o.learn_with_twin(t, &z2, &act, h2, twin2);
        } else if mirror > 0.0 && h.iter().any(|v| *v != 0.0) {
            if !symact {
                // (symact has mirrored this tick's view already.)
                pipe.encode_mirrored(&mut z_m);
            }
            learner.learn_with_twin(t, &z, &act, &h, Some((&z_m, &sign)));
        } else {
            learner.learn(t, &z, &act, &h);
        }
        if !shifts.is_empty() && h.iter().any(|v| *v != 0.0) {
            // Shift twins: the view moved sideways by ±s pixels about the
            // car (the car and the indicator bar left in place), the
            // steering label moved by kshift per pixel towards the road.
            let y = learner.label(&act, &h);
            for &s in &shifts {
                for dir in [-1i32, 1] {
                    shift_gray(&pipe.gray, &mut gray_m, dir * s as i32);
                    pipe.encoder.encode(&gray_m, &mut z_m);
                    let mut ys = y;
                    ys[0] = (ys[0] + dir as f32 * kshift * s as f32)
                        .clamp(car_racing::ACTION_LOW[0], car_racing::ACTION_HIGH[0]);
                    learner.remember(&z_m, &ys);
                }
            }
        }
        if keep > 0 && h.iter().any(|v| *v != 0.0) {
            use rand::RngExt;
            let y = learner.label(&act, &h);
            if h[2] > 0.0 && y[2] >= kb {
                // (z_m holds this tick's mirrored view: the twin above.)
                if kept.len() < keep {
                    kept.push((z, z_m, y));
                } else {
                    kept[kept_next] = (z, z_m, y);
                    kept_next = (kept_next + 1) % keep;
                }
            } else if !kept.is_empty() && krng.random::<f64>() < kq {
                let (zk, zkm, yk) = &kept[krng.random_range(0..kept.len())];
                rehearsed += 1;
                learner.remember(zk, yk);
                if mirror > 0.0 {
                    let ym: [f32; 3] = core::array::from_fn(|d| sign[d] * yk[d]);
                    learner.remember(zkm, &ym);
                }
            }
        }
        for (k, m) in extra.iter_mut().enumerate() {
            // Uniform (Polyak–Ruppert) average from minute `tail` for the
            // last one when `tail` is set, else exponential over emas[k].
            let beta = if k == emas.len() {
                if (t as f64) < tail * 60.0 * rate {
                    continue;
                }
                tail_n += 1.0;
                1.0 / tail_n as f32
            } else {
                1.0 / emas[k] as f32
            };
            for (w, p) in m.params_mut().iter_mut().zip(learner.policy.params()) {
                *w += beta * (*p - *w);
            }
        }
        let mut is_lost = false;
        if lost > 0 {
            let g = lost_follower.get_or_insert_with(|| PathFollower::new(pp));
            let i = g.nearest(&world.track, world.car.position());
            back_run = if world.speed_along_track(i) < -5.0 {
                back_run + 1
            } else {
                0
            };
            off_run = if world.off_road() { off_run + 1 } else { 0 };
            is_lost = off_run >= lost || back_run >= lost;
        }
        if st.end.is_some() || (eplen > 0 && world.steps >= eplen) || is_lost {
            if is_lost && st.end.is_none() {
                lost_eps += 1;
            }
            (off_run, back_run) = (0, 0);
            if let Some(g) = lost_follower.as_mut() {
                g.reset();
            }
            push_episode(&mut per_min, t, rate, world.episode_return);
            world.next_episode();
            episode += 1;
            hard_sum += hardness(&world);
            follower.reset();
        }
        let minute_now = (t + 1) as f64 / rate / 60.0;
        if next_snap < snaps.len() && minute_now >= snaps[next_snap] - 1e-9 {
            // Every head's deployed network at this minute.
            let per = learner.heads();
            ensemble.extend(learner.deployed_heads().map(boxed_copy));
            next_snap += 1;
            if next_snap == snaps.len() {
                let seeds: Vec<u64> = (0..tracks).map(|k| tbase + k).collect();
                let s = score_ensemble(&weights, &ensemble, &seeds);
                println!("ENSEMBLE of minutes {snaps:?}: {}", score_line(&s).0);
                // The last j snapshots' heads, each made symmetric.
                for j in 2..=snaps.len() {
                    let from = ensemble.len() - j * per;
                    let heads = &ensemble[from..];
                    let s = scores_as(&weights, heads, &seeds, threads, Deployment::Symmetric);
                    let m = &snaps[snaps.len() - j..];
                    println!("ENSEMBLE SYM of minutes {m:?}: {}", score_line(&s).0);
                }
            }
        }
        if next_eval < evals.len() && minute_now >= evals[next_eval] - 1e-9 {
            let seeds: Vec<u64> = (0..tracks).map(|k| tbase + k).collect();
            let sc = if !score_raw {
                Vec::new()
            } else if norm {
                score_norm(&mut pipe, &learner.policy, &seeds, &zm, &zs)
            } else {
                score_tracks(&weights, &learner.policy, &seeds, threads)
            };
            if score_raw {
                let s: Vec<f64> = sc.iter().map(|s| s.score).collect();
                let prog = sc.iter().map(|s| s.progress).sum::<f64>() / sc.len() as f64;
                let steps = sc.iter().map(|s| s.steps as f64).sum::<f64>() / sc.len() as f64;
                let laps = sc.iter().filter(|s| s.steps < 1000).count();
                println!(
                    "  mean progress {prog:.3}, mean steps {steps:.0}, ended before 1000 steps {laps}"
                );
                println!(
                    "EVAL minute {:.1}: {} ({:.0} s wall)",
                    evals[next_eval],
                    score_line(&s).0,
                    t0.elapsed().as_secs_f64()
                );
            }
            if cfg.average_ticks > 0 {
                let s: Vec<f64> = score_tracks(&weights, learner.deployed(), &seeds, threads)
                    .iter()
                    .map(|s| s.score)
                    .collect();
                println!("EMA  minute {:.1}: {}", evals[next_eval], score_line(&s).0);
            }
            if learner.heads() > 1 {
                let heads: Vec<_> = learner.deployed_heads().collect();
                let by = |d| scores_as(&weights, &heads, &seeds, threads, d);
                let s = by(Deployment::Alone);
                println!("HEADS minute {:.1}: {}", evals[next_eval], score_line(&s).0);
                let s = by(Deployment::Symmetric);
                println!(
                    "HEADS SYM minute {:.1}: {}",
                    evals[next_eval],
                    score_line(&s).0
                );
                println!("  below 850: {}", lost_tracks(&s, &seeds, 850.0));
            }
            if let Some(o) = other.as_ref() {
                let members = [(&weights, learner.deployed()), (&weights2, o.deployed())];
                let s = score_members(&members, &seeds);
                println!(
                    "OWN SYM minute {:.1}: {}",
                    evals[next_eval],
                    score_line(&s).0
                );
                println!("  below 850: {}", lost_tracks(&s, &seeds, 850.0));
                let heads = [o.deployed()];
                let s = scores_as(&weights2, &heads, &seeds, threads, Deployment::Symmetric);
                println!(
                    "OTHER SYM minute {:.1}: {}",
                    evals[next_eval],
                    score_line(&s).0
                );
            }
            if symeval {
                let heads = [learner.deployed()];
                let s = scores_as(&weights, &heads, &seeds, threads, Deployment::Symmetric);
                println!("SYM  minute {:.1}: {}", evals[next_eval], score_line(&s).0);
            }
            for (k, m) in extra.iter().enumerate() {
                let s: Vec<f64> = score_tracks(&weights, m, &seeds, threads)
                    .iter()
                    .map(|s| s.score)
                    .collect();
                let name = if k == emas.len() {
                    format!("uniform average from minute {tail}")
                } else {
                    format!("average over {} ticks", emas[k])
                };
                println!(
                    "{name}, minute {:.1}: {}",
                    evals[next_eval],
                    score_line(&s).0
                );
            }
            next_eval += 1;
            if a.num("diag", 0.0) != 0.0 {
                diagnose(&mut pipe, &learner.policy);
            }
        }
    }
    let consolidate = a.num("consolidate", 0.0) as u64;
    if consolidate > 0 {
        // Replay-only steps on the final buffer, the teacher gone (no new pairs).
        let b = cfg.buffer_update_interval.max(1) as u64;
        for i in 0..consolidate {
            learner.learn(i * b, &z, &act, &[0.0; 3]);
        }
        let seeds: Vec<u64> = (0..tracks).map(|k| tbase + k).collect();
        let deployment = if symeval {
            Deployment::Symmetric
        } else {
            Deployment::Alone
        };
        let heads = [learner.deployed()];
        let s = scores_as(&weights, &heads, &seeds, threads, deployment);
        println!(
            "CONSOLIDATED ({consolidate} replay steps, deployed {deployment:?}): {}",
            score_line(&s).0
        );
    }
    println!(
        "TAUGHT per minute: {} | corrections {corrections} | pushes {pushes} | batches {}",
        per_minute_row(&per_min),
        learner.stats.batch_updates
    );
    if lost > 0 {
        println!("LOST teaching episodes ended early {lost_eps}");
    }
    if hard_stats {
        println!(
            "HARD teaching tracks: the hardest of {hard}, mean hardness {:.2} over {} episodes",
            hard_sum / (episode + 1) as f64,
            episode + 1
        );
    }
    if keep > 0 {
        println!(
            "KEPT brake corrections {} | rehearsed {rehearsed}",
            kept.len()
        );
    }
}

/// The teacher alone on the unseen tracks: mean score, steps and runs >= 900.
fn teacher_alone(pp: PursuitParams, tbase: u64, tracks: u64) {
    let runs = evaluate_teacher(pp, (0..tracks).map(|k| tbase + k), false);
    let s: Vec<f64> = runs.iter().map(|r| r.score).collect();
    let steps = runs.iter().map(|r| r.steps as f64).sum::<f64>() / tracks.max(1) as f64;
    println!(
        "TEACHER alone: {} | mean steps {steps:.0}",
        score_line(&s).0
    );
    let seeds: Vec<u64> = (0..tracks).map(|k| tbase + k).collect();
    println!("  below 900: {}", lost_tracks(&s, &seeds, 900.0));
}

/// Per-dimension mean and standard deviation (at least `smin`) of the latent
/// over five teacher-driven tracks (seeds 2,000,000..).
fn latent_stats(pipe: &mut PixelPipeline, smin: f32) -> ([f32; LATENT], [f32; LATENT]) {
    let mut world = CarRacing::new(world_config(None), 0);
    let (mut s1, mut s2, mut n) = ([0.0f64; LATENT], [0.0f64; LATENT], 0.0);
    let mut z = [0.0f32; LATENT];
    for k in 0..5 {
        world.reset(2_000_000 + k);
        let mut f = PathFollower::new(PursuitParams::default());
        loop {
            let a = f.action(&world.track, &world.car);
            pipe.encode_rgb(world.frame(), &mut z);
            for d in 0..LATENT {
                s1[d] += z[d] as f64;
                s2[d] += (z[d] as f64).powi(2);
            }
            n += 1.0;
            if world.step(a).end.is_some() {
                break;
            }
        }
    }
    let m: [f32; LATENT] = core::array::from_fn(|d| (s1[d] / n) as f32);
    let sd: [f32; LATENT] = core::array::from_fn(|d| {
        (((s2[d] / n) - (s1[d] / n).powi(2)).max(0.0).sqrt() as f32).max(smin)
    });
    (m, sd)
}

/// Teacher-free scores on each seed of a driver mapping a 96×96 RGB frame
/// to an action (Gymnasium's episode rules, as `score_tracks`).
fn score_by(
    seeds: &[u64],
    mut act: impl FnMut(&[u8]) -> [f32; 3],
) -> Vec<dcoach_agent::pixel_desk::TrackScore> {
    let mut world = CarRacing::new(world_config(None), 0);
    let mut out = Vec::new();
    for s in seeds {
        world.reset(*s);
        let mut score = 0.0;
        loop {
            let st = world.step(act(world.frame()));
            score += st.reward;
            if st.end.is_some() {
                break;
            }
        }
        out.push(dcoach_agent::pixel_desk::TrackScore {
            seed: *s,
            score,
            steps: world.steps,
            progress: world.visited_count as f64 / world.n_tiles().max(1) as f64,
        });
    }
    out
}

/// Teacher-free scores of the output average of `policies` (then clipped).
fn score_ensemble(
    encoder: &dcoach_agent::encoder::EncoderWeights,
    policies: &[Box<car_racing::Policy>],
    seeds: &[u64],
) -> Vec<f64> {
    let mut acts: Box<dcoach_agent::nn::Activations<LATENT, 300, 300, 3>> =
        Box::new(bytemuck::Zeroable::zeroed());
    let mut pipe = PixelPipeline::boxed(*encoder);
    let mut z = [0.0f32; LATENT];
    let scores = score_by(seeds, |frame| {
        pipe.encode_rgb(frame, &mut z);
        let mut y = [0.0f32; 3];
        for p in policies {
            p.forward(&z, &mut acts);
            for (yd, pd) in y.iter_mut().zip(acts.y) {
                *yd += pd / policies.len() as f32;
            }
        }
        car_racing::clip_action(&y)
    });
    scores.iter().map(|s| s.score).collect()
}

/// The tracks scored below `below`, as `track:score`.
fn lost_tracks(scores: &[f64], seeds: &[u64], below: f64) -> String {
    let v: Vec<String> = seeds
        .iter()
        .zip(scores)
        .filter(|(_, s)| **s < below)
        .map(|(t, s)| format!("{t}:{s:.0}"))
        .collect();
    v.join(" ")
}

/// Teacher-free scores of the mean of several (encoder, head) members, each
/// made symmetric, as `PixelDriver::act_heads` drives heads of one encoder
/// (averaged before the clip, so not one `PixelDriver` per member).
fn score_members(
    members: &[(&dcoach_agent::encoder::EncoderWeights, &car_racing::Policy)],
    seeds: &[u64],
) -> Vec<f64> {
    let mut acts: Box<dcoach_agent::nn::Activations<LATENT, 300, 300, 3>> =
        Box::new(bytemuck::Zeroable::zeroed());
    let mut pipes: Vec<_> = members
        .iter()
        .map(|(e, _)| PixelPipeline::boxed(**e))
        .collect();
    let (mut z, mut zm) = ([0.0f32; LATENT], [0.0f32; LATENT]);
    let scores = score_by(seeds, |frame| {
        let mut sum = [0.0f32; 3];
        for (pipe, (_, p)) in pipes.iter_mut().zip(members) {
            pipe.encode_rgb(frame, &mut z);
            pipe.encode_mirrored(&mut zm);
            p.forward(&z, &mut acts);
            let y = acts.y;
            p.forward(&zm, &mut acts);
            let y = symmetric_mean(&y, &acts.y);
            for (s, v) in sum.iter_mut().zip(y) {
                *s += v;
            }
        }
        let n = members.len() as f32;
        car_racing::clip_action(&sum.map(|v| v / n))
    });
    scores.iter().map(|s| s.score).collect()
}

/// Teacher-free scores with the latent normalised.
fn score_norm(
    pipe: &mut PixelPipeline,
    policy: &car_racing::Policy,
    seeds: &[u64],
    zm: &[f32; LATENT],
    zs: &[f32; LATENT],
) -> Vec<dcoach_agent::pixel_desk::TrackScore> {
    let mut acts: Box<dcoach_agent::nn::Activations<LATENT, 300, 300, 3>> =
        Box::new(bytemuck::Zeroable::zeroed());
    let mut z = [0.0f32; LATENT];
    score_by(seeds, |frame| {
        pipe.encode_rgb(frame, &mut z);
        for d in 0..LATENT {
            z[d] = (z[d] - zm[d]) / zs[d];
        }
        policy.forward(&z, &mut acts);
        car_racing::clip_action(&acts.y)
    })
}

/// Teacher-free scores of the mean of `heads`, each driven as `d` says.
fn scores_as<P: std::borrow::Borrow<car_racing::Policy> + Sync>(
    encoder: &dcoach_agent::encoder::EncoderWeights,
    heads: &[P],
    seeds: &[u64],
    threads: usize,
    d: Deployment,
) -> Vec<f64> {
    score_tracks_with(encoder, heads, seeds, threads, d)
        .iter()
        .map(|s| s.score)
        .collect()
}

/// A boxed copy of `policy`'s weights (672 KB: not through the stack).
fn boxed_copy(policy: &car_racing::Policy) -> Box<car_racing::Policy> {
    let mut p: Box<car_racing::Policy> = Box::new(bytemuck::Zeroable::zeroed());
    p.params_mut().copy_from_slice(policy.params());
    p
}

/// Mean action and share of braking steps, teacher-free, on three unseen tracks.
fn diagnose(pipe: &mut PixelPipeline, policy: &car_racing::Policy) {
    let mut acts: Box<dcoach_agent::nn::Activations<LATENT, 300, 300, 3>> =
        Box::new(bytemuck::Zeroable::zeroed());
    let mut world = CarRacing::new(world_config(None), 0);
    let mut z = [0.0f32; LATENT];
    for k in 0..3 {
        world.reset(EVAL_SEED_BASE + k);
        let (mut sum, mut raw, mut braking, mut n) = ([0.0f64; 3], [0.0f64; 3], 0u32, 0u32);
        loop {
            pipe.encode_rgb(world.frame(), &mut z);
            policy.forward(&z, &mut acts);
            let a: [f32; 3] = car_racing::clip_action(&acts.y);
            for d in 0..3 {
                sum[d] += a[d] as f64;
                raw[d] += acts.y[d] as f64;
            }
            braking += (a[2] > 0.1) as u32;
            n += 1;
            if world.step(a).end.is_some() {
                break;
            }
        }
        let n = n as f64;
        println!(
            "  track {k}: return {:.1}, steps {n}, mean a ({:.2} {:.2} {:.2}), mean raw ({:.2} {:.2} {:.2}), brake>0.1 {:.0}%",
            world.episode_return,
            sum[0] / n, sum[1] / n, sum[2] / n, raw[0] / n, raw[1] / n, raw[2] / n,
            100.0 * braking as f64 / n
        );
    }
}

fn main() {
    let a = Args::from_env();
    common::on_big_stack(move || run::<20000>(&a));
}

/// `src` with the view above the indicator bar moved `dx` pixels right
/// (edge columns repeated), the car's own pixels (rows 43..53, columns
/// 29..35) and the bar kept where they are.
fn shift_gray(
    src: &[f32; dcoach_agent::encoder::INPUT],
    dst: &mut [f32; dcoach_agent::encoder::INPUT],
    dx: i32,
) {
    use dcoach_agent::preprocess::HUD_ROW;
    dst.copy_from_slice(src);
    for y in 0..HUD_ROW {
        for x in 0..SIDE {
            if (43..53).contains(&y) && (29..35).contains(&x) {
                continue;
            }
            let sx = (x as i32 - dx).clamp(0, SIDE as i32 - 1) as usize;
            dst[y * SIDE + x] = src[y * SIDE + sx];
        }
    }
}
