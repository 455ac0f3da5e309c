//! Learner benchmark: inference and one training step per preset.
//!
//! `cargo bench -p dcoach-agent --bench learner` prints the median of
//! several repetitions, in microseconds.

use dcoach_agent::bench::median_us;
use dcoach_agent::preset::cartpole;
use std::hint::black_box;

fn main() {
    // Cart-Pole: 4 -> 64 -> 64 -> 1, batch N = 50 from a full buffer.
    let mut l = Box::new(cartpole::Learner::new(cartpole::config(), 0));
    let s = [0.01f32, -0.02, 0.03, 0.04];
    let mut a = [0.0f32; 1];
    for i in 0..cartpole::K {
        let x = i as f32 / cartpole::K as f32;
        l.learn(1, &[x, -x, 0.5 * x, 0.1], &[0.0], &[1.0]);
    }
    let infer = median_us(
        || {
            l.act(black_box(&s), &mut a);
            black_box(a);
        },
        200_000,
        9,
    );
    // t = 10 with h = 0: exactly one mini-batch step of N = 50 (the periodic replay).
    let batch = median_us(
        || {
            black_box(l.learn(10, black_box(&s), &a, &[0.0]));
        },
        2_000,
        9,
    );
    println!("cartpole inference (4-64-64-1 forward + clip): {infer:.3} us");
    println!("cartpole train step (mini-batch of 50, SGD): {batch:.1} us");
    // The learner is ~3.7 MB: build it on a thread with a large stack.
    std::thread::Builder::new()
        .stack_size(dcoach_agent::learner::LEARNER_STACK)
        .spawn(car_racing)
        .unwrap()
        .join()
        .unwrap();
    std::thread::Builder::new()
        .stack_size(dcoach_agent::learner::LEARNER_STACK)
        .spawn(car_racing_motion)
        .unwrap()
        .join()
        .unwrap();
}

/// Median µs of one uncorrected `learn` call at step `t` (t = 10: the
/// periodic mini-batch step is due).
fn learn_us(
    l: &mut dcoach_agent::preset::car_racing::Learner,
    t: u64,
    z: &[f32; dcoach_agent::preset::car_racing::S],
    a: &[f32; 3],
    iters: u32,
) -> f64 {
    median_us(
        || {
            black_box(l.learn(t, black_box(z), a, &[0.0; 3]));
        },
        iters,
        9,
    )
}

/// A Car Racing learner for heads of `I` inputs with `cfg` and a full
/// buffer of corrections.
fn filled<const I: usize>(
    cfg: dcoach_agent::LearnerConfig,
) -> Box<dcoach_agent::preset::car_racing::LearnerOf<I>> {
    use dcoach_agent::preset::car_racing as cr;
    let mut l = Box::new(cr::LearnerOf::<I>::new(cfg, 0));
    for i in 0..cr::K {
        let mut s = [0.0f32; I];
        for (j, v) in s.iter_mut().enumerate() {
            *v = ((i * 13 + j * 7) % 17) as f32 * 0.05;
        }
        l.learn(1, &s, &[0.0, 0.5, 0.0], &[1.0, 0.0, -1.0]);
    }
    l
}

/// Car Racing from pixels: one tick's preprocess + encode + head inference,
/// and one mini-batch (N = 100) step of the 256-300-300-3 head.
fn car_racing() {
    use dcoach_agent::encoder::LATENT;
    use dcoach_agent::preset::car_racing as cr;
    let mut pipe = dcoach_agent::bench::made_up_pipeline();
    let mut l = filled(cr::config());
    let mut z = [0.0f32; LATENT];
    let mut a = [0.0f32; 3];
    let pre = median_us(
        || {
            pipe.encode_frame(&mut z);
            black_box(&z);
        },
        300,
        9,
    );
    let tick = median_us(
        || {
            pipe.encode_frame(&mut z);
            l.act(black_box(&z), &mut a);
            black_box(a);
        },
        300,
        9,
    );
    let head = median_us(
        || {
            l.act(black_box(&z), &mut a);
            black_box(a);
        },
        2_000,
        9,
    );
    let batch = learn_us(&mut l, 10, &z, &a, 20);
    println!("car-racing preprocess (96x96x3 -> 64x64 gray) + encode (256 latent): {pre:.1} us");
    println!("car-racing head inference (256-300-300-3 forward + clip): {head:.1} us");
    println!("car-racing tick inference (preprocess + encode + head): {tick:.1} us");
    println!("car-racing train step (mini-batch of 100, SGD): {batch:.1} us");
    // The refined settings: Adam, and the weight average moved on every tick.
    // One head here; the refined settings' two heads below.
    let mut one = cr::refined();
    one.heads = 1;
    let mut l = filled(one);
    // t = 11: no replay is due, so only the average moves; t = 10: one step.
    let idle = learn_us(&mut l, 11, &z, &a, 200);
    let adam = learn_us(&mut l, 10, &z, &a, 20);
    println!("car-racing refined, tick without a step (weight average only): {idle:.1} us");
    println!("car-racing refined, train step (mini-batch of 100, Adam, + average): {adam:.1} us");
    // A correction's mirror twin: mirror the gray frame and encode it.
    let mut zt = [0.0f32; LATENT];
    let twin = median_us(
        || {
            pipe.encode_mirrored(&mut zt);
            black_box(&zt);
        },
        300,
        9,
    );
    // A corrected tick at t = 11 (no periodic replay due): the immediate step,
    // one mini-batch step and the average; with and without the twin.
    let h = [1.0, 0.0, -1.0];
    let corr = median_us(
        || {
            black_box(l.learn(11, black_box(&z), &a, &h));
        },
        20,
        9,
    );
    // A corrected tick at t = 11 with the correction's mirror twin.
    let twin_tick = |l: &mut cr::Learner| {
        let sign = dcoach_agent::rgb96_observer::mirror_sign();
        median_us(
            || {
                black_box(l.learn_with_twin(11, black_box(&z), &a, &h, Some((&zt, &sign))));
            },
            20,
            9,
        )
    };
    let corr_twin = twin_tick(&mut l);
    println!("car-racing mirror twin (mirror 64x64 gray + encode): {twin:.1} us");
    println!(
        "car-racing refined, corrected tick (immediate step + mini-batch + average): {corr:.1} us"
    );
    println!("car-racing refined, corrected tick with the mirror twin: {corr_twin:.1} us");
    // The refined settings' two heads learning the same corrections: both take every step.
    let mut l = filled(cr::refined());
    assert_eq!(l.heads(), 2);
    let adam2 = learn_us(&mut l, 10, &z, &a, 20);
    let corr2 = twin_tick(&mut l);
    println!("car-racing refined, 2 heads, train step (mini-batch of 100 each): {adam2:.1} us");
    println!("car-racing refined, 2 heads, corrected tick with the mirror twin: {corr2:.1} us");
}

/// The refined settings' heads seeing the view's motion (512 inputs): one
/// tick's features (preprocess, encode, the mirrored view's encode for its
/// own motion) + head inference, and the two heads' steps.
fn car_racing_motion() {
    use dcoach_agent::preset::car_racing as cr;
    let mut pipe = dcoach_agent::bench::made_up_pipeline();
    let mut l = filled::<{ cr::MOTION_S }>(cr::refined());
    let mut z = [0.0f32; cr::MOTION_S];
    let mut zt = [0.0f32; cr::MOTION_S];
    let mut a = [0.0f32; 3];
    let features = median_us(
        || {
            pipe.features(&mut z, true);
            black_box(&z);
        },
        300,
        9,
    );
    let tick = median_us(
        || {
            pipe.features(&mut z, true);
            l.act(black_box(&z), &mut a);
            black_box(a);
        },
        300,
        9,
    );
    pipe.mirrored_features(&mut zt);
    let step2 = median_us(
        || {
            black_box(l.learn(10, black_box(&z), &a, &[0.0; 3]));
        },
        20,
        9,
    );
    let sign = dcoach_agent::rgb96_observer::mirror_sign();
    let h = [1.0, 0.0, -1.0];
    let corr2 = median_us(
        || {
            black_box(l.learn_with_twin(11, black_box(&z), &a, &h, Some((&zt, &sign))));
        },
        20,
        9,
    );
    println!("car-racing motion features (preprocess + encode + mirrored encode + motion, 512 inputs): {features:.1} us");
    println!("car-racing motion tick inference (features + 512-300-300-3 head): {tick:.1} us");
    println!("car-racing refined with motion, 2 heads, train step (mini-batch of 100 each): {step2:.1} us");
    println!("car-racing refined with motion, 2 heads, corrected tick with the mirror twin: {corr2:.1} us");
}
