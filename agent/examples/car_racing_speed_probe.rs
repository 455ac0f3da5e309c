//! Is the car's speed observable from one frame? Drives the path-following
//! teacher on ten tracks (seeds 1,000,100..), keeps every third frame, and
//! fits a ridge regression from the frozen encoder's latent (and, for
//! comparison, from the bottom 8 rows of the 64×64 frame, where the
//! indicator bars are) to the speed, on six tracks; prints R² on those and on
//! the other four.
//! `cargo run --release -p dcoach-agent --example car_racing_speed_probe [-- ENCODER]`

// Dense linear algebra reads clearer by index.
#![allow(clippy::needless_range_loop)]

use dcoach_agent::encoder::LATENT;
use dcoach_agent::pixel_desk::{world_config, EVAL_SEED_BASE};
use dcoach_agent::pixels::{load_encoder, PixelPipeline};
use dcoach_sims::car_racing::teacher::{PathFollower, PursuitParams};
use dcoach_sims::car_racing::CarRacing;

fn ridge(x: &[Vec<f64>], y: &[f64], lam: f64) -> Vec<f64> {
    let d = x[0].len() + 1;
    let mut a = vec![vec![0.0; d + 1]; d];
    for (xi, yi) in x.iter().zip(y) {
        let mut r = xi.clone();
        r.push(1.0);
        for i in 0..d {
            for j in 0..d {
                a[i][j] += r[i] * r[j];
            }
            a[i][d] += r[i] * yi;
        }
    }
    for i in 0..d - 1 {
        a[i][i] += lam;
    }
    for c in 0..d {
        let p = (c..d)
            .max_by(|&i, &j| a[i][c].abs().partial_cmp(&a[j][c].abs()).unwrap())
            .unwrap();
        a.swap(c, p);
        let piv = a[c][c];
        for j in c..=d {
            a[c][j] /= piv;
        }
        for i in 0..d {
            if i != c {
                let f = a[i][c];
                if f != 0.0 {
                    for j in c..=d {
                        a[i][j] -= f * a[c][j];
                    }
                }
            }
        }
    }
    (0..d).map(|i| a[i][d]).collect()
}

fn r2(w: &[f64], x: &[Vec<f64>], y: &[f64]) -> f64 {
    let m = y.iter().sum::<f64>() / y.len() as f64;
    let (mut ss, mut st) = (0.0, 0.0);
    for (xi, yi) in x.iter().zip(y) {
        let p: f64 = xi.iter().zip(w).map(|(a, b)| a * b).sum::<f64>() + w[w.len() - 1];
        ss += (yi - p).powi(2);
        st += (yi - m).powi(2);
    }
    1.0 - ss / st
}

fn main() {
    let path = std::env::args()
        .nth(1)
        .unwrap_or_else(|| "models/encoder-car-racing.dcm".into());
    let w = load_encoder(path.as_ref()).unwrap_or_else(|e| panic!("{e}"));
    let mut pipe = PixelPipeline::boxed(w);
    let mut world = CarRacing::new(world_config(None), 0);
    let mut z = [0.0f32; LATENT];
    let (mut zl, mut px, mut v) = (Vec::new(), Vec::new(), Vec::new());
    let mut split = 0;
    for k in 0..10 {
        if k == 6 {
            split = v.len();
        }
        world.reset(EVAL_SEED_BASE + 100 + k);
        let mut f = PathFollower::new(PursuitParams::default());
        let mut t = 0;
        loop {
            let a = f.action(&world.track, &world.car);
            if t % 3 == 0 {
                pipe.encode_rgb(world.frame(), &mut z);
                zl.push(z.iter().map(|v| *v as f64).collect::<Vec<_>>());
                px.push(
                    pipe.gray[56 * 64..]
                        .iter()
                        .map(|v| *v as f64)
                        .collect::<Vec<_>>(),
                );
                v.push(world.car.speed());
            }
            t += 1;
            if world.step(a).end.is_some() {
                break;
            }
        }
    }
    for lam in [0.1, 10.0] {
        let wz = ridge(&zl[..split], &v[..split], lam);
        let wp = ridge(&px[..split], &v[..split], lam);
        println!("lambda {lam}: latent -> speed R2 train {:.3} test {:.3}; bottom 8 rows of the 64x64 frame -> speed R2 train {:.3} test {:.3} (n {} / {})",
            r2(&wz, &zl[..split], &v[..split]), r2(&wz, &zl[split..], &v[split..]),
            r2(&wp, &px[..split], &v[..split]), r2(&wp, &px[split..], &v[split..]), split, v.len() - split);
    }
}
