//! Step-by-step trace of a Car Racing pixel policy on one track: per step in
//! a range, speed, the teacher's speed target, both actions, whether a wheel
//! is on the road and the speed along the track; frames of the range as PPM.
//! `cargo run --release -p dcoach-research --example car_racing_trace -- POLICY TRACK FROM TO [DIR [A_LAT]]`
//! (the teacher shown is the default path follower with A_LAT, 150 m/s²,
//! and full gas below its target: not the refined teacher's gas gain).
use dcoach_agent::desk::car_racing::{load_policy, world_config, PixelDriver};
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
    let (enc, policy, deployment) = load_policy(path.as_ref()).unwrap_or_else(|e| panic!("{e}"));
    // Driven as the bundle says (made symmetric if it records so).
    let mut driver = PixelDriver::deployed(enc, deployment);
    let mut world = CarRacing::new(world_config(None), 0);
    world.reset(track);
    let mut f = PathFollower::new(params);
    let mut g = PathFollower::new(params);
    let mut n = 0u32;
    loop {
        let a = driver.act_heads(&policy, world.frame());
        let t = f.action(&world.track, &world.car);
        let i = g.nearest(&world.track, world.car.position());
        let along = world.speed_along_track(i);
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
