//! The view's motion for a Car Racing head: the latent's change over the last
//! few camera frames, so a head that sees one frame also sees which way the
//! view is moving (drifting towards an edge, turning into a bend, coming back
//! onto the road), in fixed buffers.

use crate::encoder::LATENT;

/// Frames back the motion is taken over: at Car Racing's 20.5 Hz, 0.2 s.
pub const MOTION_FRAMES: usize = 4;

/// Input of a head that sees the latent and its motion: latent, then motion.
pub const MOTION_INPUT: usize = 2 * LATENT;

/// The last [`MOTION_FRAMES`]` + 1` latents of one camera stream, a ring
/// (about 5 KB, no allocation).
#[derive(Clone)]
pub struct LatentMotion {
    past: [[f32; LATENT]; MOTION_FRAMES + 1],
    seen: u64,
}

impl Default for LatentMotion {
    fn default() -> Self {
        Self::new()
    }
}

impl LatentMotion {
    /// A history that has seen no frame.
    pub const fn new() -> Self {
        LatentMotion {
            past: [[0.0; LATENT]; MOTION_FRAMES + 1],
            seen: 0,
        }
    }

    /// Forgets every frame: the next one starts the stream (a new track in
    /// an evaluation).
    pub fn reset(&mut self) {
        self.seen = 0;
    }

    /// Frames seen since the stream began.
    pub fn seen(&self) -> u64 {
        self.seen
    }

    /// Takes the latent `z` of the next frame and writes its motion into
    /// `out`: `z` minus the latent of [`MOTION_FRAMES`] frames before, or
    /// of the stream's first frame while fewer have been seen (zero motion
    /// on the first frame).
    pub fn push(&mut self, z: &[f32; LATENT], out: &mut [f32]) {
        let k = (MOTION_FRAMES + 1) as u64;
        let now = (self.seen % k) as usize;
        let back = MOTION_FRAMES as u64;
        // (The first frame sits at 0 until `back` frames have been seen.)
        let old = (self.seen.saturating_sub(back) % k) as usize;
        self.past[now] = *z;
        for (o, (a, b)) in out
            .iter_mut()
            .zip(self.past[now].iter().zip(self.past[old].iter()))
        {
            *o = a - b;
        }
        self.seen += 1;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn frame(v: f32) -> [f32; LATENT] {
        core::array::from_fn(|d| v + d as f32)
    }

    #[test]
    fn the_motion_is_the_change_since_four_frames_back_and_the_first_frame_until_then() {
        let mut m = LatentMotion::new();
        let mut out = [9.0f32; LATENT];
        // Frames 0, 1, 4, 9, 16, ... (v = t²).
        let v = |t: u64| (t * t) as f32;
        for t in 0..12u64 {
            m.push(&frame(v(t)), &mut out);
            let back = t.saturating_sub(MOTION_FRAMES as u64);
            let want = v(t) - v(back);
            assert!(
                out.iter().all(|o| *o == want),
                "t {t}: {} vs {want}",
                out[0]
            );
        }
        assert_eq!(m.seen(), 12);
        // A reset starts a new stream: zero motion on its first frame.
        m.reset();
        m.push(&frame(100.0), &mut out);
        assert!(out.iter().all(|o| *o == 0.0));
        m.push(&frame(103.0), &mut out);
        assert!(out.iter().all(|o| *o == 3.0));
    }
}
