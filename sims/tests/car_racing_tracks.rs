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

#[test]
fn post_reset_state_matches_gymnasium() {
    use dcoach_sims::car_racing::{CarRacing, CarRacingConfig};
    let g = golden();
    let cfg = CarRacingConfig {
        render: false,
        ..Default::default()
    };
    let mut w = CarRacing::new(cfg, 0);
    let (mut worst_a, mut worst_p) = (0.0f64, 0.0f64);
    for t in g["tracks"].as_array().unwrap() {
        let seed = t["seed"].as_u64().unwrap();
        w.reset(seed);
        let ar = &t["after_reset"];
        let h = &ar["hull"];
        let p = w.car.position();
        let dp = (p[0] - h["x"].as_f64().unwrap()).hypot(p[1] - h["y"].as_f64().unwrap());
        let da = (w.car.angle - h["angle"].as_f64().unwrap()).abs();
        worst_a = worst_a.max(da);
        worst_p = worst_p.max(dp);
        assert!(dp < 1e-3 && da < 1e-4, "seed {seed}: {dp} m {da} rad");
        for i in 0..4 {
            let ja = ar["joint_angle"][i].as_f64().unwrap();
            assert!(
                (w.car.wheels[i].joint_angle - ja).abs() < 1e-4,
                "seed {seed} wheel {i}"
            );
            let want: Vec<u16> = ar["wheel_tiles"][i]
                .as_array()
                .unwrap()
                .iter()
                .map(|v| v.as_u64().unwrap() as u16)
                .collect();
            assert_eq!(
                w.wheel_tiles[i].as_slice(),
                &want[..],
                "seed {seed} wheel {i} tiles"
            );
        }
        assert_eq!(w.visited_count, 2);
        assert!((w.internal_reward - ar["internal_reward"].as_f64().unwrap()).abs() < 1e-12);
    }
    println!("post-reset: worst hull angle error {worst_a:.2e} rad, position {worst_p:.2e} m");
}

/// A circle of `n` centreline points, `r` metres in radius, one kerbed tile in `k`.
fn circle(n: usize, r: f64, k: usize) -> Track {
    let mut t = Track::new();
    for i in 0..n {
        let a = i as f64 / n as f64 * std::f64::consts::TAU;
        t.points.push(dcoach_sims::car_racing::TrackPoint {
            alpha: a,
            beta: a,
            x: r * a.cos(),
            y: r * a.sin(),
        });
        t.kerb.push(i % k == 0);
    }
    t
}

#[test]
fn closest_approach_of_a_circle_is_the_chord_just_past_the_gap() {
    use dcoach_sims::car_racing::track::TRACK_DETAIL_STEP;
    // 120 points 3.5 m apart: a circle of 420 m, radius 66.8 m.
    let n = 120;
    let r = n as f64 * TRACK_DETAIL_STEP / std::f64::consts::TAU;
    let t = circle(n, r, 4);
    assert_eq!(t.kerb_tiles(), 30);
    // Points more than 60 m apart along the track: 18 steps (63 m) at least.
    let steps = (60.0 / TRACK_DETAIL_STEP).floor() + 1.0;
    let chord = 2.0 * r * (steps / n as f64 * std::f64::consts::PI).sin();
    let got = t.closest_approach(60.0);
    assert!(
        (got - chord).abs() < 1e-9,
        "closest approach {got}, chord {chord}"
    );
    // Nothing is more than half the lap (210 m) apart.
    assert_eq!(t.closest_approach(250.0), f64::INFINITY);
    assert!((t.hardness() - (30.0 / 13.0 - chord / 6.6)).abs() < 1e-9);
}

#[test]
fn roads_side_by_side_make_a_track_harder() {
    // Gymnasium's track 2 runs two stretches of road 23 m apart, track 9 none
    // closer than 48 m (`car_racing_hardness`).
    let mut t = Track::new();
    t.generate(&mut Pcg64::from_seed(2));
    let (near2, hard2) = (t.closest_approach(60.0), t.hardness());
    t.generate(&mut Pcg64::from_seed(9));
    let (near9, hard9) = (t.closest_approach(60.0), t.hardness());
    assert!(
        near2 < 25.0 && near9 > 45.0,
        "closest approach {near2} / {near9}"
    );
    assert!(hard2 > hard9 + 5.0, "hardness {hard2} / {hard9}");
}
