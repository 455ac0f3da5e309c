//! How well the frozen encoder's latent tells the car's speed: a ridge
//! regression from the latent to the speed (m/s), fitted on frames of the
//! teacher driving with a random gas/brake bias on some tracks and scored
//! (R²) on frames of other tracks.
//! `cargo run --release -p dcoach-agent --example car_racing_probe -- [ENCODER [TRACKS]]`
use dcoach_agent::encoder::LATENT;
use dcoach_agent::pixel_desk::world_config;
use dcoach_agent::pixels::{load_encoder, PixelPipeline};
use dcoach_sims::car_racing::teacher::{PathFollower, PursuitParams};
use dcoach_sims::car_racing::CarRacing;
use rand::{RngExt, SeedableRng};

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
    let n = LATENT + 1;
    let mut ata = vec![0.0f64; n * n];
    let mut aty = vec![0.0f64; n];
    for (x, y) in xtr.iter().zip(&ytr) {
        let row: Vec<f64> = x.iter().map(|v| *v as f64).chain([1.0]).collect();
        for i in 0..n {
            aty[i] += row[i] * y;
            for j in 0..n {
                ata[i * n + j] += row[i] * row[j];
            }
        }
    }
    for i in 0..LATENT {
        ata[i * n + i] += 1e-3 * xtr.len() as f64;
    }
    // Gaussian elimination with partial pivoting.
    let mut w = aty.clone();
    for c in 0..n {
        let p = (c..n)
            .max_by(|a, b| ata[a * n + c].abs().total_cmp(&ata[b * n + c].abs()))
            .unwrap();
        for j in 0..n {
            ata.swap(c * n + j, p * n + j);
        }
        w.swap(c, p);
        for r in c + 1..n {
            let f = ata[r * n + c] / ata[c * n + c];
            for j in c..n {
                ata[r * n + j] -= f * ata[c * n + j];
            }
            w[r] -= f * w[c];
        }
    }
    for c in (0..n).rev() {
        let mut s = w[c];
        for j in c + 1..n {
            s -= ata[c * n + j] * w[j];
        }
        w[c] = s / ata[c * n + c];
    }
    let r2 = |xs: &[[f32; LATENT]], ys: &[f64]| {
        let m = ys.iter().sum::<f64>() / ys.len() as f64;
        let (mut se, mut st) = (0.0, 0.0);
        for (x, y) in xs.iter().zip(ys) {
            let p: f64 = x.iter().zip(&w).map(|(a, b)| *a as f64 * b).sum::<f64>() + w[LATENT];
            se += (p - y).powi(2);
            st += (y - m).powi(2);
        }
        (
            1.0 - se / st,
            (se / ys.len() as f64).sqrt(),
            (st / ys.len() as f64).sqrt(),
        )
    };
    let (a, b, c) = r2(&xtr, &ytr);
    println!(
        "train: {} frames, R² {a:.3}, rmse {b:.2} m/s (s.d. {c:.2})",
        xtr.len()
    );
    let (a, b, c) = r2(&xte, &yte);
    println!(
        "test:  {} frames, R² {a:.3}, rmse {b:.2} m/s (s.d. {c:.2})",
        xte.len()
    );
}
