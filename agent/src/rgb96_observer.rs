//! The observer of a 96×96 RGB camera (Car Racing's): frame → preprocessing
//! ([`crate::rgb96`]) → frozen encoder → latent,
//! all in buffers allocated once before the first tick (feature `std`).

use crate::encoder::{Encoder, EncoderWeights, INPUT, LATENT};
use crate::mapping::MAX_DIMS;
use crate::model::{self, ModelError};
use crate::motion::{LatentMotion, MOTION_INPUT};
use crate::rgb96::{mirror_gray, preprocess, FRAME_BYTES, FRAME_H, FRAME_W};
use crate::runtime::Observer;
use dcoach_hw::{Camera, Error, ErrorKind, FrameFormat, PixelFormat, Stamp};

/// The frame format the encoder's preprocessing reads: 96×96 RGB.
pub const PIXEL_FORMAT: FrameFormat = FrameFormat {
    width: FRAME_W as u16,
    height: FRAME_H as u16,
    pixel: PixelFormat::Rgb8,
};

/// The fixed buffers of one frame's way to the latent (about 110 KB; boxed).
pub struct PixelPipeline {
    /// The frozen encoder with its activation buffers.
    pub encoder: Encoder,
    /// The last captured frame, rows × columns × RGB.
    pub frame: [u8; FRAME_BYTES],
    /// The last preprocessed frame: 64×64 gray in [0, 1].
    pub gray: [f32; INPUT],
    /// Its left–right mirror ([`mirror_gray`]), when one was asked for.
    pub mirrored: [f32; INPUT],
    /// The view's motion ([`PixelPipeline::features`] for a head of
    /// [`MOTION_INPUT`]), and the mirrored view's.
    pub motion: LatentMotion,
    /// The mirrored view's motion.
    pub motion_mirrored: LatentMotion,
    /// With motion: the last frame's mirrored latent and its motion.
    mirrored_features: [f32; MOTION_INPUT],
}

impl PixelPipeline {
    /// A pipeline with `weights`, on the heap (allocated once, here).
    pub fn boxed(weights: EncoderWeights) -> Box<Self> {
        let mut b: Box<Self> = Box::new(PixelPipeline {
            encoder: Encoder::zeroed(),
            frame: [0; FRAME_BYTES],
            gray: [0.0; INPUT],
            mirrored: [0.0; INPUT],
            motion: LatentMotion::new(),
            motion_mirrored: LatentMotion::new(),
            mirrored_features: [0.0; MOTION_INPUT],
        });
        b.encoder.weights = weights;
        b
    }

    /// Preprocesses and encodes `self.frame` into `latent`.
    pub fn encode_frame(&mut self, latent: &mut [f32; LATENT]) {
        preprocess(&self.frame, &mut self.gray);
        self.encoder.encode(&self.gray, latent);
    }

    /// Encodes the left–right mirror of the last preprocessed frame into
    /// `latent` (Car Racing's view as the mirrored world would show it).
    pub fn encode_mirrored(&mut self, latent: &mut [f32; LATENT]) {
        mirror_gray(&self.gray, &mut self.mirrored);
        self.encoder.encode(&self.mirrored, latent);
    }

    /// Preprocesses and encodes `frame` (96×96×3) into `latent`.
    pub fn encode_rgb(&mut self, frame: &[u8], latent: &mut [f32; LATENT]) {
        self.frame.copy_from_slice(&frame[..FRAME_BYTES]);
        self.encode_frame(latent);
    }
    /// A head's input from `self.frame`: for a head of [`LATENT`] inputs the
    /// latent ([`PixelPipeline::encode_frame`]); for one of [`MOTION_INPUT`]
    /// the latent and its motion ([`LatentMotion::push`]), and with
    /// `mirrored` the mirrored view's alike (encoded on every frame, for its
    /// own motion; kept for [`PixelPipeline::mirrored_features`]). A stream
    /// keeps one `mirrored` throughout.
    pub fn features<const S: usize>(&mut self, out: &mut [f32; S], mirrored: bool) {
        assert!(
            S == LATENT || S == MOTION_INPUT,
            "a pixel head sees {LATENT} or {MOTION_INPUT} inputs, not {S}"
        );
        let (z, motion) = out.split_at_mut(LATENT);
        let z: &mut [f32; LATENT] = z.try_into().expect("LATENT values");
        self.encode_frame(z);
        if S == MOTION_INPUT {
            self.motion.push(z, motion);
            if mirrored {
                mirror_gray(&self.gray, &mut self.mirrored);
                let (zm, m) = self.mirrored_features.split_at_mut(LATENT);
                let zm: &mut [f32; LATENT] = zm.try_into().expect("LATENT values");
                self.encoder.encode(&self.mirrored, zm);
                self.motion_mirrored.push(zm, m);
            }
        }
    }

    /// The input of the left–right mirror of the last frame
    /// ([`PixelPipeline::features`]'s twin, which made it for a head of
    /// [`MOTION_INPUT`] when asked to): its latent, and its motion for such
    /// a head.
    pub fn mirrored_features<const S: usize>(&mut self, out: &mut [f32; S]) {
        if S == MOTION_INPUT {
            out.copy_from_slice(&self.mirrored_features[..S]);
        } else {
            let z: &mut [f32; LATENT] = (&mut out[..LATENT]).try_into().expect("LATENT values");
            self.encode_mirrored(z);
        }
    }

    /// Forgets the view's past: the next frame starts the motion afresh.
    pub fn reset_motion(&mut self) {
        self.motion.reset();
        self.motion_mirrored.reset();
    }
}

/// An [`Observer`] for a 96×96 RGB camera: capture, preprocess, encode.
pub struct PixelObserver<C> {
    /// The camera.
    pub camera: C,
    /// The fixed buffers and the encoder.
    pub pipeline: Box<PixelPipeline>,
    /// Offer the mirrored view as each correction's twin, with the steering
    /// (action dimension 0) negated: Car Racing is left–right symmetric.
    pub mirror: bool,
}

/// The label sign of a Car Racing mirror twin: steering negated, pedals kept.
pub const MIRROR_SIGN: [f32; MAX_DIMS] = {
    let mut m = [1.0; MAX_DIMS];
    m[0] = -1.0;
    m
};

/// [`MIRROR_SIGN`] for the first `A` action dimensions.
pub fn mirror_sign<const A: usize>() -> [f32; A] {
    core::array::from_fn(|d| MIRROR_SIGN[d])
}

/// The action of a policy made left–right symmetric: the mean of its action
/// `y` on the view and the mirror of its action `ym` on the mirrored view.
pub fn symmetric_mean<const A: usize>(y: &[f32; A], ym: &[f32; A]) -> [f32; A] {
    core::array::from_fn(|d| 0.5 * (y[d] + MIRROR_SIGN[d] * ym[d]))
}

impl<C: Camera> PixelObserver<C> {
    /// An observer on `camera` with the encoder `weights`; refuses a camera of
    /// another frame format, naming both.
    pub fn new(camera: C, weights: EncoderWeights) -> Result<Self, String> {
        let f = camera.format();
        if f != PIXEL_FORMAT {
            return Err(format!(
                "camera delivers {}x{} {:?} frames; the encoder needs {}x{} Rgb8 (configure the camera to that size)",
                f.width, f.height, f.pixel, FRAME_W, FRAME_H
            ));
        }
        Ok(PixelObserver {
            camera,
            pipeline: PixelPipeline::boxed(weights),
            mirror: false,
        })
    }
}

/// For a head of [`LATENT`] inputs the latent; for one of [`MOTION_INPUT`]
/// the latent and the view's motion over the camera's stream
/// ([`PixelPipeline::features`]).
impl<C: Camera, const S: usize> Observer<S> for PixelObserver<C> {
    fn observe(&mut self, out: &mut [f32; S]) -> Result<Stamp, ErrorKind> {
        let stamp = self
            .camera
            .capture(&mut self.pipeline.frame)
            .map_err(|e| e.kind())?;
        self.pipeline.features(out, self.mirror);
        Ok(stamp)
    }

    fn twin(&mut self, out: &mut [f32; S]) -> Option<[f32; MAX_DIMS]> {
        if !self.mirror {
            return None;
        }
        self.pipeline.mirrored_features(out);
        Some(MIRROR_SIGN)
    }
}

/// Reads an encoder model file, whatever world it records (research and
/// tests; the product reads with [`load_encoder_for`]).
pub fn load_encoder(path: &std::path::Path) -> Result<EncoderWeights, String> {
    read_encoder_file(path, |found| found.map(|_| ()))
}

/// Reads an encoder model file for the world `world`: one recorded as
/// trained for another world is refused, naming both; one that records
/// nothing (written before dcoach did) is taken, with a warning.
pub fn load_encoder_for(
    path: &std::path::Path,
    world: model::TrainedFor,
) -> Result<EncoderWeights, String> {
    read_encoder_file(path, |found| check_trained_for(found, world))
}

/// The encoder file at `path`, its record judged by `check`.
fn read_encoder_file(
    path: &std::path::Path,
    check: impl FnOnce(Result<Option<model::TrainedFor>, ModelError>) -> Result<(), ModelError>,
) -> Result<EncoderWeights, String> {
    let bytes = crate::files::read_bounded(path, crate::files::MAX_MODEL_BYTES).map_err(|e| {
        format!(
            "encoder {}: {e}; pass a file written by `dcoach train-encoder`",
            path.display()
        )
    })?;
    let mut w: EncoderWeights = bytemuck::Zeroable::zeroed();
    check(model::read_encoder(
        &bytes,
        &EncoderWeights::shape(),
        w.params_mut(),
    ))
    .map_err(|e| format!("encoder {}: {e}", path.display()))?;
    Ok(w)
}

/// What [`model::read_encoder`] found, checked against the world `world`.
pub fn check_trained_for(
    found: Result<Option<model::TrainedFor>, ModelError>,
    world: model::TrainedFor,
) -> Result<(), ModelError> {
    match found? {
        Some(t) if t != world => Err(ModelError::TrainedForOther {
            file: t,
            expected: world,
        }),
        Some(_) => Ok(()),
        None => {
            eprintln!(
                "dcoach: warning: the encoder records nothing of what it was trained on (a file from before dcoach recorded it); it must be one trained on {}",
                world.frames()
            );
            Ok(())
        }
    }
}

/// Reads a pixel-policy bundle (encoder + policy head, and how to drive it)
/// written by `dcoach-robot --save`; `policy` receives the head's parameters.
pub fn load_pixel_policy(
    path: &std::path::Path,
    policy_shape: &model::Shape,
    policy: &mut [f32],
) -> Result<(EncoderWeights, model::Deployment), String> {
    let bytes = read_pixel_policy(path)?;
    decode_pixel_policy(path, &bytes, policy_shape, &mut [policy])
}

/// The bytes of the pixel-policy file at `path`.
pub fn read_pixel_policy(path: &std::path::Path) -> Result<Vec<u8>, String> {
    crate::files::read_bounded(path, crate::files::MAX_MODEL_BYTES)
        .map_err(|e| format!("policy {}: {e}", path.display()))
}

/// Decodes `bytes`, the pixel policy read from `path`, into the encoder and
/// one parameter slice per policy head ([`model::read_bundle`]); returns the
/// encoder and how the policy is to be driven.
pub fn decode_pixel_policy(
    path: &std::path::Path,
    bytes: &[u8],
    policy_shape: &model::Shape,
    heads: &mut [&mut [f32]],
) -> Result<(EncoderWeights, model::Deployment), String> {
    let mut w: EncoderWeights = bytemuck::Zeroable::zeroed();
    let deployment = model::read_bundle(
        bytes,
        &EncoderWeights::shape(),
        w.params_mut(),
        policy_shape,
        heads,
    )
    .map_err(|e| pixel_policy_error(path, e))?;
    Ok((w, deployment))
}

/// `e`, met reading the pixel policy at `path`, with what such a file holds.
pub fn pixel_policy_error(path: &std::path::Path, e: ModelError) -> String {
    format!(
        "policy {}: {e} (a pixel policy is an encoder file followed by one policy file per head and an optional deployment record, as `dcoach-robot --save` writes it)",
        path.display()
    )
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{RngExt, SeedableRng};

    fn encoder() -> EncoderWeights {
        let p = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("../models/encoder-car-racing.dcm");
        load_encoder(&p).unwrap()
    }

    /// A head of 512 inputs sees the latent and its change since four frames
    /// back (the first frame until then), its mirror twin the mirrored
    /// view's, and a reset starts the motion afresh; a head of 256 sees the
    /// latent alone, as before.
    #[test]
    fn a_motion_head_sees_the_latent_and_its_change_over_four_frames_and_the_mirror_alike() {
        let w = encoder();
        let mut rng = rand_pcg::Pcg64Mcg::seed_from_u64(3);
        let frames: Vec<Vec<u8>> = (0..7)
            .map(|_| (0..FRAME_BYTES).map(|_| rng.random::<u8>()).collect())
            .collect();
        let mut plain = PixelPipeline::boxed(w);
        let (mut z, mut zm) = (vec![], vec![]);
        for f in &frames {
            let mut a = [0.0f32; LATENT];
            plain.encode_rgb(f, &mut a);
            let mut b = [0.0f32; LATENT];
            plain.encode_mirrored(&mut b);
            z.push(a);
            zm.push(b);
        }
        let mut pipe = PixelPipeline::boxed(w);
        let mut out = [0.0f32; MOTION_INPUT];
        let mut twin = [0.0f32; MOTION_INPUT];
        for (t, f) in frames.iter().enumerate() {
            pipe.frame.copy_from_slice(f);
            pipe.features(&mut out, true);
            pipe.mirrored_features(&mut twin);
            let back = t.saturating_sub(crate::motion::MOTION_FRAMES);
            assert_eq!(&out[..LATENT], &z[t][..], "t {t}");
            assert_eq!(&twin[..LATENT], &zm[t][..], "t {t}");
            for d in 0..LATENT {
                assert_eq!(out[LATENT + d], z[t][d] - z[back][d], "t {t} d {d}");
                assert_eq!(twin[LATENT + d], zm[t][d] - zm[back][d], "t {t} d {d}");
            }
        }
        assert!(out[LATENT..].iter().any(|v| *v != 0.0), "the view moved");
        pipe.reset_motion();
        pipe.features(&mut out, true);
        assert!(out[LATENT..].iter().all(|v| *v == 0.0), "a new stream");
        let mut only = [0.0f32; LATENT];
        pipe.features(&mut only, true);
        assert_eq!(&only[..], &z[6][..]);
    }
}
