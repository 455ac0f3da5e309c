//! `dcoach track`: one seed's track (centreline, kerbs, tiles, start pose).

use crate::envs::car_racing_only;
use dcoach_sims::car_racing::{Pcg64, Track};
use dcoach_sims::World;
use serde_json::json;

/// Arguments of `dcoach track`.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// The world: car-racing, the one this command drives.
    #[arg(long, value_parser = World::parse)]
    pub env: World,
    /// Track seed (Gymnasium's `reset(seed=S)`).
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Print the whole track as JSON (the golden files' field names).
    #[arg(long)]
    pub json: bool,
}

/// Runs `dcoach track`.
pub fn run(a: Args) -> Result<(), String> {
    car_racing_only(a.env, "track")?;
    let mut t = Track::new();
    t.generate(&mut Pcg64::from_seed(a.seed));
    let p0 = t.points[0];
    if a.json {
        let v = json!({
            "seed": a.seed,
            "n_tiles": t.len(),
            "attempts": t.attempts,
            "track": t.points.iter().map(|p| [p.alpha, p.beta, p.x, p.y]).collect::<Vec<_>>(),
            "kerb": t.kerb.iter().map(|&k| k as u8).collect::<Vec<_>>(),
            "kerb_side": t.kerb_side.clone(),
            "start": {"track0_beta": p0.beta, "track0_x": p0.x, "track0_y": p0.y},
        });
        println!("{v}");
    } else {
        let kerbs = t.kerb.iter().filter(|&&k| k).count();
        println!(
            "seed {}: {} tiles, {:.1} m centreline, {} kerb tiles, {} attempt(s), start ({:.3}, {:.3}) m heading beta {:.4} rad",
            a.seed,
            t.len(),
            t.length(),
            kerbs,
            t.attempts,
            p0.x,
            p0.y,
            p0.beta
        );
    }
    Ok(())
}
