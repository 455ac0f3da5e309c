//! Why a Car Racing pixel policy scores what it scores: per unseen track
//! (seeds 1,000,000..), the path-following teacher alone (score, steps, mean
//! speed, its gas duty and braking share), then the policy alone with the
//! teacher's action computed on the policy's states (never applied): score,
//! steps, mean speed, tiles visited, share of steps off the road, mean
//! |a - a_teacher| per dimension, braking while the teacher would not, gas
//! held back while the teacher would floor it.
//! `cargo run --release -p dcoach-research --example car_racing_diag -- POLICY [TRACKS [FIRST [A_LAT]]]`
//! (POLICY: a file written by `dcoach-robot --sim car-racing --save`; FIRST:
//! the first track seed, 1,000,000; A_LAT: the teacher's lateral acceleration
//! in bends, m/s², 230). Also: the first step off the road, the longest run
//! off it, the steps driven against the track's direction (faster than
//! 5 m/s) and how the episode ended.
use dcoach_agent::desk::car_racing::{load_policy, world_config, PixelDriver, EVAL_SEED_BASE};
use dcoach_sims::car_racing::teacher::{PathFollower, PursuitParams};
use dcoach_sims::car_racing::CarRacing;

fn main() {
    let path = std::env::args().nth(1).unwrap();
    let tracks: u64 = std::env::args()
        .nth(2)
        .map(|s| s.parse().unwrap())
        .unwrap_or(10);
    let arg = |k: usize| std::env::args().nth(k).map(|s| s.parse::<f64>().unwrap());
    let first = arg(3).map_or(EVAL_SEED_BASE, |v| v as u64);
    let params = PursuitParams {
        a_lat: arg(4).unwrap_or(PursuitParams::default().a_lat),
        ..PursuitParams::default()
    };
    let (enc, policy, deployment) = load_policy(path.as_ref()).unwrap_or_else(|e| panic!("{e}"));
    // Driven as the bundle says (made symmetric if it records so).
    let mut driver = PixelDriver::deployed(enc, deployment);
    let mut world = CarRacing::new(world_config(None), 0);
    for k in 0..tracks {
        // teacher alone
        world.reset(first + k);
        let mut f = PathFollower::new(params);
        let (mut tv, mut gas_on, mut braking) = (0.0, 0u32, 0u32);
        loop {
            let a = f.action(&world.track, &world.car);
            tv += world.car.speed();
            gas_on += (a[1] > 0.5) as u32;
            braking += (a[2] > 0.0) as u32;
            if world.step(a).end.is_some() {
                break;
            }
        }
        let (tr, ts) = (world.episode_return, world.steps);
        let tv = tv / ts as f64;
        let duty = 100.0 * gas_on as f64 / ts as f64;
        let brake_share = 100.0 * braking as f64 / ts as f64;
        world.reset(first + k);
        let mut f = PathFollower::new(params);
        let (mut n, mut v, mut brk, mut brk_small, mut gas_def, mut dsum) =
            (0u32, 0.0, 0.0, 0u32, 0u32, [0.0f64; 3]);
        let (mut off, mut first_off, mut run, mut longest) = (0u32, None, 0u32, 0u32);
        let mut end;
        let (mut g, mut backwards) = (PathFollower::new(params), 0u32);
        loop {
            let a = driver.act_heads(&policy, world.frame());
            let t = f.action(&world.track, &world.car);
            for d in 0..3 {
                dsum[d] += (a[d] - t[d]).abs() as f64;
            }
            if t[2] == 0.0 && a[2] > 0.0 {
                brk_small += 1;
                brk += a[2] as f64;
            }
            if t[1] > 0.5 && a[1] < 0.9 {
                gas_def += 1;
            }
            v += world.car.speed();
            n += 1;
            let i = g.nearest(&world.track, world.car.position());
            backwards += (world.speed_along_track(i) < -5.0) as u32;
            let st = world.step(a);
            if world.off_road() {
                off += 1;
                first_off.get_or_insert(n);
                run += 1;
                longest = longest.max(run);
            } else {
                run = 0;
            }
            end = st.end;
            if st.end.is_some() {
                break;
            }
        }
        let nf = n as f64;
        println!(
            "track {}: first off the road at step {first_off:?}, longest run off it {longest} steps, against the track {backwards} steps, end {end:?}",
            first + k
        );
        println!("track {k}: teacher {tr:.0} ({ts} steps, v {tv:.1} m/s, gas on {duty:.0}%, braking {brake_share:.0}%) | policy {:.0} ({n} steps, v {:.1}, prog {:.3}, off {:.0}%) | |a-t| ({:.2} {:.2} {:.2}) | braking where the teacher would not: {:.0}% of steps (mean brake {:.3}) | gas < 0.9 where the teacher floors it: {:.0}% of steps",
          world.episode_return, v / nf, world.visited_count as f64 / world.n_tiles() as f64, 100.0 * off as f64 / nf,
          dsum[0]/nf, dsum[1]/nf, dsum[2]/nf, 100.0 * brk_small as f64 / nf, brk / brk_small.max(1) as f64, 100.0*gas_def as f64/nf);
    }
}
