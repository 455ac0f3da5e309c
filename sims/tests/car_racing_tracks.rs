//! Tracks bit-exact against Gymnasium 1.4.0 (trimmed golden data, seeds 0..49).
use dcoach_sims::car_racing::{Pcg64, Track};
use serde_json::Value;

fn golden() -> Value {
    serde_json::from_str(include_str!("data/car_racing_tracks.json")).unwrap()
}

fn fnv1a64(track: &Track) -> u64 {
    let mut h: u64 = 0xcbf29ce484222325;
    for p in &track.points {
        for v in [p.alpha, p.beta, p.x, p.y] {
            for b in v.to_le_bytes() {
                h ^= b as u64;
                h = h.wrapping_mul(0x100000001b3);
            }
        }
    }
    h
}

#[test]
fn tracks_are_bit_exact_for_every_golden_seed() {
    let g = golden();
    let mut track = Track::new();
    let mut bad = Vec::new();
    for t in g["tracks"].as_array().unwrap() {
        let seed = t["seed"].as_u64().unwrap();
        let mut rng = Pcg64::from_seed(seed);
        track.generate(&mut rng);
        let n = t["n_tiles"].as_u64().unwrap() as usize;
        assert_eq!(track.len(), n, "seed {seed}: tile count");
        assert_eq!(
            track.attempts as u64,
            t["attempts"].as_u64().unwrap(),
            "seed {seed}: attempts"
        );
        for (k, row) in t["track_head"].as_array().unwrap().iter().enumerate() {
            let r: Vec<f64> = row
                .as_array()
                .unwrap()
                .iter()
                .map(|v| v.as_f64().unwrap())
                .collect();
            let p = track.points[k];
            assert_eq!(
                [p.alpha, p.beta, p.x, p.y],
                [r[0], r[1], r[2], r[3]],
                "seed {seed} point {k}"
            );
        }
        let h = format!("{:016x}", fnv1a64(&track));
        if h != t["track_fnv1a64"].as_str().unwrap() {
            bad.push(seed);
        }
        let kerb: String = track
            .kerb
            .iter()
            .map(|&k| if k { '1' } else { '0' })
            .collect();
        assert_eq!(kerb, t["kerb"].as_str().unwrap(), "seed {seed}: kerbs");
        let side: String = track
            .kerb_side
            .iter()
            .map(|&s| match s {
                1 => '+',
                -1 => '-',
                _ => '0',
            })
            .collect();
        assert_eq!(
            side,
            t["kerb_side"].as_str().unwrap(),
            "seed {seed}: kerb sides"
        );
        let st = &t["start"];
        let p0 = track.points[0];
        assert_eq!(p0.beta, st["track0_beta"].as_f64().unwrap());
        assert_eq!(p0.x, st["track0_x"].as_f64().unwrap());
        assert_eq!(p0.y, st["track0_y"].as_f64().unwrap());
    }
    assert!(bad.is_empty(), "centreline hash differs for seeds {bad:?}");
}
