//! How well the frozen encoder's latent tells the car's speed: a ridge
//! regression from the latent to the speed (m/s), fitted on frames of the
//! teacher driving with a random gas/brake bias on some tracks and scored
//! (R²) on frames of other tracks. `car_racing_speed_probe` does the same on
//! the teacher's own driving; the bias here spreads the speeds at each place.
//! `cargo run --release -p dcoach-research --example car_racing_probe -- [ENCODER [TRACKS]]`
use dcoach_agent::desk::car_racing::world_config;
use dcoach_agent::encoder::LATENT;
use dcoach_agent::rgb96_observer::{load_encoder, PixelPipeline};
use dcoach_sims::car_racing::teacher::{PathFollower, PursuitParams};
use dcoach_sims::car_racing::CarRacing;
use rand::{RngExt, SeedableRng};

use dcoach_research::ridge::{fit, ridge};

fn collect(
    pipe: &mut PixelPipeline,
    seeds: std::ops::Range<u64>,
) -> (Vec<[f32; LATENT]>, Vec<f64>) {
    let mut world = CarRacing::new(world_config(None), 0);
    let mut rng = rand_pcg::Pcg64Mcg::seed_from_u64(seeds.start);
    let (mut xs, mut ys) = (Vec::new(), Vec::new());
    for s in seeds {
        world.reset(s);
        let mut f = PathFollower::new(PursuitParams {
            a_lat: 150.0,
            ..Default::default()
        });
        let mut z = [0.0f32; LATENT];
        let mut bias = 0.0f32;
        for t in 0..1000 {
            if t % 50 == 0 {
                bias = rng.random_range(-0.5..0.5);
            }
            let mut a = f.action(&world.track, &world.car);
            if bias > 0.0 {
                a[1] = (a[1] + bias).min(1.0)
            } else {
                a[2] = (a[2] - bias).min(0.8)
            }
            if t % 3 == 0 {
                pipe.encode_rgb(world.frame(), &mut z);
                xs.push(z);
                ys.push(world.car.speed());
            }
            if world.step(a).end.is_some() {
                break;
            }
        }
    }
    (xs, ys)
}

fn main() {
    let arg = |k: usize| std::env::args().nth(k);
    let enc = load_encoder(
        arg(1)
            .unwrap_or("models/encoder-car-racing.dcm".into())
            .as_ref(),
    )
    .unwrap();
    let tracks: u64 = arg(2).map_or(10, |s| s.parse().unwrap());
    let mut pipe = PixelPipeline::boxed(enc);
    let (xtr, ytr) = collect(&mut pipe, 5_000_000..5_000_000 + tracks);
    let (xte, yte) = collect(&mut pipe, 6_000_000..6_000_000 + tracks / 2);
    let f64s = |xs: &[[f32; LATENT]]| -> Vec<Vec<f64>> {
        xs.iter()
            .map(|x| x.iter().map(|v| *v as f64).collect())
            .collect()
    };
    let (xtr, xte) = (f64s(&xtr), f64s(&xte));
    let w = ridge(&xtr, &ytr, 1e-3 * xtr.len() as f64);
    let (a, b, c) = fit(&w, &xtr, &ytr);
    println!(
        "train: {} frames, R² {a:.3}, rmse {b:.2} m/s (s.d. {c:.2})",
        xtr.len()
    );
    let (a, b, c) = fit(&w, &xte, &yte);
    println!(
        "test:  {} frames, R² {a:.3}, rmse {b:.2} m/s (s.d. {c:.2})",
        xte.len()
    );
}
