//! `dcoach-robot --record-frames`: a database of camera frames for training
//! the encoder (`dcoach train-encoder` reads it), from the robot's own camera
//! or from the Duckie simulator's exploring driver (feature `std`).
//!
//! The file is a NumPy `.npy` of little-endian float32 with shape
//! `(frames, 64, 64)`: each frame preprocessed exactly as the agent sees it
//! (Gray8 box-averaged to 64x64, in [0, 1]). It is written to a temporary
//! name, synced and renamed when complete.

use dcoach_agent::duckie::preprocess_gray;
use dcoach_agent::encoder::INPUT;
use dcoach_agent::npy::NpyWriter;
use dcoach_hw::{Camera, Error};
use std::path::Path;

/// Records `frames` frames from `camera`, keeping every `keep_every`-th
/// capture; capture errors are counted and skipped. Returns the errors seen.
pub fn record_camera<C: Camera>(
    mut camera: C,
    frames: usize,
    keep_every: u32,
    out: &Path,
    progress: bool,
) -> Result<u64, String> {
    let f = camera.format();
    dcoach_agent::duckie::check_frame(f.width, f.height).map_err(|e| e.to_string())?;
    let mut w = NpyWriter::create(out, frames, &[64, 64])?;
    dcoach_agent::npy::write_description(out, dcoach_agent::model::TrainedFor::Duckie)?;
    let mut buf = vec![0u8; f.len()];
    let mut input = Box::new([0.0f32; INPUT]);
    let (mut kept, mut n, mut errors) = (0usize, 0u64, 0u64);
    while kept < frames {
        match camera.capture(&mut buf) {
            Ok(_) => {
                n += 1;
                if n.is_multiple_of(keep_every.max(1) as u64) {
                    preprocess_gray(&buf, f.width, f.height, &mut input)
                        .map_err(|e| e.to_string())?;
                    w.push(&input[..])?;
                    kept += 1;
                    if progress && kept % 500 == 0 {
                        eprintln!("recorded {kept}/{frames} frames");
                    }
                }
            }
            Err(e) => {
                errors += 1;
                if errors > 100 && kept == 0 {
                    return Err(format!("the camera delivers no frames ({:?})", e.kind()));
                }
            }
        }
    }
    w.finish()?;
    Ok(errors)
}

/// Records `frames` frames of the Duckie simulator's exploring driver
/// (every second step), seeded by `seed`.
#[cfg(feature = "desk")]
pub fn record_sim(frames: usize, seed: u64, out: &Path) -> Result<(), String> {
    use dcoach_sims::duckie::explore::{ExploreNoise, Explorer};
    let mut e = Explorer::new(ExploreNoise::default(), seed);
    let mut w = NpyWriter::create(out, frames, &[64, 64])?;
    dcoach_agent::npy::write_description(out, dcoach_agent::model::TrainedFor::Duckie)?;
    let mut buf = vec![0u8; e.world.frame_len()];
    let m = *e.world.renderer().model();
    let mut input = Box::new([0.0f32; INPUT]);
    for _ in 0..frames {
        e.step();
        e.step();
        e.frame(&mut buf);
        preprocess_gray(&buf, m.width, m.height_px, &mut input).map_err(|e| e.to_string())?;
        w.push(&input[..])?;
    }
    w.finish()
}

#[cfg(all(test, feature = "desk"))]
mod tests {
    use super::*;

    #[test]
    fn sim_frames_make_a_valid_npy() {
        let dir = std::env::temp_dir().join(format!("dcoach-frames-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let p = dir.join("f.npy");
        record_sim(7, 1, &p).unwrap();
        let b = std::fs::read(&p).unwrap();
        assert_eq!(&b[..6], b"\x93NUMPY");
        let hl = u16::from_le_bytes([b[8], b[9]]) as usize;
        assert_eq!((10 + hl) % 64, 0);
        assert!(std::str::from_utf8(&b[10..10 + hl])
            .unwrap()
            .contains("(7, 64, 64)"));
        assert_eq!(b.len(), 10 + hl + 7 * 64 * 64 * 4);
        let v: Vec<f32> = b[10 + hl..]
            .chunks(4)
            .map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]]))
            .collect();
        assert!(v.iter().all(|x| (0.0..=1.0).contains(x)));
        assert!(v.iter().any(|x| *x > 0.7) && v.iter().any(|x| *x < 0.3));
        std::fs::remove_dir_all(&dir).ok();
    }
}
