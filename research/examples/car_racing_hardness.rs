//! How hard a track is, from its geometry alone: prints per track seed the
//! kerbed tiles, the closest approach of two stretches of road more than
//! 60 m apart along the track, the length and `Track::hardness`.
//! `cargo run --release -p dcoach-research --example car_racing_hardness -- [FIRST [COUNT]]`
use dcoach_sims::car_racing::{Pcg64, Track};

fn main() {
    let args: Vec<u64> = std::env::args()
        .skip(1)
        .map(|s| s.parse().expect("FIRST and COUNT are track seeds"))
        .collect();
    let first = args.first().copied().unwrap_or(0);
    let count = args.get(1).copied().unwrap_or(100);
    let mut t = Track::new();
    for s in first..first + count {
        t.generate(&mut Pcg64::from_seed(s));
        println!(
            "track {s}: kerbs {} near {:.1} m length {:.0} m hardness {:.2}",
            t.kerb_tiles(),
            t.closest_approach(60.0),
            t.length(),
            t.hardness()
        );
    }
}
