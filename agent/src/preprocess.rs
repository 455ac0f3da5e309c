//! Frame preprocessing for the encoder, as the authors did it: a 96×96×3
//! RGB frame is resized to 64×64 with bilinear interpolation (OpenCV's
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
pub fn preprocess(frame: &[u8; FRAME_BYTES], out: &mut [f32; INPUT]) {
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn taps_follow_opencv_geometry() {
        let (idx, wt) = taps();
        assert_eq!((idx[0], wt[0]), (0, 0.25));
        assert_eq!((idx[1], wt[1]), (1, 0.75));
        assert_eq!((idx[2], wt[2]), (3, 0.25));
        assert_eq!((idx[63], wt[63]), (94, 0.75));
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
