//! Is the car's speed observable from one frame? Drives the path-following
//! teacher on ten tracks (seeds 1,000,100..), keeps every third frame, and
//! fits a ridge regression from the frozen encoder's latent (and, for
//! comparison, from the bottom 8 rows of the 64×64 frame, where the
//! indicator bars are) to the speed, on six tracks; prints R² on those and on
//! the other four.
//! `cargo run --release -p dcoach-research --example car_racing_speed_probe [-- ENCODER]`

use dcoach_agent::desk::car_racing::{world_config, EVAL_SEED_BASE};
use dcoach_agent::encoder::LATENT;
use dcoach_agent::rgb96_observer::{load_encoder, PixelPipeline};
use dcoach_sims::car_racing::teacher::{PathFollower, PursuitParams};
use dcoach_sims::car_racing::CarRacing;

use dcoach_research::ridge::{fit, ridge};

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
            fit(&wz, &zl[..split], &v[..split]).0, fit(&wz, &zl[split..], &v[split..]).0,
            fit(&wp, &px[..split], &v[..split]).0, fit(&wp, &px[split..], &v[split..]).0, split, v.len() - split);
    }
}
