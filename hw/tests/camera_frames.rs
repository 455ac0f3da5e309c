//! The camera's decoding paths on frames the test encodes itself, and the
//! device path on whatever this machine has. The fixed MJPEG decoder is
//! compared with `zune-jpeg` on frames `jpeg-encoder` writes in every
//! sampling mode cameras use, with and without Huffman tables and restart
//! intervals, and fed garbage.
#![cfg(feature = "camera-v4l")]

mod common;

use common::strip_dht;
use dcoach_hw::camera::{
    has_huffman_tables, CameraConfig, CaptureFormat, FrameConverter, V4lCamera,
};
use dcoach_hw::frame::resize_area;
use dcoach_hw::mjpeg::{MjpegDecoder, MjpegError, Unsupported};
use dcoach_hw::{Camera, Error, ErrorKind};
use jpeg_encoder::{ColorType, SamplingFactor};
use rand::{RngExt, SeedableRng};
use rand_pcg::Pcg64Mcg;

const W: usize = 640;
const H: usize = 480;

/// A deterministic test scene: gradients, a bright box and a checkerboard.
fn scene_y(x: usize, y: usize) -> u8 {
    if (200..300).contains(&x) && (150..250).contains(&y) {
        return 235;
    }
    if x >= 480 && y >= 320 {
        return if ((x / 16) + (y / 16)).is_multiple_of(2) {
            40
        } else {
            200
        };
    }
    (16 + (x * 150 / W) + (y * 60 / H)) as u8
}

fn ycbcr_scene() -> Vec<u8> {
    let mut v = Vec::with_capacity(W * H * 3);
    for y in 0..H {
        for x in 0..W {
            v.extend_from_slice(&[scene_y(x, y), (x % 256) as u8, (y % 256) as u8]);
        }
    }
    v
}

fn luma_scene() -> Vec<u8> {
    (0..W * H).map(|i| scene_y(i % W, i / W)).collect()
}

fn encode_jpeg(quality: u8, sampling: jpeg_encoder::SamplingFactor) -> Vec<u8> {
    let mut out = Vec::new();
    let mut enc = jpeg_encoder::Encoder::new(&mut out, quality);
    enc.set_sampling_factor(sampling);
    enc.encode(
        &ycbcr_scene(),
        W as u16,
        H as u16,
        jpeg_encoder::ColorType::Ycbcr,
    )
    .unwrap();
    out
}

fn mean_abs_diff(a: &[u8], b: &[u8]) -> f64 {
    a.iter()
        .zip(b)
        .map(|(&x, &y)| (x as i32 - y as i32).abs() as f64)
        .sum::<f64>()
        / a.len() as f64
}

fn conv(format: CaptureFormat, stride: u32) -> FrameConverter {
    FrameConverter::new(
        format,
        W as u32,
        H as u32,
        stride,
        64,
        64,
        0,
        "/dev/video-test",
    )
    .unwrap()
}

fn expected_small() -> Vec<u8> {
    let mut small = vec![0u8; 64 * 64];
    assert!(resize_area(&luma_scene(), W, H, &mut small, 64, 64));
    small
}

#[test]
fn yuyv_frame_gives_its_y_plane() {
    let mut yuyv = vec![0u8; W * H * 2];
    for (i, px) in yuyv.chunks_exact_mut(2).enumerate() {
        px[0] = scene_y(i % W, i / W);
        px[1] = if i % 2 == 0 { 90 } else { 170 }; // U, V
    }
    let mut c = conv(CaptureFormat::Yuyv, 0);
    let mut out = vec![0u8; 64 * 64];
    c.convert(&yuyv, &mut out).unwrap();
    assert_eq!(c.luma(), &luma_scene()[..]);
    assert_eq!(out, expected_small());
    assert_eq!(c.out_format().len(), 64 * 64);
    // A short frame is invalid data, not a panic.
    let e = c.convert(&yuyv[..1000], &mut out).unwrap_err();
    assert_eq!(e.kind(), ErrorKind::InvalidData);
    assert!(e.to_string().contains("/dev/video-test"), "{e}");
}

#[test]
fn grey_frame_with_row_padding() {
    let stride = W + 32;
    let mut grey = vec![0xEEu8; stride * H];
    for y in 0..H {
        for x in 0..W {
            grey[y * stride + x] = scene_y(x, y);
        }
    }
    let mut c = conv(CaptureFormat::Grey, stride as u32);
    let mut out = vec![0u8; 64 * 64];
    c.convert(&grey, &mut out).unwrap();
    assert_eq!(c.luma(), &luma_scene()[..]);
    assert_eq!(out, expected_small());
}

#[test]
fn mjpeg_frames_decode_to_luma() {
    for sampling in [
        jpeg_encoder::SamplingFactor::R_4_2_2,
        jpeg_encoder::SamplingFactor::R_4_2_0,
    ] {
        let jpeg = encode_jpeg(95, sampling);
        assert!(has_huffman_tables(&jpeg));
        let mut c = conv(CaptureFormat::Mjpeg, 0);
        let mut out = vec![0u8; 64 * 64];
        c.convert(&jpeg, &mut out).unwrap();
        let full = mean_abs_diff(c.luma(), &luma_scene());
        let small = mean_abs_diff(&out, &expected_small());
        assert!(full < 2.0, "full-res luma error {full}");
        assert!(small < 1.0, "64x64 error {small}");
        // A frame that looks nothing like the scene must not pass.
        assert!(mean_abs_diff(c.luma(), &vec![128u8; W * H]) > 20.0);
    }
}

#[test]
fn mjpeg_without_huffman_tables_uses_the_standard_ones() {
    let jpeg = encode_jpeg(90, jpeg_encoder::SamplingFactor::R_4_2_2);
    let bare = strip_dht(&jpeg);
    assert!(!has_huffman_tables(&bare) && bare.len() < jpeg.len());
    let mut c = conv(CaptureFormat::Mjpeg, 0);
    let (mut a, mut b) = (vec![0u8; 64 * 64], vec![0u8; 64 * 64]);
    c.convert(&jpeg, &mut a).unwrap();
    let with = c.luma().to_vec();
    c.convert(&bare, &mut b).unwrap();
    assert_eq!(c.luma(), &with[..], "same pixels with and without DHT");
    assert_eq!(a, b);
}

#[test]
fn bad_mjpeg_frames_are_invalid_data() {
    let jpeg = encode_jpeg(80, jpeg_encoder::SamplingFactor::R_4_2_2);
    let mut c = conv(CaptureFormat::Mjpeg, 0);
    let mut out = vec![0u8; 64 * 64];
    for bad in [
        &b"not a jpeg at all"[..],
        &jpeg[..200],
        &[0xFF, 0xD8, 0xFF, 0xD9][..],
    ] {
        let e = c.convert(bad, &mut out).unwrap_err();
        assert_eq!(e.kind(), ErrorKind::InvalidData, "{e}");
    }
    // A frame of another size than negotiated.
    let mut small = Vec::new();
    jpeg_encoder::Encoder::new(&mut small, 80)
        .encode(&[100u8; 32 * 16], 32, 16, jpeg_encoder::ColorType::Luma)
        .unwrap();
    let e = c.convert(&small, &mut out).unwrap_err();
    assert_eq!(e.kind(), ErrorKind::InvalidData);
    assert!(e.to_string().contains("32x16"), "{e}");
}

#[test]
fn missing_camera_is_a_clear_error() {
    let cfg = CameraConfig {
        device: "/dev/video-dcoach-none".into(),
        ..CameraConfig::default()
    };
    let e = V4lCamera::open(&cfg).unwrap_err();
    assert_eq!(e.kind(), ErrorKind::Disconnected);
    let msg = e.to_string();
    assert!(
        msg.contains("/dev/video-dcoach-none") && msg.contains("camera.device"),
        "{msg}"
    );
    // Not a V4L2 device at all.
    let cfg = CameraConfig {
        device: "/dev/null".into(),
        ..CameraConfig::default()
    };
    let e = V4lCamera::open(&cfg).unwrap_err();
    assert_eq!(e.kind(), ErrorKind::InvalidInput, "{e}");
    assert!(e.to_string().contains("not a V4L2 video device"), "{e}");
}

/// Whatever this machine has at /dev/video0: a frame, or a clear error.
#[test]
fn this_machines_camera_or_a_clear_error() {
    let cfg = CameraConfig::default();
    match V4lCamera::open(&cfg) {
        Ok(mut cam) => {
            let mut out = vec![0u8; cam.format().len()];
            match cam.capture(&mut out) {
                Ok(s) => println!("/dev/video0: frame {} at {} ns", s.sequence, s.time.0),
                Err(e) => {
                    assert!(e.to_string().contains("/dev/video0"), "{e}");
                    println!("/dev/video0: capture error: {e}");
                }
            }
        }
        Err(e) => {
            let msg = e.to_string();
            println!("{msg}");
            assert!(msg.contains("/dev/video0"), "{msg}");
            if !std::path::Path::new("/dev/video0").exists() {
                assert_eq!(e.kind(), ErrorKind::Disconnected);
            }
        }
    }
}

#[test]
fn io_errors_are_classified() {
    use dcoach_hw::camera::classify;
    use std::io::{Error as E, ErrorKind as K};
    assert_eq!(
        classify(&E::new(K::TimedOut, "VIDIOC_DQBUF")),
        ErrorKind::Timeout
    );
    assert_eq!(classify(&E::from_raw_os_error(19)), ErrorKind::Disconnected); // ENODEV
    assert_eq!(classify(&E::from_raw_os_error(5)), ErrorKind::Disconnected); // EIO
    assert_eq!(classify(&E::from_raw_os_error(16)), ErrorKind::Refused); // EBUSY
}

/// A camera-like `w`×`h` YCbCr scene: the test scene plus deterministic
/// noise in all three channels, so blocks carry many AC coefficients.
fn textured_ycbcr(w: usize, h: usize, seed: u64) -> Vec<u8> {
    let mut rng = Pcg64Mcg::seed_from_u64(seed);
    let mut v = Vec::with_capacity(w * h * 3);
    for y in 0..h {
        for x in 0..w {
            let n: i32 = rng.random_range(-12..=12);
            let l = scene_y(x * W / w, y * H / h) as i32 + n;
            v.extend_from_slice(&[
                l.clamp(0, 255) as u8,
                (110 + (x * 7) % 40) as u8,
                (150 - (y * 3) % 50) as u8,
            ]);
        }
    }
    v
}

/// How one test frame is encoded.
#[derive(Clone, Copy, Debug)]
struct Enc {
    w: usize,
    h: usize,
    quality: u8,
    /// `None` = grayscale (one component).
    sampling: Option<SamplingFactor>,
    restart: u16,
    /// Optimised Huffman tables (jpeg-encoder then writes one scan per component).
    optimized: bool,
}

const BASE: Enc = Enc {
    w: W,
    h: H,
    quality: 85,
    sampling: Some(SamplingFactor::R_4_2_2),
    restart: 0,
    optimized: false,
};

fn encode(e: Enc) -> Vec<u8> {
    let ycc = textured_ycbcr(e.w, e.h, 7);
    let mut out = Vec::new();
    let mut enc = jpeg_encoder::Encoder::new(&mut out, e.quality);
    enc.set_restart_interval(e.restart);
    enc.set_optimized_huffman_tables(e.optimized);
    match e.sampling {
        Some(s) => {
            enc.set_sampling_factor(s);
            enc.encode(&ycc, e.w as u16, e.h as u16, ColorType::Ycbcr)
                .unwrap();
        }
        None => {
            let y: Vec<u8> = ycc.chunks_exact(3).map(|p| p[0]).collect();
            enc.encode(&y, e.w as u16, e.h as u16, ColorType::Luma)
                .unwrap();
        }
    }
    out
}

/// The luma plane and size `zune-jpeg` decodes (it needs an AVI1 mark to use
/// the standard tables, so it only gets frames with DHT).
fn zune_luma(jpeg: &[u8]) -> (Vec<u8>, usize, usize) {
    use zune_jpeg::zune_core::bytestream::ZCursor;
    use zune_jpeg::zune_core::colorspace::ColorSpace;
    use zune_jpeg::zune_core::options::DecoderOptions;
    let opts = DecoderOptions::default().jpeg_set_out_colorspace(ColorSpace::Luma);
    let mut d = zune_jpeg::JpegDecoder::new_with_options(ZCursor::new(jpeg), opts);
    let px = d.decode().unwrap();
    let (w, h) = d.dimensions().unwrap();
    (px, w, h)
}

fn mjpeg_luma(jpeg: &[u8], w: usize, h: usize) -> Result<Vec<u8>, MjpegError> {
    let mut d = MjpegDecoder::new(w as u16, h as u16);
    let mut out = vec![0u8; w * h];
    let (fw, fh) = d.decode_luma(jpeg, &mut out)?;
    assert_eq!((fw as usize, fh as usize), (w, h));
    Ok(out)
}

fn diff_stats(a: &[u8], b: &[u8]) -> (u8, f64) {
    assert_eq!(a.len(), b.len());
    let max = a.iter().zip(b).map(|(&x, &y)| x.abs_diff(y)).max().unwrap();
    (max, mean_abs_diff(a, b))
}

/// True if the JPEG's entropy-coded data holds RSTn markers.
fn has_restart_markers(jpeg: &[u8]) -> bool {
    jpeg.windows(2)
        .any(|p| p[0] == 0xFF && (0xD0..=0xD7).contains(&p[1]))
}

/// Checks one encoding against zune-jpeg (max ≤ 2, mean ≤ 0.2 levels), with
/// and without its DHT segments; returns (max, mean) abs difference.
fn check_against_zune(label: &str, e: Enc) -> (u8, f64) {
    let jpeg = encode(e);
    let (zune, zw, zh) = zune_luma(&jpeg);
    assert_eq!((zw, zh), (e.w, e.h));
    let ours = mjpeg_luma(&jpeg, e.w, e.h).unwrap_or_else(|err| panic!("{label}: {err}"));
    let (max, mean) = diff_stats(&ours, &zune);
    println!(
        "{label:<34} {:>4}x{:<4} {:>7} bytes: max |ours - zune| = {max}, mean = {mean:.4}",
        e.w,
        e.h,
        jpeg.len()
    );
    assert!(max <= 2 && mean <= 0.2, "{label}: max {max}, mean {mean}");
    // Both decode the picture, not noise: close to the scene's luma.
    let scene: Vec<u8> = textured_ycbcr(e.w, e.h, 7)
        .chunks_exact(3)
        .map(|p| p[0])
        .collect();
    let err = mean_abs_diff(&ours, &scene);
    assert!(err < 8.0, "{label}: mean error to the scene {err}");
    // Without DHT (as UVC cameras send it) the Annex K tables give the same
    // pixels (jpeg-encoder's unoptimised tables are Annex K).
    if !e.optimized {
        let bare = strip_dht(&jpeg);
        assert!(!has_huffman_tables(&bare));
        let no_dht = mjpeg_luma(&bare, e.w, e.h).unwrap_or_else(|err| panic!("{label}: {err}"));
        assert!(no_dht == ours, "{label}: pixels differ without DHT");
    }
    (max, mean)
}

#[test]
fn mjpeg_decoder_matches_zune_in_every_sampling_mode() {
    let modes = [
        ("4:2:2 (H=2,V=1)", Some(SamplingFactor::R_4_2_2)),
        ("4:2:0 (H=2,V=2)", Some(SamplingFactor::R_4_2_0)),
        ("4:4:4", Some(SamplingFactor::R_4_4_4)),
        ("4:4:0 (H=1,V=2)", Some(SamplingFactor::R_4_4_0)),
        (
            "4:1:1 (H=4,V=1, one scan each)",
            Some(SamplingFactor::R_4_1_1),
        ),
        ("grayscale", None),
    ];
    for (label, sampling) in modes {
        for (w, h) in [(W, H), (100, 75)] {
            check_against_zune(
                label,
                Enc {
                    w,
                    h,
                    sampling,
                    ..BASE
                },
            );
        }
    }
    // Low and high quality (many zero / many non-zero coefficients).
    for quality in [30, 98] {
        check_against_zune(&format!("4:2:2 q{quality}"), Enc { quality, ..BASE });
    }
}

#[test]
fn mjpeg_decoder_handles_restart_intervals() {
    for (label, sampling, restart) in [
        ("4:2:2 restart every MCU", Some(SamplingFactor::R_4_2_2), 1),
        (
            "4:2:2 restart every 7 MCUs",
            Some(SamplingFactor::R_4_2_2),
            7,
        ),
        (
            "4:2:0 restart every 40 MCUs",
            Some(SamplingFactor::R_4_2_0),
            40,
        ),
        ("grayscale restart every 13", None, 13),
    ] {
        let e = Enc {
            sampling,
            restart,
            ..BASE
        };
        assert!(has_restart_markers(&encode(e)), "{label}: no RST markers");
        check_against_zune(label, e);
        check_against_zune(label, Enc { w: 100, h: 75, ..e });
    }
}

#[test]
fn mjpeg_decoder_reads_custom_tables_and_separate_scans() {
    // Optimised tables: the frame's own DHT, not Annex K, and one scan per
    // component (luma first).
    for (label, sampling, scans) in [
        (
            "4:2:2 optimised tables, 3 scans",
            Some(SamplingFactor::R_4_2_2),
            3,
        ),
        ("grayscale optimised tables", None, 1),
    ] {
        let e = Enc {
            sampling,
            optimized: true,
            ..BASE
        };
        let jpeg = encode(e);
        let n = jpeg.windows(2).filter(|p| p == &[0xFF, 0xDA]).count();
        assert_eq!(n, scans, "{label}");
        check_against_zune(label, e);
    }
    // 4:2:0 in separate scans: the same quantised coefficients as the
    // interleaved frame, so the same luma bit for bit. (zune-jpeg 0.5 reads
    // a non-interleaved V=2 luma scan in MCU order and gets another
    // picture; it is not the reference here.)
    let e = Enc {
        sampling: Some(SamplingFactor::R_4_2_0),
        ..BASE
    };
    let interleaved = mjpeg_luma(&encode(e), W, H).unwrap();
    let separate = encode(Enc {
        optimized: true,
        ..e
    });
    assert_eq!(
        separate.windows(2).filter(|p| p == &[0xFF, 0xDA]).count(),
        3
    );
    assert!(mjpeg_luma(&separate, W, H).unwrap() == interleaved);
    let (zune, _, _) = zune_luma(&separate);
    println!(
        "4:2:0 in 3 scans: ours = interleaved decode; zune-jpeg differs by {:.1} levels on average",
        mean_abs_diff(&zune, &interleaved)
    );
}

/// Inserts `seg` right after SOI.
fn insert_after_soi(jpeg: &[u8], seg: &[u8]) -> Vec<u8> {
    [&jpeg[..2], seg, &jpeg[2..]].concat()
}

#[test]
fn mjpeg_decoder_skips_app_com_and_fill_bytes() {
    let jpeg = encode(BASE);
    let want = mjpeg_luma(&jpeg, W, H).unwrap();
    // COM and APP1..APP15 segments, and fill bytes before every header marker.
    let mut j = insert_after_soi(&jpeg, b"\xFF\xFE\x00\x07hello");
    j = insert_after_soi(&j, b"\xFF\xE1\x00\x06Exif");
    j = insert_after_soi(&j, b"\xFF\xEF\x00\x02");
    let sos = j.windows(2).position(|p| p == [0xFF, 0xDA]).unwrap();
    let j = [&j[..sos], &[0xFF, 0xFF, 0xFF][..], &j[sos..]].concat();
    assert_eq!(mjpeg_luma(&j, W, H).unwrap(), want);
    // 16-bit quantisation tables (SOF1 extended sequential).
    let j16 = to_16bit_dqt(&jpeg);
    assert!(j16.len() > jpeg.len());
    assert_eq!(mjpeg_luma(&j16, W, H).unwrap(), want);
}

/// Rewrites every DQT as 16-bit tables and SOF0 as SOF1 (same values).
fn to_16bit_dqt(jpeg: &[u8]) -> Vec<u8> {
    let mut out = jpeg[..2].to_vec();
    let mut i = 2;
    while jpeg[i + 1] != 0xDA {
        let len = u16::from_be_bytes([jpeg[i + 2], jpeg[i + 3]]) as usize;
        let seg = &jpeg[i + 4..i + 2 + len];
        match jpeg[i + 1] {
            0xDB => {
                let mut body = Vec::new();
                for t in seg.chunks(65) {
                    assert_eq!(t[0] >> 4, 0);
                    body.push(0x10 | t[0]);
                    for &q in &t[1..] {
                        body.extend_from_slice(&(q as u16).to_be_bytes());
                    }
                }
                out.extend_from_slice(&[0xFF, 0xDB]);
                out.extend_from_slice(&(body.len() as u16 + 2).to_be_bytes());
                out.extend_from_slice(&body);
            }
            0xC0 => {
                out.extend_from_slice(&[0xFF, 0xC1]);
                out.extend_from_slice(&jpeg[i + 2..i + 2 + len]);
            }
            _ => out.extend_from_slice(&jpeg[i..i + 2 + len]),
        }
        i += 2 + len;
    }
    out.extend_from_slice(&jpeg[i..]);
    out
}

#[test]
fn mjpeg_decoder_refuses_what_it_does_not_decode() {
    let ycc = textured_ycbcr(64, 48, 1);
    let mut prog = Vec::new();
    let mut enc = jpeg_encoder::Encoder::new(&mut prog, 80);
    enc.set_progressive(true);
    enc.encode(&ycc, 64, 48, ColorType::Ycbcr).unwrap();
    assert_eq!(
        mjpeg_luma(&prog, 64, 48),
        Err(MjpegError::Unsupported(Unsupported::Progressive))
    );
    let cmyk: Vec<u8> = ycc
        .chunks_exact(3)
        .flat_map(|p| [p[0], p[1], p[2], 0])
        .collect();
    let mut four = Vec::new();
    jpeg_encoder::Encoder::new(&mut four, 80)
        .encode(&cmyk, 64, 48, ColorType::Cmyk)
        .unwrap();
    assert_eq!(
        mjpeg_luma(&four, 64, 48),
        Err(MjpegError::Unsupported(Unsupported::Components(4)))
    );
    // A frame larger than the decoder was sized for, and a short output.
    let jpeg = encode(Enc {
        w: 100,
        h: 75,
        ..BASE
    });
    let mut d = MjpegDecoder::new(99, 75);
    let mut out = vec![0u8; 100 * 75];
    assert_eq!(
        d.decode_luma(&jpeg, &mut out),
        Err(MjpegError::TooLarge {
            width: 100,
            height: 75
        })
    );
    let mut d = MjpegDecoder::new(100, 75);
    assert_eq!(
        d.decode_luma(&jpeg, &mut out[..7499]),
        Err(MjpegError::OutputTooSmall(7500))
    );
    assert_eq!(d.decode_luma(&jpeg, &mut out), Ok((100, 75)));
}

#[test]
fn unsupported_jpegs_fall_back_to_zune_and_are_counted() {
    let ycc = textured_ycbcr(W, H, 3);
    let mut prog = Vec::new();
    let mut enc = jpeg_encoder::Encoder::new(&mut prog, 90);
    enc.set_progressive(true);
    enc.encode(&ycc, W as u16, H as u16, ColorType::Ycbcr)
        .unwrap();
    let mut c = conv(CaptureFormat::Mjpeg, 0);
    let mut out = vec![0u8; 64 * 64];
    c.convert(&encode(BASE), &mut out).unwrap();
    assert_eq!(c.jpeg_fallbacks(), 0);
    c.convert(&prog, &mut out).unwrap();
    assert_eq!(c.jpeg_fallbacks(), 1);
    let scene: Vec<u8> = ycc.chunks_exact(3).map(|p| p[0]).collect();
    let err = mean_abs_diff(c.luma(), &scene);
    assert!(err < 8.0, "progressive frame via zune: mean error {err}");
    // Corrupt data is not "unsupported": no fallback, invalid data.
    let jpeg = encode(BASE);
    let e = c.convert(&jpeg[..jpeg.len() / 2], &mut out).unwrap_err();
    assert_eq!(e.kind(), ErrorKind::InvalidData);
    assert!(e.to_string().contains("truncated"), "{e}");
    assert_eq!(c.jpeg_fallbacks(), 1);
}

#[test]
fn mjpeg_larger_than_negotiated_is_invalid_data() {
    let mut c = FrameConverter::new(CaptureFormat::Mjpeg, 100, 70, 0, 10, 10, 0, "t").unwrap();
    let mut out = vec![0u8; 100];
    let e = c
        .convert(
            &encode(Enc {
                w: 100,
                h: 75,
                ..BASE
            }),
            &mut out,
        )
        .unwrap_err();
    assert_eq!(e.kind(), ErrorKind::InvalidData);
    assert!(e.to_string().contains("100x75, expected 100x70"), "{e}");
}

/// Truncated frames, random bytes and bit-flipped frames: the decoder
/// returns Ok or Err and never panics (this test runs unoptimised, so
/// arithmetic overflow would panic too). Cutting the entropy-coded data is
/// always an error.
#[test]
fn mjpeg_decoder_survives_garbage() {
    let mut rng = Pcg64Mcg::seed_from_u64(2024);
    let mut d = MjpegDecoder::new(64, 48);
    let mut out = vec![0u8; 64 * 48];
    let bases: Vec<Vec<u8>> = [
        Enc {
            w: 64,
            h: 48,
            ..BASE
        },
        Enc {
            w: 61,
            h: 45,
            sampling: Some(SamplingFactor::R_4_2_0),
            restart: 3,
            ..BASE
        },
        Enc {
            w: 64,
            h: 48,
            sampling: None,
            ..BASE
        },
        Enc {
            w: 64,
            h: 48,
            optimized: true,
            ..BASE
        },
    ]
    .into_iter()
    .flat_map(|e| {
        let j = encode(e);
        // Without DHT too, where the Annex K tables apply.
        let bare = (!e.optimized).then(|| strip_dht(&j));
        [Some(j), bare]
    })
    .flatten()
    .collect();
    let (mut ok, mut err) = (0u32, 0u32);
    let mut tally = |r: Result<(u16, u16), MjpegError>| match r {
        Ok(_) => ok += 1,
        Err(_) => err += 1,
    };
    for base in &bases {
        assert!(d.decode_luma(base, &mut out).is_ok());
        let sos = base.windows(2).position(|p| p == [0xFF, 0xDA]).unwrap();
        // The luma scan's end: the first marker after it other than RSTn.
        let end = (sos + 2..base.len() - 1)
            .find(|&i| base[i] == 0xFF && !matches!(base[i + 1], 0x00 | 0xD0..=0xD7))
            .unwrap();
        // Every truncation: header cuts and cuts into the luma scan are
        // errors; the data after it (other scans, EOI) is not needed.
        for n in 0..base.len() {
            let r = d.decode_luma(&base[..n], &mut out);
            if n < end {
                assert!(r.is_err(), "cut at {n} of {} decoded", base.len());
            } else {
                assert!(r.is_ok(), "cut at {n} of {}: {r:?}", base.len());
            }
            if n > sos + 20 && n < end {
                assert_eq!(r, Err(MjpegError::Truncated), "cut at {n}");
            }
        }
        // Bit flips anywhere (1..4 bits), and random bytes over a stretch.
        for _ in 0..400 {
            let mut j = base.clone();
            for _ in 0..rng.random_range(1..=4) {
                let i = rng.random_range(0..j.len());
                j[i] ^= 1 << rng.random_range(0..8);
            }
            tally(d.decode_luma(&j, &mut out));
            let mut j = base.clone();
            let a = rng.random_range(0..j.len());
            let b = (a + rng.random_range(1..64)).min(j.len());
            for x in &mut j[a..b] {
                *x = rng.random();
            }
            tally(d.decode_luma(&j, &mut out));
        }
    }
    // Pure noise, with and without a SOI in front.
    for _ in 0..500 {
        let n = rng.random_range(0..600);
        let mut j: Vec<u8> = (0..n).map(|_| rng.random()).collect();
        tally(d.decode_luma(&j, &mut out));
        j.splice(0..0, [0xFF, 0xD8, 0xFF]);
        tally(d.decode_luma(&j, &mut out));
    }
    println!("garbage frames: {ok} decoded, {err} refused");
    assert!(err > 1000 && ok > 100, "ok {ok}, err {err}");
    // The decoder is still sound afterwards.
    let want = mjpeg_luma(&bases[0], 64, 48).unwrap();
    assert_eq!(d.decode_luma(&bases[0], &mut out), Ok((64, 48)));
    assert_eq!(out, want);
}
