//! Software rasteriser for the 96×96×3 state pixels of `CarRacing-v3` (spec §6–7).
//!
//! Gymnasium draws on a 1000×800 canvas and reduces it with pygame's
//! `smoothscale` (area averaging). Here the scene is point-sampled directly on
//! an `SS`×`SS` grid per output pixel (the canvas footprint of each output
//! pixel), averaged, and passed through a per-column/per-row table that
//! reproduces smoothscale's fixed-point truncation on flat regions (the "2
//! levels darker" of §7.4). Everything lives in buffers allocated once.

use super::car::{Car, HULL_POLYS, WHEEL_HALF_L, WHEEL_HALF_W, WHEEL_R};
use super::track::{Track, PLAYFIELD};

/// Observation width, pixels.
pub const STATE_W: usize = 96;
/// Observation height, pixels.
pub const STATE_H: usize = 96;
/// Bytes of one observation (96·96·3).
pub const FRAME_LEN: usize = STATE_W * STATE_H * 3;
/// Gymnasium's canvas width, pixels.
pub const WINDOW_W: f64 = 1000.0;
/// Gymnasium's canvas height, pixels.
pub const WINDOW_H: f64 = 800.0;
/// Camera zoom (pixels per metre on the canvas = ZOOM·SCALE).
pub const ZOOM: f64 = 2.7;
/// Grass square side, metres.
pub const GRASS_DIM: f64 = PLAYFIELD / 20.0;
/// Samples per output pixel along each axis.
pub const SS: usize = 2;

const SW: usize = STATE_W * SS;
const SH: usize = STATE_H * SS;
/// First sample row of the HUD band (canvas rows 700–800).
const HUD_ROW: usize = 84 * SS;

/// Palette indices of the sample buffer.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[repr(u8)]
enum Pal {
    Black = 0,
    Background,
    Grass,
    Road,
    Road1,
    Road2,
    White,
    Red,
    Hull,
    Stripe,
    Blue,
    Violet,
    Green,
}

const PALETTE: [[u8; 3]; 13] = [
    [0, 0, 0],
    [102, 204, 102],
    [102, 230, 102],
    [102, 102, 102],
    [104, 104, 104],
    [107, 107, 107],
    [255, 255, 255],
    [255, 0, 0],
    [204, 0, 0],
    [77, 77, 77],
    [0, 0, 255],
    [51, 0, 255],
    [0, 255, 0],
];

/// The rasteriser's buffers and tables.
#[derive(Debug, Clone)]
pub struct Renderer {
    samples: Vec<u8>,
    packed: [u64; 16],
    /// smoothscale's x stage then y stage for a flat value (the same for
    /// every output column and row at 1000×800 → 96×96).
    lut: [u8; 256],
    /// The palette after `lut`, for pixels covered by one colour.
    flat: [[u8; 3]; 16],
}

impl Default for Renderer {
    fn default() -> Self {
        Self::new()
    }
}

/// pygame's `smoothscale` shrink of a constant line of `src` pixels of value
/// `v` to `dst` pixels (its fixed-point arithmetic, flat input).
fn shrink_flat(src: usize, dst: usize, v: u32, out: &mut [u8]) {
    let space: i64 = 0x10000 * src as i64 / dst as i64;
    let recip: i64 = 0x1_0000_0000i64 / space;
    let v = v as i64;
    let mut acc: i64 = 0;
    let mut counter = space;
    let mut k = 0;
    for _ in 0..src {
        if counter > 0x10000 {
            acc += v;
            counter -= 0x10000;
        } else {
            let frac = 0x10000 - counter;
            if k < dst {
                out[k] = (((acc + ((v * counter) >> 16)) * recip) >> 16).clamp(0, 255) as u8;
            }
            k += 1;
            acc = (v * frac) >> 16;
            counter = space - frac;
        }
    }
    while k < dst {
        out[k] = ((acc * recip) >> 16).clamp(0, 255) as u8;
        k += 1;
    }
}

/// The world-to-sample transform of one frame.
#[derive(Debug, Clone, Copy)]
struct View {
    cx: f64,
    cy: f64,
    cos: f64,
    sin: f64,
    zoom: f64,
}

impl View {
    /// World point → sample coordinates (x right, y down).
    #[inline]
    fn map(&self, p: [f64; 2]) -> [f64; 2] {
        let dx = p[0] - self.cx;
        let dy = p[1] - self.cy;
        // rotation by −θ
        let ux = self.cos * dx + self.sin * dy;
        let uy = -self.sin * dx + self.cos * dy;
        let x = WINDOW_W / 2.0 + self.zoom * ux;
        let y = WINDOW_H * 0.75 - self.zoom * uy;
        [
            x * (STATE_W as f64 / WINDOW_W) * SS as f64,
            y * (STATE_H as f64 / WINDOW_H) * SS as f64,
        ]
    }
}

/// Canvas point → sample coordinates.
#[inline]
fn canvas(x: f64, y: f64) -> [f64; 2] {
    [
        x * (STATE_W as f64 / WINDOW_W) * SS as f64,
        y * (STATE_H as f64 / WINDOW_H) * SS as f64,
    ]
}

impl Renderer {
    /// Allocates the sample buffer and the smoothscale tables.
    pub fn new() -> Self {
        let mut lut = [0u8; 256];
        let mut line = [0u8; STATE_W];
        for (v, l) in lut.iter_mut().enumerate() {
            shrink_flat(WINDOW_W as usize, STATE_W, v as u32, &mut line);
            let x = line[STATE_W / 2];
            shrink_flat(WINDOW_H as usize, STATE_H, x as u32, &mut line);
            *l = line[STATE_H / 2];
        }
        let mut flat = [[0u8; 3]; 16];
        for (f, c) in flat.iter_mut().zip(PALETTE) {
            *f = c.map(|v| lut[v as usize]);
        }
        let mut packed = [0u64; 16];
        for (p, c) in packed.iter_mut().zip(PALETTE) {
            *p = c[0] as u64 | (c[1] as u64) << 21 | (c[2] as u64) << 42;
        }
        Renderer {
            samples: vec![0; SW * SH],
            packed,
            lut,
            flat,
        }
    }

    /// Fills a convex polygon given in sample coordinates, rows `[0, max_row)`.
    fn fill(&mut self, pts: &[[f64; 2]], color: Pal, max_row: usize) {
        let n = pts.len();
        let (mut ymin, mut ymax, mut xmin, mut xmax) = (f64::MAX, f64::MIN, f64::MAX, f64::MIN);
        for p in pts {
            ymin = ymin.min(p[1]);
            ymax = ymax.max(p[1]);
            xmin = xmin.min(p[0]);
            xmax = xmax.max(p[0]);
        }
        if ymax < 0.0 || xmax < 0.0 || xmin > SW as f64 || ymin > max_row as f64 {
            return;
        }
        let r0 = ceil_i(ymin - 0.5).max(0) as usize;
        let r1 = (ceil_i(ymax - 0.5) - 1).min(max_row as i64 - 1);
        if r1 < r0 as i64 {
            return;
        }
        let c = color as u8;
        for row in r0..=r1 as usize {
            let yc = row as f64 + 0.5;
            let (mut xl, mut xr) = (f64::MAX, f64::MIN);
            for i in 0..n {
                let a = pts[i];
                let b = pts[(i + 1) % n];
                if (a[1] <= yc && b[1] >= yc) || (b[1] <= yc && a[1] >= yc) {
                    let x = if b[1] == a[1] {
                        xl = xl.min(a[0].min(b[0]));
                        xr = xr.max(a[0].max(b[0]));
                        continue;
                    } else {
                        a[0] + (yc - a[1]) * (b[0] - a[0]) / (b[1] - a[1])
                    };
                    xl = xl.min(x);
                    xr = xr.max(x);
                }
            }
            if xr < xl {
                continue;
            }
            let c0 = ceil_i(xl - 0.5).clamp(0, SW as i64) as usize;
            let c1 = ceil_i(xr - 0.5).clamp(0, SW as i64) as usize;
            if c1 > c0 {
                self.samples[row * SW + c0..row * SW + c1].fill(c);
            }
        }
    }

    fn fill_world(&mut self, view: &View, poly: &[[f64; 2]], color: Pal) {
        let mut p = [[0.0; 2]; 8];
        for (d, s) in p.iter_mut().zip(poly) {
            *d = view.map(*s);
        }
        self.fill(&p[..poly.len()], color, HUD_ROW);
    }

    fn fill_canvas_rect(&mut self, x0: f64, y0: f64, x1: f64, y1: f64, color: Pal) {
        let a = canvas(x0.min(x1), y0.min(y1));
        let b = canvas(x0.max(x1), y0.max(y1));
        self.fill(
            &[[a[0], a[1]], [b[0], a[1]], [b[0], b[1]], [a[0], b[1]]],
            color,
            SH,
        );
    }

    /// Draws the observation of the given state into `out` (96·96·3 bytes,
    /// rows × columns × RGB). `t` is the time since reset (seconds, 0.02 at
    /// the reset frame), `score` Gymnasium's running reward.
    pub fn render(
        &mut self,
        track: &Track,
        touched: &[bool],
        car: &Car,
        t: f64,
        score: f64,
        out: &mut [u8],
    ) {
        let o = car.position();
        let (s, c) = car.angle.sin_cos();
        let zoom = 0.1 * 6.0 * (1.0 - t).max(0.0) + ZOOM * 6.0 * t.min(1.0);
        let view = View {
            cx: o[0],
            cy: o[1],
            cos: c,
            sin: s,
            zoom,
        };
        self.samples.fill(Pal::Black as u8);
        let b = PLAYFIELD;
        self.fill_world(
            &view,
            &[[b, b], [b, -b], [-b, -b], [-b, b]],
            Pal::Background,
        );
        // Visible world radius around the camera (the canvas is 1000 × 800 px).
        let reach = 0.5 * (WINDOW_W * WINDOW_W + WINDOW_H * WINDOW_H).sqrt() / zoom + 30.0;
        let near = |x: f64, y: f64| (x - o[0]).abs() < reach && (y - o[1]).abs() < reach;
        for i in (-20..20).step_by(2) {
            for j in (-20..20).step_by(2) {
                let x = GRASS_DIM * i as f64;
                let y = GRASS_DIM * j as f64;
                if !near(x + 0.5 * GRASS_DIM, y + 0.5 * GRASS_DIM) {
                    continue;
                }
                self.fill_world(
                    &view,
                    &[
                        [x + GRASS_DIM, y],
                        [x, y],
                        [x, y + GRASS_DIM],
                        [x + GRASS_DIM, y + GRASS_DIM],
                    ],
                    Pal::Grass,
                );
            }
        }
        for (i, q) in track.tiles.iter().enumerate() {
            if !near(q[0][0], q[0][1]) {
                continue;
            }
            let col = if touched[i] {
                Pal::Road
            } else {
                [Pal::Road, Pal::Road1, Pal::Road2][i % 3]
            };
            self.fill_world(&view, q, col);
            if track.kerb[i] {
                let kc = if i % 2 == 0 { Pal::White } else { Pal::Red };
                self.fill_world(&view, &track.kerb_quads[i], kc);
            }
        }
        // The car: wheels (with their stripe), then the hull.
        for i in 0..4 {
            let wc = car.wheel_corners(i);
            self.fill_world(&view, &wc, Pal::Black);
            let ph = car.wheels[i].phase;
            let (a1, a2) = (ph, ph + 1.2);
            let (s1, s2) = (a1.sin(), a2.sin());
            let (mut c1, mut c2) = (a1.cos(), a2.cos());
            if s1 > 0.0 && s2 > 0.0 {
                continue;
            }
            if s1 > 0.0 {
                c1 = sign(c1);
            }
            if s2 > 0.0 {
                c2 = sign(c2);
            }
            let centre = car.wheel_position(i);
            let (ws, wcs) = car.wheel_angle(i).sin_cos();
            let local = [
                [-WHEEL_HALF_W, WHEEL_R * c1],
                [WHEEL_HALF_W, WHEEL_R * c1],
                [WHEEL_HALF_W, WHEEL_R * c2],
                [-WHEEL_HALF_W, WHEEL_R * c2],
            ];
            let mut poly = [[0.0; 2]; 4];
            for (d, l) in poly.iter_mut().zip(local) {
                *d = [
                    centre[0] + wcs * l[0] - ws * l[1],
                    centre[1] + ws * l[0] + wcs * l[1],
                ];
            }
            let _ = WHEEL_HALF_L;
            self.fill_world(&view, &poly, Pal::Stripe);
        }
        for part in HULL_POLYS {
            let mut poly = [[0.0; 2]; 8];
            for (d, s) in poly.iter_mut().zip(part.iter()) {
                *d = car.to_world(*s);
            }
            self.fill_world(&view, &poly[..part.len()], Pal::Hull);
        }
        self.draw_hud(car, score);
        self.resolve(out);
    }

    fn draw_hud(&mut self, car: &Car, score: f64) {
        let (w, h) = (WINDOW_W, WINDOW_H);
        self.samples[HUD_ROW * SW..].fill(Pal::Black as u8);
        let s = w / 40.0;
        let hh = h / 40.0;
        let vert = |r: &mut Self, place: f64, val: f64, col: Pal| {
            r.fill_canvas_rect(
                place * s,
                h - (hh + hh * val),
                (place + 1.0) * s,
                h - hh,
                col,
            );
        };
        let horiz = |r: &mut Self, place: f64, val: f64, col: Pal| {
            r.fill_canvas_rect(
                place * s,
                h - 4.0 * hh,
                (place + val) * s,
                h - 2.0 * hh,
                col,
            );
        };
        let v = car.point_velocity(car.to_world([0.0, HULL_COM_Y]));
        let speed = (v[0] * v[0] + v[1] * v[1]).sqrt();
        if speed.abs() > 1e-4 {
            vert(self, 5.0, 0.02 * speed, Pal::White);
        }
        for (i, place) in [7.0, 8.0, 9.0, 10.0].into_iter().enumerate() {
            let om = car.wheels[i].omega;
            if om.abs() > 1e-4 {
                vert(
                    self,
                    place,
                    0.01 * om,
                    if i < 2 { Pal::Blue } else { Pal::Violet },
                );
            }
        }
        let ja = car.wheels[0].joint_angle;
        if ja.abs() > 1e-4 {
            horiz(self, 20.0, -10.0 * ja, Pal::Green);
        }
        if car.omega.abs() > 1e-4 {
            horiz(self, 30.0, -0.8 * car.omega, Pal::Red);
        }
        self.draw_score(score);
    }

    /// The score label: Python's `f"{score:04.0f}"`, white, centred at (60, 750).
    fn draw_score(&mut self, score: f64) {
        let r = round_half_even(score);
        let mut text = [b' '; 12];
        let mut n = 0;
        let neg = r < 0.0;
        let mut digits = [0u8; 10];
        let mut nd = 0;
        let mut a = r.abs().min(9.0e9) as u64;
        loop {
            digits[nd] = (a % 10) as u8;
            nd += 1;
            a /= 10;
            if a == 0 {
                break;
            }
        }
        let width = if neg { 3 } else { 4 };
        if neg {
            text[n] = b'-';
            n += 1;
        }
        for _ in nd..width {
            text[n] = b'0';
            n += 1;
        }
        for k in (0..nd).rev() {
            text[n] = b'0' + digits[k];
            n += 1;
        }
        // 23 px per glyph, ink 30 px tall (FreeSans bold at 42 px).
        let adv = 23.0;
        let x0 = 60.0 - 0.5 * adv * n as f64;
        let (top, bot) = (734.0, 764.0);
        for (k, &ch) in text[..n].iter().enumerate() {
            let gx = x0 + adv * k as f64 + 2.0;
            let segs: u8 = match ch {
                b'0' => 0b0111111,
                b'1' => 0b0000110,
                b'2' => 0b1011011,
                b'3' => 0b1001111,
                b'4' => 0b1100110,
                b'5' => 0b1101101,
                b'6' => 0b1111101,
                b'7' => 0b0000111,
                b'8' => 0b1111111,
                b'9' => 0b1101111,
                b'-' => 0b1000000,
                _ => 0,
            };
            let (gw, st) = (18.0, 5.0);
            let mid = 0.5 * (top + bot);
            // segments a..g: top, upper right, lower right, bottom, lower left, upper left, middle
            let rects = [
                (gx, top, gx + gw, top + st),
                (gx + gw - st, top, gx + gw, mid),
                (gx + gw - st, mid, gx + gw, bot),
                (gx, bot - st, gx + gw, bot),
                (gx, mid, gx + st, bot),
                (gx, top, gx + st, mid),
                (gx, mid - 0.5 * st, gx + gw, mid + 0.5 * st),
            ];
            for (b, rc) in rects.iter().enumerate() {
                if segs & (1 << b) != 0 {
                    self.fill_canvas_rect(rc.0, rc.1, rc.2, rc.3, Pal::White);
                }
            }
        }
    }

    /// Averages the samples of each output pixel and applies the smoothscale table.
    fn resolve(&self, out: &mut [u8]) {
        const N: u64 = (SS * SS) as u64;
        let out: &mut [u8; FRAME_LEN] = out.try_into().expect("frame buffer of 96*96*3 bytes");
        for r in 0..STATE_H {
            let rows = &self.samples[r * SS * SW..(r + 1) * SS * SW];
            for c in 0..STATE_W {
                let first = rows[c * SS];
                let mut pure = true;
                let mut acc = 0u64;
                for dy in 0..SS {
                    let base = dy * SW + c * SS;
                    for &sidx in &rows[base..base + SS] {
                        pure &= sidx == first;
                        acc += self.packed[sidx as usize & 15];
                    }
                }
                let o = (r * STATE_W + c) * 3;
                let px: &mut [u8; 3] = (&mut out[o..o + 3]).try_into().unwrap();
                if pure {
                    *px = self.flat[first as usize & 15];
                } else {
                    for (k, v) in px.iter_mut().enumerate() {
                        let sum = (acc >> (21 * k)) & ((1 << 21) - 1);
                        *v = self.lut[((sum + N / 2) / N).min(255) as usize];
                    }
                }
            }
        }
    }
}

/// `x.ceil()` as an integer without a libm call (finite x of moderate size).
#[inline]
fn ceil_i(x: f64) -> i64 {
    let i = x as i64;
    if (i as f64) < x {
        i + 1
    } else {
        i
    }
}

/// y of the hull body's own centre of mass in the car frame, metres.
const HULL_COM_Y: f64 = -0.08253;

fn round_half_even(x: f64) -> f64 {
    let r = x.round();
    if (x - x.trunc()).abs() == 0.5 {
        2.0 * (x / 2.0).round()
    } else {
        r
    }
}

#[inline]
fn sign(v: f64) -> f64 {
    if v > 0.0 {
        1.0
    } else if v < 0.0 {
        -1.0
    } else {
        0.0
    }
}
