//! The observer of a gray camera, the Duckie preset's observation path
//! (feature `std`): a Gray8 camera →
//! box average to 64x64 → the frozen encoder (or the documented fixed
//! stand-in) → the 256 values the head reads; and the policy file it saves.

use crate::duckie::{self as preset, pooled_features, preprocess_gray};
use crate::encoder::{Encoder, EncoderWeights, INPUT, LATENT};
use crate::model;
use crate::runtime::Observer;
use dcoach_hw::{Camera, Error, ErrorKind, FrameFormat, PixelFormat, Stamp};
use std::path::Path;

/// What turns the 64x64 gray input into the 256 values the head reads.
#[derive(Clone)]
pub enum Features {
    /// The authors' frozen convolutional encoder.
    Encoder(Box<Encoder>),
    /// The documented stand-in: a fixed 16x16 box average (no training).
    Pooled,
}

impl Features {
    /// Loads `spec`: `pooled` for the stand-in, else an encoder model file.
    pub fn load(spec: &Path) -> Result<Features, String> {
        if spec.as_os_str() == "pooled" {
            return Ok(Features::Pooled);
        }
        let w = crate::rgb96_observer::load_encoder_for(spec, model::TrainedFor::Duckie)?;
        Ok(Features::Encoder(Box::new(Encoder::new(w))))
    }
    /// The encoder weights, if any.
    pub fn weights(&self) -> Option<&EncoderWeights> {
        match self {
            Features::Encoder(e) => Some(&e.weights),
            Features::Pooled => None,
        }
    }
    /// Input → features.
    pub fn apply(&mut self, input: &[f32; INPUT], out: &mut [f32; LATENT]) {
        match self {
            Features::Encoder(e) => e.encode(input, out),
            Features::Pooled => pooled_features(input, out),
        }
    }
}

/// An [`Observer`] for a Gray8 camera: capture, box-average to 64x64,
/// features. Buffers are allocated once, in [`GrayObserver::new`].
pub struct GrayObserver<C> {
    /// The camera.
    pub camera: C,
    format: FrameFormat,
    /// The last captured frame.
    pub frame: Vec<u8>,
    /// The last preprocessed input, 64x64 in [0, 1].
    pub input: Box<[f32; INPUT]>,
    /// The feature extractor.
    pub features: Features,
}

impl<C: Camera> GrayObserver<C> {
    /// An observer on `camera`; refuses a camera that is not Gray8 with sides
    /// that are multiples of 64, naming the format.
    pub fn new(camera: C, features: Features) -> Result<Self, String> {
        let f = camera.format();
        if f.pixel != PixelFormat::Gray8 {
            return Err(format!(
                "camera delivers {:?} frames; the Duckie preset needs Gray8 (the V4L2 driver converts)",
                f.pixel
            ));
        }
        preset::check_frame(f.width, f.height).map_err(|e| e.to_string())?;
        Ok(GrayObserver {
            camera,
            format: f,
            frame: vec![0; f.len()],
            input: Box::new([0.0; INPUT]),
            features,
        })
    }
}

impl<C: Camera> Observer<LATENT> for GrayObserver<C> {
    fn observe(&mut self, out: &mut [f32; LATENT]) -> Result<Stamp, ErrorKind> {
        let stamp = self.camera.capture(&mut self.frame).map_err(|e| e.kind())?;
        preprocess_gray(
            &self.frame,
            self.format.width,
            self.format.height,
            &mut self.input,
        )
        .map_err(|_| ErrorKind::InvalidData)?;
        self.features.apply(&self.input, out);
        Ok(stamp)
    }
}

/// The bytes `--save` writes: encoder + head bundle (or the head alone with
/// the stand-in features).
pub fn policy_bytes(
    weights: Option<&EncoderWeights>,
    learner: &preset::Learner,
) -> Result<Vec<u8>, String> {
    let ps = preset::shape();
    match weights {
        Some(w) => {
            let es = EncoderWeights::shape();
            let mut buf = vec![
                0u8;
                es.file_len(EncoderWeights::PARAMS)
                    + ps.file_len(preset::Policy::PARAMS)
            ];
            let n = model::write_bundle(
                &es,
                w.params(),
                &ps,
                &[learner.deployed().params()],
                model::Deployment::Alone,
                &mut buf,
            )
            .map_err(|e| e.to_string())?;
            buf.truncate(n);
            Ok(buf)
        }
        None => {
            let mut buf = vec![0u8; ps.file_len(preset::Policy::PARAMS)];
            let n = model::write_model(&ps, learner.deployed().params(), &mut buf)
                .map_err(|e| e.to_string())?;
            buf.truncate(n);
            Ok(buf)
        }
    }
}
