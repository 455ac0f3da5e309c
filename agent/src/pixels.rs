//! The pixel observer: camera frame → preprocessing → frozen encoder → latent,
//! all in buffers allocated once before the first tick (feature `std`).

use crate::encoder::{Encoder, EncoderWeights, INPUT, LATENT};
use crate::mapping::MAX_DIMS;
use crate::model::{self, ModelError};
use crate::preprocess::{mirror_gray, preprocess, FRAME_BYTES, FRAME_H, FRAME_W};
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
}

impl PixelPipeline {
    /// A pipeline with `weights`, on the heap (allocated once, here).
    pub fn boxed(weights: EncoderWeights) -> Box<Self> {
        let mut b: Box<Self> = Box::new(PixelPipeline {
            encoder: Encoder::zeroed(),
            frame: [0; FRAME_BYTES],
            gray: [0.0; INPUT],
            mirrored: [0.0; INPUT],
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

impl<C: Camera> Observer<LATENT> for PixelObserver<C> {
    fn observe(&mut self, out: &mut [f32; LATENT]) -> Result<Stamp, ErrorKind> {
        let stamp = self
            .camera
            .capture(&mut self.pipeline.frame)
            .map_err(|e| e.kind())?;
        self.pipeline.encode_frame(out);
        Ok(stamp)
    }

    fn twin(&mut self, out: &mut [f32; LATENT]) -> Option<[f32; MAX_DIMS]> {
        if !self.mirror {
            return None;
        }
        self.pipeline.encode_mirrored(out);
        Some(MIRROR_SIGN)
    }
}

/// Reads an encoder model file.
pub fn load_encoder(path: &std::path::Path) -> Result<EncoderWeights, String> {
    let bytes = std::fs::read(path).map_err(|e| {
        format!(
            "encoder {}: {e}; pass a file written by `dcoach train-encoder`",
            path.display()
        )
    })?;
    let mut w: EncoderWeights = bytemuck::Zeroable::zeroed();
    model::read_model(&bytes, &EncoderWeights::shape(), w.params_mut())
        .map_err(|e| format!("encoder {}: {e}", path.display()))?;
    Ok(w)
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
    std::fs::read(path).map_err(|e| format!("policy {}: {e}", path.display()))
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
