//! The camera's decoding paths on frames the test encodes itself, and the
//! device path on whatever this machine has.
#![cfg(feature = "camera-v4l")]

use dcoach_hw::camera::{
    has_huffman_tables, CameraConfig, CaptureFormat, FrameConverter, V4lCamera,
};
use dcoach_hw::frame::resize_area;
use dcoach_hw::{Camera, Error, ErrorKind};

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

/// Removes every DHT segment, as UVC cameras send MJPEG.
fn strip_dht(jpeg: &[u8]) -> Vec<u8> {
    let mut out = jpeg[..2].to_vec();
    let mut i = 2;
    while jpeg[i + 1] != 0xDA {
        let len = u16::from_be_bytes([jpeg[i + 2], jpeg[i + 3]]) as usize;
        if jpeg[i + 1] != 0xC4 {
            out.extend_from_slice(&jpeg[i..i + 2 + len]);
        }
        i += 2 + len;
    }
    out.extend_from_slice(&jpeg[i..]);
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
