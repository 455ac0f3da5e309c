//! Duckie Racing (the paper's robot experiment): the preset and the gray
//! frame preprocessing (`no_std`).
//!
//! The robot's camera driver delivers a small grayscale frame (area-averaged
//! from 640x480; 64x64 by default), as does the Duckie simulator. The
//! preprocessing box-averages a Gray8 frame whose sides are multiples of 64
//! down to the encoder's 64x64 input in [0, 1]; a 64x64 frame is only scaled.
//! Sums are exact integers and the one division rounds once, so the input is
//! the same on every target.

use crate::encoder::{INPUT, SIDE};
use crate::learner::LearnerConfig;
use crate::mapping::MAX_DIMS;
use crate::model::{ModelKind, Shape};
use crate::nn::Mlp;
use crate::optim::OptimizerConfig;

/// Learner input: the frozen encoder's latent (8x8x4).
pub const S: usize = crate::encoder::LATENT;
/// First hidden width.
pub const H1: usize = 300;
/// Second hidden width.
pub const H2: usize = 300;
/// Action dimension: (forward velocity fraction, steering), + steering = left.
pub const A: usize = 2;
/// Buffer capacity `K` (Car Racing's; the paper gives none for Duckie).
pub const K: usize = 1000;
/// Lower action bounds.
pub const ACTION_LOW: [f32; 2] = [-1.0, -1.0];
/// Upper action bounds.
pub const ACTION_HIGH: [f32; 2] = [1.0, 1.0];

/// The learner type of this preset (about 3.7 MB: box it, on a thread with a large stack).
pub type Learner = crate::learner::Learner<S, H1, H2, A, K>;
/// The policy head type of this preset.
pub type Policy = Mlp<S, H1, H2, A>;

/// Ticks the deployed policy's weight average spans (30 s at 30 Hz).
///
/// Under the simulated teacher, which corrects about half the steps with
/// labels a whole `e` = 1 away, the weights swing from minute to minute: on
/// seeds 0..9 the last weights alone scored anywhere from 5 % to 100 % of
/// the track from one minute to the next while every taught episode read
/// 100 %, and 80 % on average after 10 minutes. Their average over 30 s
/// drives 100 % alone on all ten (research/notes/duckie-alone.md). A
/// person's corrections are no quieter, so the fix belongs to the learner.
pub const AVERAGE_TICKS: u32 = 900;

/// The authors' Duckie head: SGD lr 0.001; N 100, b 10, replay from 20, e 1
/// (Car Racing's buffer settings); the policy deployed, saved and scored is
/// the weight average over [`AVERAGE_TICKS`] (the learner's own weights
/// drive while it is taught).
pub const fn config() -> LearnerConfig {
    let mut low = [0.0; MAX_DIMS];
    let mut high = [0.0; MAX_DIMS];
    low[0] = ACTION_LOW[0];
    low[1] = ACTION_LOW[1];
    high[0] = ACTION_HIGH[0];
    high[1] = ACTION_HIGH[1];
    LearnerConfig {
        optimizer: OptimizerConfig::sgd(0.001),
        error_magnitude: 1.0,
        batch_size: 100,
        buffer_update_interval: 10,
        min_replay: 20,
        buffer_capacity: 0,
        use_buffer: true,
        action_low: low,
        action_high: high,
        single_step: 1.0,
        average_ticks: AVERAGE_TICKS,
        twin_immediate_after: 0,
        label_low_slack: [0.0; MAX_DIMS],
        heads: 1,
        turn_episodes: 0,
        batch_delay: 0,
    }
}

/// The policy head's shape descriptor.
pub fn shape() -> Shape {
    Shape::new(ModelKind::Policy, &Policy::SHAPE)
}

/// Why a gray frame cannot be preprocessed.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct FrameSizeError {
    /// Width of the offered frame, pixels.
    pub width: u16,
    /// Height of the offered frame, pixels.
    pub height: u16,
}

impl core::fmt::Display for FrameSizeError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        write!(
            f,
            "a {}x{} gray frame cannot be reduced to the encoder's 64x64: use a size whose sides are multiples of 64 (camera.out_width/out_height = 64 in robot.toml)",
            self.width, self.height
        )
    }
}

/// Checks that a `width`x`height` gray frame can be preprocessed.
pub const fn check_frame(width: u16, height: u16) -> Result<(), FrameSizeError> {
    let (w, h) = (width as usize, height as usize);
    if w == 0 || h == 0 || w % SIDE != 0 || h % SIDE != 0 {
        Err(FrameSizeError { width, height })
    } else {
        Ok(())
    }
}

/// Box-averages a `width`x`height` Gray8 frame (row-major) to 64x64 in [0, 1].
pub fn preprocess_gray(
    frame: &[u8],
    width: u16,
    height: u16,
    out: &mut [f32; INPUT],
) -> Result<(), FrameSizeError> {
    check_frame(width, height)?;
    let (w, h) = (width as usize, height as usize);
    if frame.len() < w * h {
        return Err(FrameSizeError { width, height });
    }
    let (bx, by) = (w / SIDE, h / SIDE);
    let denom = 255.0 * (bx * by) as f32;
    for oy in 0..SIDE {
        for ox in 0..SIDE {
            let mut sum = 0u32;
            for y in oy * by..(oy + 1) * by {
                let row = &frame[y * w + ox * bx..y * w + (ox + 1) * bx];
                for v in row {
                    sum += *v as u32;
                }
            }
            out[oy * SIDE + ox] = sum as f32 / denom;
        }
    }
    Ok(())
}

/// The documented stand-in for the encoder (no training needed): the 64x64
/// input box-averaged to 16x16 = 256 values. Same size as the latent.
pub fn pooled_features(input: &[f32; INPUT], out: &mut [f32; S]) {
    const B: usize = SIDE / 16;
    for oy in 0..16 {
        for ox in 0..16 {
            let mut s = 0.0f32;
            for y in 0..B {
                for x in 0..B {
                    s += input[(oy * B + y) * SIDE + ox * B + x];
                }
            }
            out[oy * 16 + ox] = s / (B * B) as f32;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn gray_frames_reduce_by_box_average() {
        let mut out = [0.0f32; INPUT];
        let f: [u8; 64 * 64] = core::array::from_fn(|i| (i % 256) as u8);
        preprocess_gray(&f, 64, 64, &mut out).unwrap();
        assert_eq!(out[3], 3.0 / 255.0);
        // 128x128: each output is the mean of a 2x2 block.
        let mut g = [0u8; 128 * 128];
        g[0] = 255;
        g[1] = 255;
        preprocess_gray(&g, 128, 128, &mut out).unwrap();
        assert_eq!(out[0], 0.5);
        assert_eq!(out[1], 0.0);
        let e = preprocess_gray(&g, 100, 64, &mut out).unwrap_err();
        assert_eq!((e.width, e.height), (100, 64));
        let mut p = [0.0f32; S];
        out = [0.0; INPUT];
        out[0] = 1.0;
        pooled_features(&out, &mut p);
        assert_eq!(p[0], 1.0 / 16.0);
        assert_eq!(p[1], 0.0);
    }
}
