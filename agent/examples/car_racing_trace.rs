//! Step-by-step trace of a Car Racing pixel policy on one track: per step in
//! a range, speed, the teacher's speed target, both actions, whether a wheel
//! is on the road and the speed along the track; frames of the range as PPM.
//! `cargo run --release -p dcoach-agent --example car_racing_trace -- POLICY TRACK FROM TO [DIR [A_LAT]]`
use dcoach_agent::encoder::LATENT;
use dcoach_agent::pixel_desk::world_config;
use dcoach_agent::pixels::{load_pixel_policy, PixelPipeline};
use dcoach_agent::preset::car_racing;
use dcoach_sims::car_racing::teacher::{PathFollower, PursuitParams};
use dcoach_sims::car_racing::CarRacing;
use std::io::Write;

fn main() {
    let arg = |k: usize| std::env::args().nth(k);
    let path = arg(1).expect("POLICY");
    let track: u64 = arg(2).expect("TRACK").parse().unwrap();
    let from: u32 = arg(3).expect("FROM").parse().unwrap();
    let to: u32 = arg(4).expect("TO").parse().unwrap();
    let dir = arg(5);
    let params = PursuitParams {
        a_lat: arg(6).map_or(150.0, |s| s.parse().unwrap()),
        ..PursuitParams::default()
    };
    let mut policy: Box<car_racing::Policy> = Box::new(bytemuck::Zeroable::zeroed());
    let enc = load_pixel_policy(path.as_ref(), &car_racing::shape(), policy.params_mut()).unwrap();
    let mut pipe = PixelPipeline::boxed(enc);
    let mut acts: Box<dcoach_agent::nn::Activations<LATENT, 300, 300, 3>> =
        Box::new(bytemuck::Zeroable::zeroed());
    let mut world = CarRacing::new(world_config(None), 0);
    let mut z = [0.0f32; LATENT];
    world.reset(track);
    let mut f = PathFollower::new(params);
    let mut g = PathFollower::new(params);
    let mut n = 0u32;
    loop {
        pipe.encode_rgb(world.frame(), &mut z);
        policy.forward(&z, &mut acts);
        let a: [f32; 3] = car_racing::clip_action(&acts.y);
        let t = f.action(&world.track, &world.car);
        let i = g.nearest(&world.track, world.car.position());
        let q = world.track.points[i];
        let along = -q.beta.sin() * world.car.vel[0] + q.beta.cos() * world.car.vel[1];
        let on = world
            .wheel_tiles
            .iter()
            .filter(|w| !w.as_slice().is_empty())
            .count();
        if n >= from && n <= to {
            println!(
                "{n:4} v {:5.1} vt {:5.1} along {:6.1} pt {i:3} wheels-on {on} | pol ({:5.2} {:4.2} {:4.2}) teach ({:5.2} {:4.2} {:4.2}) | ret {:.0} tiles {}",
                world.car.speed(), f.v_target, along, a[0], a[1], a[2], t[0], t[1], t[2],
                world.episode_return, world.visited_count
            );
            if let Some(d) = &dir {
                let fr = world.frame();
                let mut file = std::fs::File::create(format!("{d}/f{n:04}.ppm")).unwrap();
                write!(file, "P6\n96 96\n255\n").unwrap();
                file.write_all(fr).unwrap();
            }
        }
        n += 1;
        if world.step(a).end.is_some() || n > to {
            break;
        }
    }
}
