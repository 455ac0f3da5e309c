//! Per-frame decode time of the camera's conversion paths for a 640x480
//! frame: MJPEG by the fixed [`MjpegDecoder`] (luma only, what the driver
//! uses), by `zune-jpeg` (luma only, the driver's fallback, for comparison)
//! and YUYV (Y plane), each to the full luma plane and on to the agent's
//! 64x64 gray frame, with the heap allocations per frame. Prints figures;
//! asserts nothing about time. Run:
//! `cargo bench -p dcoach-hw --features camera-v4l --bench decode`.
use dcoach_hw::camera::{CaptureFormat, FrameConverter};
use dcoach_hw::mjpeg::MjpegDecoder;
use std::alloc::{GlobalAlloc, Layout, System};
use std::sync::atomic::{AtomicU64, Ordering};
use std::time::Instant;

const W: usize = 640;
const H: usize = 480;

/// Counts allocations (to print allocations per frame next to the time).
struct Counting;
static ALLOCS: AtomicU64 = AtomicU64::new(0);
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, l: Layout) -> *mut u8 {
        ALLOCS.fetch_add(1, Ordering::Relaxed);
        unsafe { System.alloc(l) }
    }
    unsafe fn dealloc(&self, p: *mut u8, l: Layout) {
        unsafe { System.dealloc(p, l) }
    }
    unsafe fn realloc(&self, p: *mut u8, l: Layout, n: usize) -> *mut u8 {
        ALLOCS.fetch_add(1, Ordering::Relaxed);
        unsafe { System.realloc(p, l, n) }
    }
}
#[global_allocator]
static A: Counting = Counting;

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
    let a0 = ALLOCS.load(Ordering::Relaxed);
    let t = Instant::now();
    for _ in 0..iters {
        f();
    }
    let per = t.elapsed().as_secs_f64() / iters as f64;
    let allocs = (ALLOCS.load(Ordering::Relaxed) - a0) as f64 / iters as f64;
    println!(
        "{label:<52} {:>7.3} ms/frame ({:>6.0} frames/s) {allocs:>5.1} allocations/frame",
        per * 1e3,
        1.0 / per
    );
}

fn encode(ycc: &[u8], sampling: jpeg_encoder::SamplingFactor) -> Vec<u8> {
    let mut jpeg = Vec::new();
    let mut enc = jpeg_encoder::Encoder::new(&mut jpeg, 80);
    enc.set_sampling_factor(sampling);
    enc.encode(ycc, W as u16, H as u16, jpeg_encoder::ColorType::Ycbcr)
        .unwrap();
    jpeg
}

fn zune_luma(jpeg: &[u8], out: &mut [u8]) {
    use zune_jpeg::zune_core::bytestream::ZCursor;
    use zune_jpeg::zune_core::colorspace::ColorSpace;
    use zune_jpeg::zune_core::options::DecoderOptions;
    let opts = DecoderOptions::default().jpeg_set_out_colorspace(ColorSpace::Luma);
    let mut dec = zune_jpeg::JpegDecoder::new_with_options(ZCursor::new(jpeg), opts);
    dec.decode_into(out).unwrap();
}

fn main() {
    let ycc = scene();
    let j422 = encode(&ycc, jpeg_encoder::SamplingFactor::R_4_2_2);
    let j420 = encode(&ycc, jpeg_encoder::SamplingFactor::R_4_2_0);
    let mut yuyv = vec![0u8; W * H * 2];
    for (i, px) in yuyv.chunks_exact_mut(2).enumerate() {
        px[0] = ycc[3 * i];
        px[1] = ycc[3 * i + if i % 2 == 0 { 1 } else { 2 }];
    }
    println!(
        "640x480 frames; MJPEG q80 4:2:2 = {} bytes, 4:2:0 = {} bytes; target {}",
        j422.len(),
        j420.len(),
        std::env::consts::ARCH
    );
    let conv = |f| FrameConverter::new(f, W as u32, H as u32, 0, 64, 64, 0, "bench").unwrap();
    let (mut mj, mut yu) = (conv(CaptureFormat::Mjpeg), conv(CaptureFormat::Yuyv));
    let mut out = vec![0u8; 64 * 64];
    let mut luma = vec![0u8; W * H];
    let mut dec = MjpegDecoder::new(W as u16, H as u16);
    let n = std::env::var("DCOACH_BENCH_ITERS")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(200);
    for (name, jpeg) in [("4:2:2", &j422), ("4:2:0", &j420)] {
        time(&format!("MJPEG {name} -> luma, MjpegDecoder"), n, || {
            dec.decode_luma(jpeg, &mut luma).unwrap();
        });
        time(
            &format!("MJPEG {name} -> luma, zune-jpeg (fallback)"),
            n,
            || zune_luma(jpeg, &mut luma),
        );
    }
    time(
        "MJPEG 4:2:2 -> luma -> gray 64x64 (FrameConverter)",
        n,
        || mj.convert(&j422, &mut out).unwrap(),
    );
    time("YUYV        -> luma (FrameConverter)", n * 10, || {
        yu.to_luma(&yuyv).unwrap()
    });
    time(
        "YUYV        -> luma -> gray 64x64 (FrameConverter)",
        n * 10,
        || yu.convert(&yuyv, &mut out).unwrap(),
    );
}
