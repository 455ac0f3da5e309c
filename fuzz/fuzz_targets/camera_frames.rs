//! Camera frames as the V4L2 driver hands them over (MJPEG, YUYV, GREY) into
//! the agent's gray frame. The first 5 input bytes choose the format and size.
#![no_main]
use dcoach_hw::camera::{CaptureFormat, FrameConverter};
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    if data.len() < 5 {
        return;
    }
    let format = match data[0] % 3 {
        0 => CaptureFormat::Mjpeg,
        1 => CaptureFormat::Yuyv,
        _ => CaptureFormat::Grey,
    };
    let w = 64 + u32::from(data[1] % 8) * 32;
    let h = 64 + u32::from(data[2] % 8) * 32;
    let stride = if data[3] & 1 == 1 {
        0
    } else {
        w * if format == CaptureFormat::Yuyv { 2 } else { 1 } + u32::from(data[4] % 16)
    };
    let Ok(mut c) = FrameConverter::new(format, w, h, stride, 64, 64, 1 << 20, "fuzz") else {
        return;
    };
    let mut out = [0u8; 64 * 64];
    let _ = c.convert(&data[5..], &mut out);
});
