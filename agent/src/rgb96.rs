//! A 96×96 RGB frame (Car Racing's) preprocessed for the encoder, as the
//! authors did it: the frame
//! is resized to 64×64 with bilinear interpolation (OpenCV's
//! `INTER_LINEAR` geometry: pixel centres at `+0.5`, source coordinate
//! `(d + 0.5)·1.5 − 0.5`, clamped at the border), turned gray as the mean of
//! the three channels and scaled to [0, 1]. No crop: the indicator bar stays.
//!
//! Arithmetic: the three channels are summed first (exact integers), the
//! bilinear weights of a 96 → 64 resize are 0.25 / 0.75, so every
//! intermediate is exact in `f32` and the only rounding is the final division
//! by 765 (= 3·255). The result is therefore identical on every target and
//! equals the exact mean/255 rounded once. (OpenCV rounds the resized
//! channels to `u8` before the authors' mean; this keeps them exact, a
//! difference of at most 0.5/255.)

use crate::encoder::{INPUT, SIDE};

/// Width of the input frame, pixels.
pub const FRAME_W: usize = 96;
/// Height of the input frame, pixels.
pub const FRAME_H: usize = 96;
/// Bytes of one input frame (96·96·3, rows × columns × RGB).
pub const FRAME_BYTES: usize = FRAME_W * FRAME_H * 3;

/// Source index and weight of the next pixel for each output coordinate.
const fn taps() -> ([u8; SIDE], [f32; SIDE]) {
    let mut idx = [0u8; SIDE];
    let mut wt = [0.0f32; SIDE];
    let mut d = 0;
    while d < SIDE {
        // (d + 0.5) * 96/64 - 0.5 = 1.5 d + 0.25, in quarters: 6d + 1.
        let q = 6 * d + 1;
        let mut i = q / 4;
        let mut f = (q % 4) as f32 * 0.25;
        if i >= FRAME_W - 1 {
            i = FRAME_W - 1;
            f = 0.0;
        }
        idx[d] = i as u8;
        wt[d] = f;
        d += 1;
    }
    (idx, wt)
}

const TAPS: ([u8; SIDE], [f32; SIDE]) = taps();

/// Resizes a 96×96×3 frame to 64×64 gray in [0, 1] (row-major) into `out`.
///
/// Each source row needed is summed over its channels and resized along
/// the row once, then pairs of such rows are blended; every intermediate is
/// exact, so this equals the per-pixel formula bit for bit.
pub fn preprocess(frame: &[u8; FRAME_BYTES], out: &mut [f32; INPUT]) {
    let (idx, wt) = (&TAPS.0, &TAPS.1);
    // The two source rows blended last, resized along the row: (row, values).
    let mut rows = [(usize::MAX, [0.0f32; SIDE]), (usize::MAX, [0.0f32; SIDE])];
    for oy in 0..SIDE {
        let y0 = idx[oy] as usize;
        let y1 = (y0 + 1).min(FRAME_H - 1);
        let fy = wt[oy];
        for y in [y0, y1] {
            if rows[0].0 != y && rows[1].0 != y {
                // Replace the row that is not the other one needed now.
                let slot = if rows[0].0 == y0 || rows[0].0 == y1 {
                    1
                } else {
                    0
                };
                rows[slot].0 = y;
                resize_row(frame, y, idx, wt, &mut rows[slot].1);
            }
        }
        let pick = |y: usize| {
            if rows[0].0 == y {
                &rows[0].1
            } else {
                &rows[1].1
            }
        };
        let (top, bot) = (pick(y0), pick(y1));
        let o = &mut out[oy * SIDE..(oy + 1) * SIDE];
        for ((o, t), b) in o.iter_mut().zip(top).zip(bot) {
            *o = (*t * (1.0 - fy) + *b * fy) / 765.0;
        }
    }
}

/// Source row `y`'s channel sums resized to 64 along the row (exact).
fn resize_row(
    frame: &[u8; FRAME_BYTES],
    y: usize,
    idx: &[u8; SIDE],
    wt: &[f32; SIDE],
    out: &mut [f32; SIDE],
) {
    let src = &frame[y * FRAME_W * 3..(y + 1) * FRAME_W * 3];
    let mut sum = [0.0f32; FRAME_W];
    for (s, px) in sum.iter_mut().zip(src.chunks_exact(3)) {
        *s = (px[0] as u32 + px[1] as u32 + px[2] as u32) as f32;
    }
    for (ox, o) in out.iter_mut().enumerate() {
        let x0 = idx[ox] as usize;
        let x1 = (x0 + 1).min(FRAME_W - 1);
        let fx = wt[ox];
        *o = sum[x0] * (1.0 - fx) + sum[x1] * fx;
    }
}

/// First row of the indicator bar in the 64×64 gray frame (row 84 of 96).
pub const HUD_ROW: usize = 56;
/// Columns of the steering indicator in the bar (centred on column 32, ±8).
const STEER_COLS: core::ops::Range<usize> = 24..40;
/// Columns of the gyro indicator in the bar (centred on column 48, ±8).
const GYRO_COLS: core::ops::Range<usize> = 40..56;

/// The left–right mirror of a preprocessed Car Racing frame, as the car
/// would see the mirrored world: the view above the indicator bar flipped
/// about the car, the steering and gyro bars flipped about their own
/// centres, the speed and wheel bars left in place. The 96 → 64 resize is
/// symmetric (column `d` samples `1.5d + 0.25`, column `63 − d` samples
/// `95 − (1.5d + 0.25)`), so this equals preprocessing the mirrored frame.
pub fn mirror_gray(src: &[f32; INPUT], dst: &mut [f32; INPUT]) {
    for y in 0..SIDE {
        let row = &src[y * SIDE..(y + 1) * SIDE];
        let out = &mut dst[y * SIDE..(y + 1) * SIDE];
        if y < HUD_ROW {
            for x in 0..SIDE {
                out[x] = row[SIDE - 1 - x];
            }
            continue;
        }
        out.copy_from_slice(row);
        for x in STEER_COLS {
            out[x] = row[STEER_COLS.start + STEER_COLS.end - 1 - x];
        }
        for x in GYRO_COLS {
            out[x] = row[GYRO_COLS.start + GYRO_COLS.end - 1 - x];
        }
    }
}

#[cfg(test)]
mod tests {

    /// The per-pixel formula the row-wise [`preprocess`] must equal.
    fn per_pixel(frame: &[u8; FRAME_BYTES], out: &mut [f32; INPUT]) {
        let (idx, wt) = (&TAPS.0, &TAPS.1);
        let sum = |y: usize, x: usize| -> f32 {
            let p = (y * FRAME_W + x) * 3;
            (frame[p] as u32 + frame[p + 1] as u32 + frame[p + 2] as u32) as f32
        };
        for oy in 0..SIDE {
            let y0 = idx[oy] as usize;
            let y1 = (y0 + 1).min(FRAME_H - 1);
            let fy = wt[oy];
            for ox in 0..SIDE {
                let x0 = idx[ox] as usize;
                let x1 = (x0 + 1).min(FRAME_W - 1);
                let fx = wt[ox];
                let top = sum(y0, x0) * (1.0 - fx) + sum(y0, x1) * fx;
                let bot = sum(y1, x0) * (1.0 - fx) + sum(y1, x1) * fx;
                out[oy * SIDE + ox] = (top * (1.0 - fy) + bot * fy) / 765.0;
            }
        }
    }

    #[test]
    fn row_wise_resize_equals_the_per_pixel_formula_bit_for_bit() {
        let mut frame = [0u8; FRAME_BYTES];
        let mut x = 12345u32;
        for seed in 0..4 {
            for b in frame.iter_mut() {
                x = x.wrapping_mul(1_664_525).wrapping_add(1_013_904_223 + seed);
                *b = (x >> 24) as u8;
            }
            let (mut got, mut want) = ([0.0f32; INPUT], [0.0f32; INPUT]);
            preprocess(&frame, &mut got);
            per_pixel(&frame, &mut want);
            assert!(got
                .iter()
                .zip(&want)
                .all(|(a, b)| a.to_bits() == b.to_bits()));
            assert!(got.iter().any(|v| *v > 0.5));
        }
    }
    use super::*;

    #[test]
    fn taps_follow_opencv_geometry() {
        let (idx, wt) = taps();
        assert_eq!((idx[0], wt[0]), (0, 0.25));
        assert_eq!((idx[1], wt[1]), (1, 0.75));
        assert_eq!((idx[2], wt[2]), (3, 0.25));
        assert_eq!((idx[63], wt[63]), (94, 0.75));
    }

    /// A 96×96 frame with a pattern that differs left and right.
    fn pattern() -> [u8; FRAME_BYTES] {
        let mut f = [0u8; FRAME_BYTES];
        for (i, px) in f.chunks_mut(3).enumerate() {
            let (y, x) = (i / FRAME_W, i % FRAME_W);
            let v = ((x * 7 + y * 3 + (x * x) % 11) % 256) as u8;
            px.copy_from_slice(&[v, v / 2, 255 - v]);
        }
        f
    }

    #[test]
    fn mirroring_the_view_commutes_with_the_resize() {
        let f = pattern();
        let mut flipped = f;
        for y in 0..FRAME_H {
            for x in 0..FRAME_W {
                let (d, s) = ((y * FRAME_W + x) * 3, (y * FRAME_W + FRAME_W - 1 - x) * 3);
                flipped[d..d + 3].copy_from_slice(&f[s..s + 3]);
            }
        }
        let (mut a, mut b, mut m) = ([0.0f32; INPUT], [0.0f32; INPUT], [0.0f32; INPUT]);
        preprocess(&f, &mut a);
        preprocess(&flipped, &mut b);
        mirror_gray(&a, &mut m);
        assert_eq!(&m[..HUD_ROW * SIDE], &b[..HUD_ROW * SIDE]);
        assert_ne!(&a[..HUD_ROW * SIDE], &b[..HUD_ROW * SIDE]);
        let mut back = [0.0f32; INPUT];
        mirror_gray(&m, &mut back);
        assert_eq!(back, a, "mirroring twice gives the frame back");
    }

    #[test]
    fn mirroring_flips_steering_and_gyro_bars_about_their_centres_and_keeps_the_speed_bar() {
        let mut g = [0.0f32; INPUT];
        let row = 59;
        // Speed bar at columns 8..10, steering right of 32, gyro left of 48.
        for x in [8, 9, 32, 33, 34, 45, 46, 47] {
            g[row * SIDE + x] = 1.0;
        }
        let mut m = [0.0f32; INPUT];
        mirror_gray(&g, &mut m);
        let lit: Vec<usize> = (0..SIDE).filter(|x| m[row * SIDE + x] == 1.0).collect();
        assert_eq!(lit, [8, 9, 29, 30, 31, 48, 49, 50]);
    }

    #[test]
    fn flat_and_ramp_frames() {
        let mut f = [0u8; FRAME_BYTES];
        for (i, px) in f.chunks_mut(3).enumerate() {
            let x = (i % FRAME_W) as u8;
            px.copy_from_slice(&[x, x, x]);
        }
        let mut out = [0.0f32; INPUT];
        preprocess(&f, &mut out);
        // Column d samples x = 1.5 d + 0.25 exactly on a ramp.
        for d in [0usize, 1, 17, 63] {
            let want = (1.5 * d as f32 + 0.25) / 255.0;
            assert!((out[5 * SIDE + d] - want).abs() < 1e-6, "{d}: {}", out[d]);
        }
        let g = [255u8; FRAME_BYTES];
        preprocess(&g, &mut out);
        assert!(out.iter().all(|v| *v == 1.0));
        // Gray is the channel mean.
        let mut c = [0u8; FRAME_BYTES];
        for px in c.chunks_mut(3) {
            px.copy_from_slice(&[30, 60, 90]);
        }
        preprocess(&c, &mut out);
        assert!(out.iter().all(|v| (*v - 60.0 / 255.0).abs() < 1e-7));
    }
}
