//! `dcoach train-encoder`: the authors' convolutional autoencoder, trained
//! with candle on the CPU, and its encoder exported in the agent's model
//! format.
//!
//! Architecture (as the authors' TensorFlow code): encoder three 3×3
//! stride-2 "SAME" convolutions with 16, 8, 4 filters and ReLU (64 → 32 → 16
//! → 8; latent 8×8×4 = 256); decoder three 3×3 stride-2 "SAME" transposed
//! convolutions with 8, 16 filters (ReLU) and 1 filter (sigmoid) back to
//! 64×64. TensorFlow's "SAME" with stride 2 on even sizes pads 0 before and 1
//! after: candle's symmetric padding cannot say that, so the input is padded
//! explicitly (one zero row/column at the end) before a valid convolution,
//! and a transposed convolution's `2n + 1` output is cropped to its first `2n`
//! rows/columns. Loss MSE; Adam lr 0.001 (β 0.9 / 0.999, ε 1e-8, no weight
//! decay); batch 100; 20 epochs; Glorot-uniform kernels and zero biases drawn
//! from a seeded `Pcg64Mcg`; each epoch visits the frames in a seeded random
//! order (the authors drew each batch at random).

use candle_core::{DType, Device, Tensor, Var};
use candle_nn::{AdamW, Optimizer, ParamsAdamW};
use dcoach_agent::encoder::{EncoderWeights, INPUT, LATENT};
use dcoach_agent::model;
use rand::{RngExt, SeedableRng};
use rand_pcg::Pcg64Mcg;
use std::path::PathBuf;

/// Arguments of `dcoach train-encoder`.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// Frame database (.npy float32 (frames, 64, 64) in [0, 1], from `dcoach explore`).
    #[arg(long)]
    pub data: PathBuf,
    /// Output encoder model file (the agent's model format, kind encoder).
    #[arg(long)]
    pub out: PathBuf,
    /// The world the frames come from, recorded in the encoder so that no
    /// other world takes it: car-racing or duckie (default: what the
    /// frames' FILE.json beside them says, as `dcoach explore` and
    /// `dcoach-robot --record-frames` write it).
    #[arg(long = "for")]
    pub trained_for: Option<String>,
    /// Epochs.
    #[arg(long, default_value_t = 20)]
    pub epochs: usize,
    /// Mini-batch size.
    #[arg(long, default_value_t = 100)]
    pub batch: usize,
    /// Adam learning rate.
    #[arg(long, default_value_t = 0.001)]
    pub lr: f64,
    /// Seed of the initial weights and of the batch order.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// PNG of inputs (top row) beside their reconstructions (bottom row);
    /// default: OUT with the extension .png.
    #[arg(long)]
    pub png: Option<PathBuf>,
    /// Use at most this many frames of the database (0: all).
    #[arg(long, default_value_t = 0)]
    pub limit: usize,
    /// Weight of an L1 penalty on the latent added to the MSE (this times the
    /// mean latent value; what 1e-4 does to teaching: models/README.md); 0:
    /// the authors' MSE alone.
    #[arg(long, default_value_t = 0.0)]
    pub latent_l1: f64,
}

/// The autoencoder's parameters (candle layouts: conv kernels (out, in, kh,
/// kw), transposed-conv kernels (in, out, kh, kw)).
pub struct Autoencoder {
    /// Encoder kernels and biases, layer by layer.
    pub enc: [(Var, Var); 3],
    /// Decoder kernels and biases, layer by layer.
    pub dec: [(Var, Var); 3],
}

fn glorot(
    rng: &mut Pcg64Mcg,
    shape: (usize, usize, usize, usize),
    fan_in: usize,
    fan_out: usize,
) -> candle_core::Result<Var> {
    let limit = (6.0 / (fan_in + fan_out) as f64).sqrt() as f32;
    let n = shape.0 * shape.1 * shape.2 * shape.3;
    let v: Vec<f32> = (0..n).map(|_| rng.random_range(-limit..limit)).collect();
    Var::from_tensor(&Tensor::from_vec(v, shape, &Device::Cpu)?)
}

fn zeros(n: usize) -> candle_core::Result<Var> {
    Var::zeros(n, DType::F32, &Device::Cpu)
}

impl Autoencoder {
    /// Glorot-uniform kernels and zero biases from `seed`.
    pub fn new(seed: u64) -> candle_core::Result<Self> {
        let mut rng = Pcg64Mcg::seed_from_u64(seed);
        let e = [(1usize, 16usize), (16, 8), (8, 4)];
        let d = [(4usize, 8usize), (8, 16), (16, 1)];
        let mut enc = Vec::new();
        for (ci, co) in e {
            enc.push((
                glorot(&mut rng, (co, ci, 3, 3), 9 * ci, 9 * co)?,
                zeros(co)?,
            ));
        }
        let mut dec = Vec::new();
        for (ci, co) in d {
            dec.push((
                glorot(&mut rng, (ci, co, 3, 3), 9 * ci, 9 * co)?,
                zeros(co)?,
            ));
        }
        let to3 = |v: Vec<(Var, Var)>| -> [(Var, Var); 3] {
            let mut it = v.into_iter();
            [it.next().unwrap(), it.next().unwrap(), it.next().unwrap()]
        };
        Ok(Autoencoder {
            enc: to3(enc),
            dec: to3(dec),
        })
    }

    /// Every trainable variable.
    pub fn vars(&self) -> Vec<Var> {
        self.enc
            .iter()
            .chain(self.dec.iter())
            .flat_map(|(k, b)| [k.clone(), b.clone()])
            .collect()
    }

    /// Latent (B, 4, 8, 8) of frames (B, 1, 64, 64).
    pub fn encode(&self, x: &Tensor) -> candle_core::Result<Tensor> {
        let mut h = x.clone();
        for (k, b) in &self.enc {
            // TF SAME, stride 2, even size: zero row/column after, none before.
            let p = h.pad_with_zeros(2, 0, 1)?.pad_with_zeros(3, 0, 1)?;
            let c = b.dims1()?;
            h = p
                .conv2d(k, 0, 2, 1, 1)?
                .broadcast_add(&b.reshape((1, c, 1, 1))?)?
                .relu()?;
        }
        Ok(h)
    }

    /// Reconstruction (B, 1, 64, 64) of a latent (B, 4, 8, 8).
    pub fn decode(&self, z: &Tensor) -> candle_core::Result<Tensor> {
        let mut h = z.clone();
        for (i, (k, b)) in self.dec.iter().enumerate() {
            let n = h.dim(2)?;
            let c = b.dims1()?;
            let t = h
                .conv_transpose2d(k, 0, 0, 2, 1)?
                .narrow(2, 0, 2 * n)?
                .narrow(3, 0, 2 * n)?;
            let t = t.broadcast_add(&b.reshape((1, c, 1, 1))?)?;
            h = if i == 2 {
                candle_nn::ops::sigmoid(&t)?
            } else {
                t.relu()?
            };
        }
        Ok(h)
    }

    /// The latent flattened in the agent's order (HWC: `(y·8 + x)·4 + c`), (B, 256).
    pub fn latent_hwc(&self, x: &Tensor) -> candle_core::Result<Tensor> {
        let b = x.dim(0)?;
        self.encode(x)?.permute((0, 2, 3, 1))?.reshape((b, LATENT))
    }

    /// The encoder in the agent's layout (kernels HWIO, then biases).
    pub fn export(&self) -> candle_core::Result<EncoderWeights> {
        let mut w: EncoderWeights = bytemuck::Zeroable::zeroed();
        let mut flat = Vec::with_capacity(EncoderWeights::PARAMS);
        for (k, b) in &self.enc {
            // (co, ci, ky, kx) -> (ky, kx, ci, co)
            flat.extend(
                k.as_tensor()
                    .permute((2, 3, 1, 0))?
                    .flatten_all()?
                    .to_vec1::<f32>()?,
            );
            flat.extend(b.as_tensor().to_vec1::<f32>()?);
        }
        w.params_mut().copy_from_slice(&flat);
        Ok(w)
    }
}

/// Frames `idx` of `data` (each 64·64) as a (B, 1, 64, 64) tensor.
pub fn batch(data: &[f32], idx: &[usize]) -> candle_core::Result<Tensor> {
    let mut v = Vec::with_capacity(idx.len() * INPUT);
    for &i in idx {
        v.extend_from_slice(&data[i * INPUT..(i + 1) * INPUT]);
    }
    Tensor::from_vec(v, (idx.len(), 1, 64, 64), &Device::Cpu)
}

fn ce(e: candle_core::Error) -> String {
    format!("candle: {e}")
}

/// Trains the autoencoder on `data` (frames × 4096) to the MSE plus
/// `latent_l1` times the mean latent value; returns it and the mean loss of
/// each epoch.
pub fn train(
    data: &[f32],
    epochs: usize,
    batch_size: usize,
    lr: f64,
    seed: u64,
    latent_l1: f64,
    progress: bool,
) -> Result<(Autoencoder, Vec<f32>), String> {
    let n = data.len() / INPUT;
    let bs = batch_size.clamp(1, n.max(1));
    let per_epoch = n / bs;
    let ae = Autoencoder::new(seed).map_err(ce)?;
    let mut opt = AdamW::new(
        ae.vars(),
        ParamsAdamW {
            lr,
            beta1: 0.9,
            beta2: 0.999,
            eps: 1e-8,
            weight_decay: 0.0,
        },
    )
    .map_err(ce)?;
    let mut rng = Pcg64Mcg::seed_from_u64(seed ^ 0x005E_ED0F_BA7C_0000);
    let mut order: Vec<usize> = (0..n).collect();
    let bar = if progress {
        let b = indicatif::ProgressBar::new((epochs * per_epoch) as u64);
        b.set_style(
            indicatif::ProgressStyle::with_template(
                "epoch {msg} {bar:30} {pos}/{len} batches  eta {eta}",
            )
            .map_err(|e| e.to_string())?,
        );
        b
    } else {
        indicatif::ProgressBar::hidden()
    };
    let mut epoch_loss = Vec::with_capacity(epochs);
    for ep in 0..epochs {
        for i in (1..n).rev() {
            let j = rng.random_range(0..=i as u64) as usize;
            order.swap(i, j);
        }
        let mut sum = 0.0f64;
        for b in 0..per_epoch {
            let x = batch(data, &order[b * bs..(b + 1) * bs]).map_err(ce)?;
            let z = ae.encode(&x).map_err(ce)?;
            let y = ae.decode(&z).map_err(ce)?;
            let mut loss = (y - &x)
                .map_err(ce)?
                .sqr()
                .map_err(ce)?
                .mean_all()
                .map_err(ce)?;
            if latent_l1 > 0.0 {
                let l1 = (z.mean_all().map_err(ce)? * latent_l1).map_err(ce)?;
                loss = (loss + l1).map_err(ce)?;
            }
            opt.backward_step(&loss).map_err(ce)?;
            let l = loss.to_scalar::<f32>().map_err(ce)?;
            sum += l as f64;
            bar.set_message(format!("{}/{epochs}  loss {l:.5}", ep + 1));
            bar.inc(1);
        }
        epoch_loss.push((sum / per_epoch.max(1) as f64) as f32);
    }
    bar.finish();
    Ok((ae, epoch_loss))
}

/// Checks a weight for `--latent-l1`: zero (the MSE alone) or positive and finite.
pub fn check_latent_l1(w: f64) -> Result<f64, String> {
    if w >= 0.0 && w.is_finite() {
        Ok(w)
    } else {
        Err(format!(
            "--latent-l1 {w} is not zero or positive; give e.g. 1e-4 (0: the MSE alone)"
        ))
    }
}

/// How sparse the latent is on the frames `probe` of `data`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LatentSparsity {
    /// Latent units non-zero on at least one probe frame.
    pub live: usize,
    /// Share of all the probe frames' latent values that are non-zero, in [0, 1].
    pub nonzero: f64,
    /// Mean latent value (what the L1 penalty weighs).
    pub mean: f64,
}

/// Measures [`LatentSparsity`] on the frames `probe` of `data`.
pub fn latent_sparsity(
    ae: &Autoencoder,
    data: &[f32],
    probe: &[usize],
) -> Result<LatentSparsity, String> {
    let z = ae
        .latent_hwc(&batch(data, probe).map_err(ce)?)
        .map_err(ce)?;
    let z = z.flatten_all().map_err(ce)?.to_vec1::<f32>().map_err(ce)?;
    let live = (0..LATENT)
        .filter(|&j| (0..probe.len()).any(|i| z[i * LATENT + j] > 0.0))
        .count();
    let n = z.len().max(1) as f64;
    Ok(LatentSparsity {
        live,
        nonzero: z.iter().filter(|v| **v > 0.0).count() as f64 / n,
        mean: z.iter().map(|v| *v as f64).sum::<f64>() / n,
    })
}

/// Mean squared reconstruction error over all of `data`.
pub fn dataset_loss(ae: &Autoencoder, data: &[f32]) -> Result<f32, String> {
    let n = data.len() / INPUT;
    let mut sum = 0.0f64;
    let mut s = 0;
    while s < n {
        let e = (s + 200).min(n);
        let idx: Vec<usize> = (s..e).collect();
        let x = batch(data, &idx).map_err(ce)?;
        let y = ae.decode(&ae.encode(&x).map_err(ce)?).map_err(ce)?;
        let l = (y - &x)
            .map_err(ce)?
            .sqr()
            .map_err(ce)?
            .sum_all()
            .map_err(ce)?
            .to_scalar::<f32>()
            .map_err(ce)?;
        sum += l as f64;
        s = e;
    }
    Ok((sum / (n * INPUT).max(1) as f64) as f32)
}

/// Writes inputs (top) and reconstructions (bottom) of `idx`, 3× enlarged.
fn write_png(
    ae: &Autoencoder,
    data: &[f32],
    idx: &[usize],
    path: &std::path::Path,
) -> Result<(), String> {
    let x = batch(data, idx).map_err(ce)?;
    let y = ae.decode(&ae.encode(&x).map_err(ce)?).map_err(ce)?;
    let rec = y.flatten_all().map_err(ce)?.to_vec1::<f32>().map_err(ce)?;
    let (k, gap) = (3usize, 4usize);
    let cols = idx.len();
    let (w, h) = (cols * (64 * k + gap), 2 * (64 * k + gap));
    let mut img = vec![255u8; w * h * 3];
    for (c, &i) in idx.iter().enumerate() {
        for (row, src) in [
            &data[i * INPUT..(i + 1) * INPUT],
            &rec[c * INPUT..(c + 1) * INPUT],
        ]
        .iter()
        .enumerate()
        {
            for py in 0..64 * k {
                for px in 0..64 * k {
                    let v = (src[(py / k) * 64 + px / k] * 255.0)
                        .round()
                        .clamp(0.0, 255.0) as u8;
                    let d = ((row * (64 * k + gap) + py) * w + c * (64 * k + gap) + px) * 3;
                    img[d..d + 3].copy_from_slice(&[v, v, v]);
                }
            }
        }
    }
    crate::png_io::write_rgb(path, w as u32, h as u32, &img)
}

/// Writes the encoder of `ae` as an agent model file at `path` (atomically).
pub fn save_encoder(
    ae: &Autoencoder,
    trained: model::TrainedFor,
    path: &std::path::Path,
) -> Result<EncoderWeights, String> {
    let w = ae.export().map_err(ce)?;
    if let Some(i) = w.params().iter().position(|p| !p.is_finite()) {
        return Err(format!(
            "{}: not written: training diverged (encoder weight {i} is {}); lower --lr or check the frames",
            path.display(),
            w.params()[i]
        ));
    }
    let shape = EncoderWeights::shape();
    let mut buf = vec![0u8; shape.file_len(EncoderWeights::PARAMS) + model::ENCODER_RECORD_LEN];
    let n =
        model::write_encoder(&shape, w.params(), trained, &mut buf).map_err(|e| e.to_string())?;
    dcoach_agent::files::write_atomic(path, &buf[..n])
        .map_err(|e| format!("{}: {e}", path.display()))?;
    Ok(w)
}

/// Refuses frames holding NaN, infinities or values outside 0..=1 (gray
/// levels), naming the first frame and pixel: they would train an encoder
/// of NaN weights.
pub fn check_frames(path: &std::path::Path, data: &[f32]) -> Result<(), String> {
    match data.iter().position(|v| !(0.0..=1.0).contains(v)) {
        None => Ok(()),
        Some(i) => Err(format!(
            "{}: frame {} pixel ({}, {}) is {} ({} such values); gray frames hold 0..1: the recording is damaged, record it again (or --limit to the frames before)",
            path.display(),
            i / INPUT,
            i % INPUT / 64,
            i % 64,
            data[i],
            data.iter().filter(|v| !(0.0..=1.0).contains(*v)).count()
        )),
    }
}

/// The world the frames are from: `--for`, else their description file.
fn trained_for(a: &Args) -> Result<model::TrainedFor, String> {
    let parse = |s: &str, from: &str| {
        model::TrainedFor::parse(s).ok_or_else(|| {
            format!("{from}: \"{s}\" is no world with a camera; give car-racing or duckie")
        })
    };
    if let Some(w) = &a.trained_for {
        return parse(w, "--for");
    }
    let desc = dcoach_agent::npy::description_path(&a.data);
    match dcoach_agent::npy::read_description(&a.data)? {
        Some(w) => parse(&w, &desc.display().to_string()),
        None => Err(format!(
            "{}: nothing says which world these frames are from (no {} beside them); give --for car-racing or --for duckie",
            a.data.display(),
            desc.display()
        )),
    }
}

/// Runs `dcoach train-encoder`.
pub fn run(a: Args) -> Result<(), String> {
    check_latent_l1(a.latent_l1)?;
    let trained = trained_for(&a)?;
    let (shape, mut data) = dcoach_agent::npy::read_f32(&a.data)?;
    if shape.len() != 3 || shape[1] != 64 || shape[2] != 64 {
        return Err(format!(
            "{}: shape {:?}, expected (frames, 64, 64) gray frames from `dcoach explore`",
            a.data.display(),
            shape
        ));
    }
    if a.limit > 0 && a.limit < shape[0] {
        data.truncate(a.limit * INPUT);
    }
    check_frames(&a.data, &data)?;
    let n = data.len() / INPUT;
    if n < a.batch {
        return Err(format!(
            "{} holds {n} frames, fewer than one batch of {}",
            a.data.display(),
            a.batch
        ));
    }
    println!(
        "train-encoder: {n} frames, {} epochs of {} batches of {}, Adam lr {}, seed {}, candle CPU ({} threads)",
        a.epochs,
        n / a.batch,
        a.batch,
        a.lr,
        a.seed,
        candle_core::utils::get_num_threads()
    );
    if a.latent_l1 > 0.0 {
        println!(
            "loss: MSE + {} x mean latent value (L1 on the latent)",
            a.latent_l1
        );
    }
    let t0 = std::time::Instant::now();
    let (ae, losses) = train(&data, a.epochs, a.batch, a.lr, a.seed, a.latent_l1, true)?;
    let secs = t0.elapsed().as_secs_f64();
    for (i, l) in losses.iter().enumerate() {
        println!("epoch {:2}: mean batch loss {l:.6}", i + 1);
    }
    let full = dataset_loss(&ae, &data)?;
    let probe: Vec<usize> = (0..n).step_by((n / 500).max(1)).collect();
    let sp = latent_sparsity(&ae, &data, &probe)?;
    println!(
        "latent: {} of {LATENT} units ever non-zero on {} probe frames; {:.1} % of values non-zero, mean value {:.3}",
        sp.live,
        probe.len(),
        100.0 * sp.nonzero,
        sp.mean
    );
    let w = save_encoder(&ae, trained, &a.out)?;
    println!("final MSE over all {n} frames: {full:.6}  (training {secs:.1} s)");
    println!(
        "encoder: {} ({} parameters, sha256 {})",
        a.out.display(),
        EncoderWeights::PARAMS,
        dcoach_agent::files::params_sha256(w.params())
    );
    let png = a.png.clone().unwrap_or_else(|| a.out.with_extension("png"));
    let mut rng = Pcg64Mcg::seed_from_u64(a.seed ^ 0x9A9);
    let idx: Vec<usize> = (0..8)
        .map(|_| rng.random_range(0..n as u64) as usize)
        .collect();
    write_png(&ae, &data, &idx, &png)?;
    println!(
        "reconstructions: {} (top: inputs, bottom: reconstructions)",
        png.display()
    );
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use dcoach_agent::encoder::Encoder;
    use dcoach_agent::rgb96::preprocess;
    use dcoach_sims::car_racing::{CarRacing, CarRacingConfig, PathFollower, PursuitParams};

    /// Preprocessed Car Racing frames: the teacher drives two tracks, with a
    /// swerve every so often so some views are off the road.
    fn car_racing_frames(n: usize) -> Vec<f32> {
        let mut w = CarRacing::with_run_seed(CarRacingConfig::default(), 42);
        let mut f = PathFollower::new(PursuitParams::default());
        let mut out = Vec::with_capacity(n * INPUT);
        let mut g = [0.0f32; INPUT];
        let mut frame = [0u8; dcoach_agent::rgb96::FRAME_BYTES];
        let mut t = 0;
        while out.len() < n * INPUT {
            if t % 3 == 0 {
                frame.copy_from_slice(w.frame());
                preprocess(&frame, &mut g);
                out.extend_from_slice(&g);
            }
            let mut a = f.action(&w.track, &w.car);
            if (t / 40) % 4 == 3 {
                a = [0.8, 0.5, 0.0];
            }
            if w.step(a).end.is_some() {
                w.next_episode();
                f.reset();
            }
            t += 1;
        }
        out
    }

    #[test]
    fn agent_encoder_matches_candle_on_car_racing_frames() {
        let n = 120;
        let data = car_racing_frames(n);
        // A few training steps so biases and kernels are not at their init.
        let (ae, losses) = train(&data, 3, 10, 0.001, 3, 0.0, false).unwrap();
        assert!(
            losses[2] < losses[0],
            "training must reduce the loss: {losses:?}"
        );
        let dir = std::env::temp_dir().join(format!("dcoach-parity-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("enc.dcm");
        save_encoder(&ae, model::TrainedFor::CarRacing, &path).unwrap();
        // The agent loads the exported file the way the robot does.
        let weights = dcoach_agent::rgb96_observer::load_encoder(&path).unwrap();
        let mut enc = Box::new(Encoder::new(weights));
        let idx: Vec<usize> = (0..n).collect();
        let z = ae
            .latent_hwc(&batch(&data, &idx).unwrap())
            .unwrap()
            .flatten_all()
            .unwrap()
            .to_vec1::<f32>()
            .unwrap();
        let (mut max_diff, mut max_abs, mut nonzero) = (0.0f32, 0.0f32, 0usize);
        for i in 0..n {
            let mut frame = [0.0f32; INPUT];
            frame.copy_from_slice(&data[i * INPUT..(i + 1) * INPUT]);
            let mut lat = [0.0f32; LATENT];
            enc.encode(&frame, &mut lat);
            for (a, b) in lat.iter().zip(&z[i * LATENT..(i + 1) * LATENT]) {
                max_diff = max_diff.max((a - b).abs());
                max_abs = max_abs.max(a.abs());
                nonzero += (*a > 0.0) as usize;
            }
        }
        println!("parity over {n} frames: max |agent - candle| = {max_diff:e}, max |latent| = {max_abs}, {nonzero} non-zero values");
        assert!(
            max_abs > 0.1 && nonzero > n * 20,
            "latents must be non-trivial"
        );
        assert!(max_diff <= 1e-5, "max abs difference {max_diff}");
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn training_is_reproducible_and_seed_dependent() {
        let data = car_racing_frames(40);
        let run = |seed| {
            let (ae, l) = train(&data, 1, 10, 0.001, seed, 0.0, false).unwrap();
            (ae.export().unwrap(), l)
        };
        let (a, la) = run(5);
        let (b, lb) = run(5);
        let (c, _) = run(6);
        assert_eq!(a.params(), b.params(), "same seed, same weights");
        assert_eq!(la, lb);
        assert_ne!(a.params(), c.params());
    }

    #[test]
    fn frames_with_nan_or_out_of_range_values_are_refused_by_frame_and_pixel() {
        let p = std::path::Path::new("frames.npy");
        let mut data = vec![0.5f32; 3 * INPUT];
        assert!(check_frames(p, &data).is_ok());
        data[INPUT + 64 * 2 + 5] = f32::NAN;
        let e = check_frames(p, &data).unwrap_err();
        assert!(
            e.contains("frame 1 pixel (2, 5) is NaN (1 such values)"),
            "{e}"
        );
        data[INPUT + 64 * 2 + 5] = 0.5;
        data[2 * INPUT] = 255.0;
        let e = check_frames(p, &data).unwrap_err();
        assert!(e.contains("frame 2 pixel (0, 0) is 255"), "{e}");
    }

    #[test]
    fn a_negative_or_non_finite_l1_weight_is_refused_by_name() {
        assert_eq!(check_latent_l1(0.0), Ok(0.0));
        assert_eq!(check_latent_l1(1e-4), Ok(1e-4));
        for w in [-1e-4, f64::NAN, f64::INFINITY] {
            let e = check_latent_l1(w).unwrap_err();
            assert!(e.contains("--latent-l1") && e.contains("1e-4"), "{e}");
        }
    }

    #[test]
    fn an_l1_penalty_on_the_latent_shrinks_it_and_leaves_it_alive() {
        let data = car_racing_frames(100);
        let probe: Vec<usize> = (0..100).collect();
        let measure = |l1| {
            let (ae, _) = train(&data, 8, 10, 0.001, 1, l1, false).unwrap();
            latent_sparsity(&ae, &data, &probe).unwrap()
        };
        let (plain, l1) = (measure(0.0), measure(1e-4));
        println!("latent: MSE alone {plain:?}; with L1 1e-4 {l1:?}");
        assert!(
            l1.mean < 0.96 * plain.mean,
            "L1 1e-4 must lower the mean latent value: {} against {}",
            l1.mean,
            plain.mean
        );
        assert!(
            l1.nonzero > 0.3 && l1.live > 100,
            "the latent must stay alive: {l1:?}"
        );
    }

    #[test]
    fn decoder_restores_the_input_size_with_tf_same_geometry() {
        let ae = Autoencoder::new(1).unwrap();
        let x = Tensor::zeros((2, 1, 64, 64), DType::F32, &Device::Cpu).unwrap();
        let z = ae.encode(&x).unwrap();
        assert_eq!(z.dims(), &[2, 4, 8, 8]);
        assert_eq!(ae.decode(&z).unwrap().dims(), &[2, 1, 64, 64]);
        // A single bright pixel at (0, 0) reaches only latent (0, 0): SAME pads after, not before.
        let mut v = vec![0.0f32; 4096];
        v[0] = 1.0;
        let x = Tensor::from_vec(v, (1, 1, 64, 64), &Device::Cpu).unwrap();
        let w = ae.export().unwrap();
        let z = ae
            .latent_hwc(&x)
            .unwrap()
            .flatten_all()
            .unwrap()
            .to_vec1::<f32>()
            .unwrap();
        let mut enc = Box::new(Encoder::new(w));
        let mut f = [0.0f32; INPUT];
        f[0] = 1.0;
        let mut lat = [0.0f32; LATENT];
        enc.encode(&f, &mut lat);
        for (a, b) in lat.iter().zip(&z) {
            assert!((a - b).abs() <= 1e-6);
        }
    }
}
