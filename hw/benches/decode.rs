//! Per-frame decode time of the camera's conversion paths for a 640x480
//! frame: MJPEG (zune-jpeg, luma only) and YUYV (Y plane), each to the full
//! luma plane and on to the agent's 64x64 gray frame. Prints figures; asserts
//! nothing about time. Run: `cargo bench -p dcoach-hw --features camera-v4l --bench decode`.
use dcoach_hw::camera::{CaptureFormat, FrameConverter};
use std::time::Instant;

const W: usize = 640;
const H: usize = 480;

/// A camera-like scene: smooth gradients plus deterministic noise (so the
/// JPEG is not trivially compressible).
fn scene() -> Vec<u8> {
    let mut s = 0x2545_F491u32;
    let mut v = Vec::with_capacity(W * H * 3);
    for y in 0..H {
        for x in 0..W {
            s ^= s << 13;
            s ^= s >> 17;
            s ^= s << 5;
            let n = (s % 24) as i32 - 12;
            let l = (40 + x * 140 / W + y * 50 / H) as i32 + n;
            v.extend_from_slice(&[
                l.clamp(0, 255) as u8,
                (110 + x % 40) as u8,
                (140 - y % 30) as u8,
            ]);
        }
    }
    v
}

fn time(label: &str, iters: u32, mut f: impl FnMut()) {
    for _ in 0..iters / 10 + 1 {
        f();
    }
    let t = Instant::now();
    for _ in 0..iters {
        f();
    }
    let per = t.elapsed().as_secs_f64() / iters as f64;
    println!(
        "{label:<44} {:>8.3} ms/frame  ({:>6.0} frames/s)",
        per * 1e3,
        1.0 / per
    );
}

fn main() {
    let ycc = scene();
    let mut jpeg = Vec::new();
    let mut enc = jpeg_encoder::Encoder::new(&mut jpeg, 80);
    enc.set_sampling_factor(jpeg_encoder::SamplingFactor::R_4_2_2);
    enc.encode(&ycc, W as u16, H as u16, jpeg_encoder::ColorType::Ycbcr)
        .unwrap();
    let mut yuyv = vec![0u8; W * H * 2];
    for (i, px) in yuyv.chunks_exact_mut(2).enumerate() {
        px[0] = ycc[3 * i];
        px[1] = ycc[3 * i + if i % 2 == 0 { 1 } else { 2 }];
    }
    println!(
        "640x480 frames; MJPEG 4:2:2 q80 = {} bytes; target {}",
        jpeg.len(),
        std::env::consts::ARCH
    );
    let mut out = vec![0u8; 64 * 64];
    let mut mj = FrameConverter::new(
        CaptureFormat::Mjpeg,
        W as u32,
        H as u32,
        0,
        64,
        64,
        0,
        "bench",
    )
    .unwrap();
    let mut yu = FrameConverter::new(
        CaptureFormat::Yuyv,
        W as u32,
        H as u32,
        0,
        64,
        64,
        0,
        "bench",
    )
    .unwrap();
    let n = std::env::var("DCOACH_BENCH_ITERS")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(200);
    time("MJPEG 640x480 -> luma 640x480", n, || {
        mj.to_luma(&jpeg).unwrap()
    });
    time("MJPEG 640x480 -> luma -> gray 64x64", n, || {
        mj.convert(&jpeg, &mut out).unwrap()
    });
    time("YUYV  640x480 -> luma 640x480", n * 10, || {
        yu.to_luma(&yuyv).unwrap()
    });
    time("YUYV  640x480 -> luma -> gray 64x64", n * 10, || {
        yu.convert(&yuyv, &mut out).unwrap()
    });
}
