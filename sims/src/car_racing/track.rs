//! Track generation exactly as Gymnasium's `CarRacing-v3` does it (spec §2).
//!
//! All arithmetic is f64 in the original's operation order, so that for the
//! same seed the centreline is bit-identical to Gymnasium's.

use super::numpy_rng::Pcg64;
use core::f64::consts::PI;

/// Design units per metre (only used to convert the original numbers).
pub const SCALE: f64 = 6.0;
/// Nominal track radius, metres.
pub const TRACK_RAD: f64 = 900.0 / SCALE;
/// Half side of the allowed square, metres.
pub const PLAYFIELD: f64 = 2000.0 / SCALE;
/// Distance between centreline points, metres.
pub const TRACK_DETAIL_STEP: f64 = 21.0 / SCALE;
/// Maximum heading change per centreline point, radians.
pub const TRACK_TURN_RATE: f64 = 0.31;
/// Half width of the road, metres.
pub const TRACK_WIDTH: f64 = 40.0 / SCALE;
/// Kerb width, metres.
pub const BORDER: f64 = 8.0 / SCALE;
/// Consecutive sharp points needed for a kerb.
pub const BORDER_MIN_COUNT: usize = 4;
/// Number of checkpoints of the generator.
pub const CHECKPOINTS: usize = 12;
/// Points the walk may produce (its "no freeze" budget); bounds the tile count.
pub const MAX_WALK_POINTS: usize = 2500;
/// Upper bound on the tiles of any track (the walk budget).
pub const MAX_TILES: usize = MAX_WALK_POINTS;

/// One centreline point as Gymnasium stores it.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct TrackPoint {
    /// Polar angle used by the generator, radians.
    pub alpha: f64,
    /// Heading parameter, radians: travel direction is (−sin β, cos β).
    pub beta: f64,
    /// Position x, metres.
    pub x: f64,
    /// Position y, metres.
    pub y: f64,
}

/// A generated closed track: centreline points, kerbs and tile quads.
///
/// Buffers are allocated once with capacity for the largest possible track,
/// so regenerating never allocates.
#[derive(Debug, Clone)]
pub struct Track {
    /// Centreline points; point 0 is the start, tile i joins point i−1 to i.
    pub points: Vec<TrackPoint>,
    /// Whether tile i carries a red/white kerb.
    pub kerb: Vec<bool>,
    /// Kerb side of tile i: +1 on the +(cos β, sin β) side, −1 the other, 0 none.
    pub kerb_side: Vec<i8>,
    /// Tile quads (metres): corners point_i − W·r_i, point_i + W·r_i,
    /// point_{i−1} + W·r_{i−1}, point_{i−1} − W·r_{i−1}.
    pub tiles: Vec<[[f64; 2]; 4]>,
    /// Kerb quads (metres), meaningful where `kerb[i]`.
    pub kerb_quads: Vec<[[f64; 2]; 4]>,
    /// Generation attempts the last `generate` needed (1 = first try).
    pub attempts: u32,
    walk: Vec<TrackPoint>,
}

impl Default for Track {
    fn default() -> Self {
        Self::new()
    }
}

impl Track {
    /// An empty track with all buffers preallocated.
    pub fn new() -> Self {
        Track {
            points: Vec::with_capacity(MAX_TILES),
            kerb: Vec::with_capacity(MAX_TILES),
            kerb_side: Vec::with_capacity(MAX_TILES),
            tiles: Vec::with_capacity(MAX_TILES),
            kerb_quads: Vec::with_capacity(MAX_TILES),
            attempts: 0,
            walk: Vec::with_capacity(MAX_WALK_POINTS + 1),
        }
    }

    /// Number of tiles (= centreline points).
    pub fn len(&self) -> usize {
        self.points.len()
    }

    /// True before the first generation.
    pub fn is_empty(&self) -> bool {
        self.points.is_empty()
    }

    /// Generates a track from `rng`, retrying like Gymnasium until one succeeds.
    pub fn generate(&mut self, rng: &mut Pcg64) {
        self.attempts = 0;
        loop {
            self.attempts += 1;
            if self.try_create(rng) {
                break;
            }
        }
        self.build_kerbs();
        self.build_quads();
    }

    /// Gymnasium's `_create_track`: one attempt; false if it failed.
    fn try_create(&mut self, rng: &mut Pcg64) -> bool {
        // 2.1 checkpoints
        let mut cps = [(0.0f64, 0.0f64, 0.0f64); CHECKPOINTS];
        let start_alpha = 2.0 * PI * (-0.5) / CHECKPOINTS as f64;
        for (c, cp) in cps.iter_mut().enumerate() {
            let noise = rng.uniform(0.0, 2.0 * PI * 1.0 / CHECKPOINTS as f64);
            let mut alpha = 2.0 * PI * c as f64 / CHECKPOINTS as f64 + noise;
            let mut rad = rng.uniform(TRACK_RAD / 3.0, TRACK_RAD);
            if c == 0 {
                alpha = 0.0;
                rad = 1.5 * TRACK_RAD;
            }
            if c == CHECKPOINTS - 1 {
                alpha = 2.0 * PI * c as f64 / CHECKPOINTS as f64;
                rad = 1.5 * TRACK_RAD;
            }
            *cp = (alpha, rad * (alpha).cos(), rad * (alpha).sin());
        }

        // 2.2 the walk
        let (mut x, mut y, mut beta) = (1.5 * TRACK_RAD, 0.0f64, 0.0f64);
        let mut dest_i = 0usize;
        let mut laps = 0u32;
        let mut no_freeze = MAX_WALK_POINTS;
        let mut visited_other_side = false;
        self.walk.clear();
        loop {
            let mut alpha = y.atan2(x);
            if visited_other_side && alpha > 0.0 {
                laps += 1;
                visited_other_side = false;
            }
            if alpha < 0.0 {
                visited_other_side = true;
                alpha += 2.0 * PI;
            }
            let (mut dest_x, mut dest_y);
            loop {
                let mut failed = true;
                loop {
                    let (da, dx, dy) = cps[dest_i % CHECKPOINTS];
                    dest_x = dx;
                    dest_y = dy;
                    if alpha <= da {
                        failed = false;
                        break;
                    }
                    dest_i += 1;
                    if dest_i.is_multiple_of(CHECKPOINTS) {
                        break;
                    }
                }
                if !failed {
                    break;
                }
                alpha -= 2.0 * PI;
            }
            let r1x = (beta).cos();
            let r1y = (beta).sin();
            let p1x = -r1y;
            let p1y = r1x;
            let dest_dx = dest_x - x;
            let dest_dy = dest_y - y;
            let mut proj = r1x * dest_dx + r1y * dest_dy;
            while beta - alpha > 1.5 * PI {
                beta -= 2.0 * PI;
            }
            while beta - alpha < -1.5 * PI {
                beta += 2.0 * PI;
            }
            let prev_beta = beta;
            proj *= SCALE;
            if proj > 0.3 {
                beta -= TRACK_TURN_RATE.min((0.001 * proj).abs());
            }
            if proj < -0.3 {
                beta += TRACK_TURN_RATE.min((0.001 * proj).abs());
            }
            x += p1x * TRACK_DETAIL_STEP;
            y += p1y * TRACK_DETAIL_STEP;
            self.walk.push(TrackPoint {
                alpha,
                beta: prev_beta * 0.5 + beta * 0.5,
                x,
                y,
            });
            if laps > 4 {
                break;
            }
            no_freeze -= 1;
            if no_freeze == 0 {
                break;
            }
        }

        // 2.3 closing the loop
        let (mut i1, mut i2) = (usize::MAX, usize::MAX);
        let mut i = self.walk.len();
        loop {
            i -= 1;
            if i == 0 {
                return false;
            }
            let pass = self.walk[i].alpha > start_alpha && self.walk[i - 1].alpha <= start_alpha;
            if pass && i2 == usize::MAX {
                i2 = i;
            } else if pass && i1 == usize::MAX {
                i1 = i;
                break;
            }
        }
        // Python slice track[i1 : i2 - 1]
        let end = i2 - 1;
        self.points.clear();
        if end > i1 {
            self.points.extend_from_slice(&self.walk[i1..end]);
        }
        if self.points.is_empty() {
            // Python would raise on track[0]; cannot happen for a real walk.
            return false;
        }
        let first = self.points[0];
        let last = self.points[self.points.len() - 1];
        let fpx = (first.beta).cos();
        let fpy = (first.beta).sin();
        let a = fpx * (first.x - last.x);
        let b = fpy * (first.y - last.y);
        let glue = (a * a + b * b).sqrt();
        glue <= TRACK_DETAIL_STEP
    }

    /// 2.4: kerb flags and sides.
    fn build_kerbs(&mut self) {
        let n = self.points.len();
        let idx = |i: isize| -> usize { i.rem_euclid(n as isize) as usize };
        self.kerb.clear();
        self.kerb_side.clear();
        for i in 0..n as isize {
            let mut good = true;
            let mut oneside = 0i32;
            for neg in 0..BORDER_MIN_COUNT as isize {
                let b1 = self.points[idx(i - neg)].beta;
                let b2 = self.points[idx(i - neg - 1)].beta;
                good &= (b1 - b2).abs() > TRACK_TURN_RATE * 0.2;
                oneside += sign(b1 - b2) as i32;
            }
            good &= oneside.unsigned_abs() as usize == BORDER_MIN_COUNT;
            self.kerb.push(good);
        }
        for i in 0..n as isize {
            for neg in 0..BORDER_MIN_COUNT as isize {
                let v = self.kerb[idx(i)];
                self.kerb[idx(i - neg)] |= v;
            }
        }
        for i in 0..n {
            let side = if self.kerb[i] {
                let b1 = self.points[i].beta;
                let b2 = self.points[idx(i as isize - 1)].beta;
                sign(b2 - b1)
            } else {
                0
            };
            self.kerb_side.push(side);
        }
    }

    /// 2.5: tile and kerb quads.
    fn build_quads(&mut self) {
        let n = self.points.len();
        self.tiles.clear();
        self.kerb_quads.clear();
        for i in 0..n {
            let p1 = self.points[i];
            let p2 = self.points[(i + n - 1) % n];
            let (c1, s1) = ((p1.beta).cos(), (p1.beta).sin());
            let (c2, s2) = ((p2.beta).cos(), (p2.beta).sin());
            let road1_l = [p1.x - TRACK_WIDTH * c1, p1.y - TRACK_WIDTH * s1];
            let road1_r = [p1.x + TRACK_WIDTH * c1, p1.y + TRACK_WIDTH * s1];
            let road2_l = [p2.x - TRACK_WIDTH * c2, p2.y - TRACK_WIDTH * s2];
            let road2_r = [p2.x + TRACK_WIDTH * c2, p2.y + TRACK_WIDTH * s2];
            self.tiles.push([road1_l, road1_r, road2_r, road2_l]);
            let side = self.kerb_side[i] as f64;
            let w0 = side * TRACK_WIDTH;
            let w1 = side * (TRACK_WIDTH + BORDER);
            let b1_l = [p1.x + w0 * c1, p1.y + w0 * s1];
            let b1_r = [p1.x + w1 * c1, p1.y + w1 * s1];
            let b2_l = [p2.x + w0 * c2, p2.y + w0 * s2];
            let b2_r = [p2.x + w1 * c2, p2.y + w1 * s2];
            self.kerb_quads.push([b1_l, b1_r, b2_r, b2_l]);
        }
    }

    /// Centreline length, metres (sum of the point-to-point distances, closed).
    pub fn length(&self) -> f64 {
        let n = self.points.len();
        (0..n)
            .map(|i| {
                let a = self.points[i];
                let b = self.points[(i + 1) % n];
                (b.x - a.x).hypot(b.y - a.y)
            })
            .sum()
    }

    /// Tiles that carry a kerb (Gymnasium kerbs the sharp bends).
    pub fn kerb_tiles(&self) -> usize {
        self.kerb.iter().filter(|k| **k).count()
    }

    /// Closest approach, metres, of two centreline points more than
    /// `min_gap` metres apart along the track: small when two stretches of
    /// road run side by side (infinite on a track shorter than twice `min_gap`).
    pub fn closest_approach(&self, min_gap: f64) -> f64 {
        let p = &self.points;
        let n = p.len();
        // Points i < j count when both ways round, j − i and n − (j − i)
        // steps, are at least d0 steps (more than `min_gap`).
        let d0 = (1..=n)
            .find(|d| *d as f64 * TRACK_DETAIL_STEP > min_gap)
            .unwrap_or(n);
        let mut best = f64::INFINITY;
        for i in 0..n.saturating_sub(d0) {
            for j in i + d0..=(i + n - d0).min(n - 1) {
                let (dx, dy) = (p[i].x - p[j].x, p[i].y - p[j].y);
                best = best.min(dx * dx + dy * dy);
            }
        }
        best.sqrt()
    }

    /// How hard the track is to drive: kerbed tiles over 13 minus the
    /// closest approach (60 m apart) over 6.6 m, both in standard deviations
    /// of random tracks, so sharp bends and roads side by side count alike.
    pub fn hardness(&self) -> f64 {
        self.kerb_tiles() as f64 / 13.0 - self.closest_approach(60.0) / 6.6
    }
}

/// numpy's `sign`: −1, 0 or +1.
fn sign(v: f64) -> i8 {
    if v > 0.0 {
        1
    } else if v < 0.0 {
        -1
    } else {
        0
    }
}
