//! How much a Car Racing pixel policy loses by standing still: scores it on
//! tracks alone and again with a rescue, the refined teacher driving for
//! RESCUE steps whenever the car has been slower than 1 m/s for 40 steps
//! (not counting the first 50 steps of a track). The difference bounds what
//! teaching a stopped car to drive on could win.
//! With `off` the rescue comes instead after 40 steps with every wheel off
//! the road.
//! `cargo run --release -p dcoach-research --example car_racing_rescue -- POLICY [TRACKS [FIRST [RESCUE [off]]]]`
//! (100 tracks from 0, rescues of 60 steps).
use dcoach_agent::desk::car_racing::{
    load_policy, mean_std, score_tracks_with, world_config, PixelDriver, Settings,
};
use dcoach_agent::model::Deployment;
use dcoach_sims::car_racing::teacher::PathFollower;
use dcoach_sims::car_racing::CarRacing;

fn main() {
    let arg = |k: usize| std::env::args().nth(k);
    let path = arg(1).expect("POLICY");
    let tracks: u64 = arg(2).map_or(100, |s| s.parse().unwrap());
    let first: u64 = arg(3).map_or(0, |s| s.parse().unwrap());
    let rescue: u32 = arg(4).map_or(60, |s| s.parse().unwrap());
    let off_road = arg(5).is_some_and(|s| s == "off");
    // The refined settings' teacher, as `dcoach-robot --settings refined` has it.
    let params = Settings::refined().teacher;
    let (enc, policy, deployment) = load_policy(path.as_ref()).unwrap_or_else(|e| panic!("{e}"));
    // Driven as the bundle says (made symmetric if it records so).
    let mut driver = PixelDriver::deployed(enc, deployment);
    let seeds: Vec<u64> = (first..first + tracks).collect();
    let alone: Vec<f64> = score_tracks_with(&enc, &policy, &seeds, 2, Deployment::Alone)
        .iter()
        .map(|s| s.score)
        .collect();
    let mut world = CarRacing::new(world_config(None), 0);
    let (mut helped, mut stops) = (Vec::new(), 0u32);
    for &track in &seeds {
        world.reset(track);
        let mut teacher = PathFollower::new(params);
        let (mut slow, mut left, mut n) = (0u32, 0u32, 0u32);
        let mut score = 0.0;
        loop {
            let own = driver.act_heads(&policy, world.frame());
            // Every step, so the follower's nearest-point hint keeps up.
            let t = teacher.action(&world.track, &world.car);
            let off = world.off_road();
            let stuck = if off_road {
                off
            } else {
                world.car.speed() < 1.0
            };
            slow = if stuck && n >= 50 { slow + 1 } else { 0 };
            if left == 0 && slow >= 40 {
                left = rescue;
                slow = 0;
                stops += 1;
            }
            let a = if left > 0 {
                left -= 1;
                t
            } else {
                own
            };
            let st = world.step(a);
            score += st.reward;
            n += 1;
            if st.end.is_some() {
                break;
            }
        }
        helped.push(score);
    }
    let (ma, sa) = mean_std(&alone);
    let (mh, sh) = mean_std(&helped);
    let ge = |v: &[f64]| v.iter().filter(|s| **s >= 900.0).count();
    println!(
        "alone {ma:.1} ± {sa:.1} ({} ≥ 900) | with rescues {mh:.1} ± {sh:.1} ({} ≥ 900), {stops} rescues over {tracks} tracks",
        ge(&alone),
        ge(&helped)
    );
}
