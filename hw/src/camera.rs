//! V4L2 camera (feature `camera-v4l`): MJPEG, YUYV or GREY capture into the
//! agent's grayscale frame.
//!
//! [`V4lCamera::open`] negotiates device, size, rate and pixel format from
//! [`CameraConfig`] and maps `buffers` driver buffers once. Each
//! [`Camera::capture`] waits (bounded by `timeout`) for the newest buffer,
//! converts it to full-resolution luma with [`FrameConverter`] — MJPEG by
//! [`MjpegDecoder`] (baseline JPEG, luma only, standard Huffman tables when
//! the frame has none), YUYV/GREY by taking the Y plane — and area-averages
//! it to `out_width`×`out_height` 8-bit gray. A late frame is
//! [`ErrorKind::Timeout`], a vanished device [`ErrorKind::Disconnected`], an
//! undecodable frame [`ErrorKind::InvalidData`].
//!
//! Buffers: the mmap ring, the full-resolution luma plane and the MJPEG
//! decoder's tables are allocated at open; converting a frame allocates
//! nothing, and neither does dropping a corrupt one (a frame of the wrong
//! size does: its error carries the formatted sizes). The exception is a
//! JPEG the fixed decoder reports as [`MjpegError::Unsupported`]
//! (progressive, arithmetic-coded, 12-bit, CMYK/RGB; cameras send baseline
//! MJPEG): it falls back to `zune-jpeg`, which allocates its working memory
//! per frame, and is counted in [`CameraStats::jpeg_fallbacks`].

use crate::device::DeviceError;
use crate::frame::{grey_to_luma, resize_area, yuyv_to_luma};
use crate::mjpeg::{MjpegDecoder, MjpegError};
use crate::{Camera, ErrorKind, ErrorType, FrameFormat, Instant, PixelFormat, Stamp};
use std::sync::Arc;
use v4l::io::traits::CaptureStream;
use v4l::video::Capture;

pub use crate::settings::{CameraConfig, CaptureFormat};

const HINT: &str = "connect the camera or set camera.device in robot.toml (`ls /dev/video*`)";

/// Converts captured frames into the agent's grayscale frame, with every
/// buffer allocated at construction.
#[derive(Debug)]
pub struct FrameConverter {
    format: CaptureFormat,
    width: usize,
    height: usize,
    stride: usize,
    out_width: usize,
    out_height: usize,
    luma: Vec<u8>,
    mjpeg: Option<Box<MjpegDecoder>>,
    jpeg_fallbacks: u64,
    device: Arc<str>,
}

/// `FF E0 len=7 "AVI1\0"`: the APP0 segment that marks a JPEG as MJPEG, so
/// `zune-jpeg` uses the standard Huffman tables that MJPEG frames omit.
const AVI1_APP0: [u8; 9] = [0xFF, 0xE0, 0x00, 0x07, b'A', b'V', b'I', b'1', 0x00];

impl FrameConverter {
    /// A converter for `format` frames of `width`×`height` with rows of
    /// `stride` bytes (0 = packed), producing `out_width`×`out_height` gray.
    /// `_max_jpeg` (the driver's buffer size in bytes) is unused: the MJPEG
    /// decoder reads the frame in place. `device` names the source in errors.
    #[allow(clippy::too_many_arguments)]
    pub fn new(
        format: CaptureFormat,
        width: u32,
        height: u32,
        stride: u32,
        out_width: u16,
        out_height: u16,
        _max_jpeg: usize,
        device: &str,
    ) -> Result<Self, DeviceError> {
        let device: Arc<str> = Arc::from(device);
        let (w, h) = (width as usize, height as usize);
        let (ow, oh) = (out_width as usize, out_height as usize);
        if w == 0 || h == 0 || ow == 0 || oh == 0 || ow > w || oh > h || w > 65535 || h > 65535 {
            return Err(DeviceError::new(
                ErrorKind::InvalidInput,
                &device,
                "output frame must be non-empty and no larger than the capture",
                "set camera.out_width/out_height in robot.toml",
            )
            .detail(format!("capture {w}x{h}, output {ow}x{oh}")));
        }
        let packed = match format {
            CaptureFormat::Yuyv => 2 * w,
            _ => w,
        };
        let stride = if stride == 0 { packed } else { stride as usize };
        let mjpeg = (format == CaptureFormat::Mjpeg)
            .then(|| Box::new(MjpegDecoder::new(w as u16, h as u16)));
        Ok(FrameConverter {
            format,
            width: w,
            height: h,
            stride,
            out_width: ow,
            out_height: oh,
            luma: vec![0; w * h],
            mjpeg,
            jpeg_fallbacks: 0,
            device,
        })
    }

    /// The frame [`convert`](Self::convert) writes.
    pub fn out_format(&self) -> FrameFormat {
        FrameFormat {
            width: self.out_width as u16,
            height: self.out_height as u16,
            pixel: PixelFormat::Gray8,
        }
    }

    /// The full-resolution luma plane of the last converted frame.
    pub fn luma(&self) -> &[u8] {
        &self.luma
    }

    /// MJPEG frames decoded by the allocating `zune-jpeg` fallback so far
    /// (those [`MjpegDecoder`] reports as [`MjpegError::Unsupported`]).
    pub fn jpeg_fallbacks(&self) -> u64 {
        self.jpeg_fallbacks
    }

    fn invalid(&self, what: &'static str) -> DeviceError {
        DeviceError::new(
            ErrorKind::InvalidData,
            &self.device,
            what,
            "the frame was dropped; check the camera and camera.format",
        )
    }

    /// Converts one captured frame (`data` = the bytes the driver filled)
    /// into `out[..out_format().len()]`.
    pub fn convert(&mut self, data: &[u8], out: &mut [u8]) -> Result<(), DeviceError> {
        self.to_luma(data)?;
        if out.len() < self.out_width * self.out_height {
            return Err(DeviceError::new(
                ErrorKind::InvalidInput,
                &self.device,
                "output buffer too small for the frame",
                "",
            ));
        }
        resize_area(
            &self.luma,
            self.width,
            self.height,
            out,
            self.out_width,
            self.out_height,
        );
        Ok(())
    }

    /// Converts one captured frame into the full-resolution luma plane only.
    pub fn to_luma(&mut self, data: &[u8]) -> Result<(), DeviceError> {
        let (w, h, s) = (self.width, self.height, self.stride);
        match self.format {
            CaptureFormat::Yuyv => {
                if !yuyv_to_luma(data, w, h, s, &mut self.luma) {
                    return Err(self.invalid("YUYV frame shorter than its format"));
                }
            }
            CaptureFormat::Grey => {
                if !grey_to_luma(data, w, h, s, &mut self.luma) {
                    return Err(self.invalid("GREY frame shorter than its format"));
                }
            }
            CaptureFormat::Mjpeg => self.decode_jpeg(data)?,
        }
        Ok(())
    }

    fn decode_jpeg(&mut self, data: &[u8]) -> Result<(), DeviceError> {
        let Some(dec) = self.mjpeg.as_mut() else {
            return Err(self.invalid("converter was not built for MJPEG"));
        };
        let (fw, fh) = match dec.decode_luma(data, &mut self.luma) {
            Ok((fw, fh)) => (fw as usize, fh as usize),
            Err(MjpegError::Unsupported(_)) => {
                self.jpeg_fallbacks += 1;
                return self.decode_jpeg_zune(data);
            }
            Err(MjpegError::TooLarge { width, height }) => (width as usize, height as usize),
            Err(e) => return Err(self.invalid(e.what())),
        };
        self.check_size(fw, fh)
    }

    fn check_size(&self, fw: usize, fh: usize) -> Result<(), DeviceError> {
        if (fw, fh) != (self.width, self.height) {
            return Err(self
                .invalid("MJPEG frame size differs from the negotiated format")
                .detail(format!(
                    "{fw}x{fh}, expected {}x{}",
                    self.width, self.height
                )));
        }
        Ok(())
    }

    /// The fallback for JPEGs [`MjpegDecoder`] does not handle: `zune-jpeg`,
    /// which allocates its working memory (and here a copy of the frame if it
    /// lacks Huffman tables) on every call.
    fn decode_jpeg_zune(&mut self, data: &[u8]) -> Result<(), DeviceError> {
        use zune_jpeg::zune_core::bytestream::ZCursor;
        use zune_jpeg::zune_core::colorspace::ColorSpace;
        use zune_jpeg::zune_core::options::DecoderOptions;
        let marked: Vec<u8>;
        let src: &[u8] = if has_huffman_tables(data) {
            data
        } else {
            // MJPEG without DHT: mark it as MJPEG so the standard tables apply.
            marked = [&data[..2], &AVI1_APP0[..], &data[2..]].concat();
            &marked
        };
        let opts = DecoderOptions::default()
            .jpeg_set_out_colorspace(ColorSpace::Luma)
            .set_max_width(self.width)
            .set_max_height(self.height);
        let mut dec = zune_jpeg::JpegDecoder::new_with_options(ZCursor::new(src), opts);
        let bad = |e: zune_jpeg::errors::DecodeErrors, dev: &Arc<str>| {
            DeviceError::new(
                ErrorKind::InvalidData,
                dev,
                "MJPEG frame could not be decoded",
                "the frame was dropped",
            )
            .detail(format!("{e:?}"))
        };
        dec.decode_headers().map_err(|e| bad(e, &self.device))?;
        let (fw, fh) = dec.dimensions().unwrap_or((0, 0));
        self.check_size(fw, fh)?;
        dec.decode_into(&mut self.luma)
            .map_err(|e| bad(e, &self.device))
    }
}

/// True if the JPEG's header segments (before the first scan) include a DHT.
pub fn has_huffman_tables(jpeg: &[u8]) -> bool {
    let mut i = 2;
    while i + 4 <= jpeg.len() {
        if jpeg[i] != 0xFF {
            return false;
        }
        let m = jpeg[i + 1];
        match m {
            0xFF => i += 1, // fill byte
            0xC4 => return true,
            0xDA | 0xD9 => return false, // SOS / EOI
            0x01 | 0xD0..=0xD7 => i += 2,
            _ => i += 2 + u16::from_be_bytes([jpeg[i + 2], jpeg[i + 3]]) as usize,
        }
    }
    false
}

/// Counters of the camera.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct CameraStats {
    /// Frames delivered.
    pub frames: u64,
    /// Capture timeouts.
    pub timeouts: u64,
    /// Frames dropped as undecodable.
    pub bad_frames: u64,
    /// Frames the driver skipped (gaps in its sequence numbers).
    pub skipped: u64,
    /// MJPEG frames [`MjpegDecoder`] could not decode (progressive,
    /// arithmetic, 12-bit, CMYK/RGB) that `zune-jpeg` decoded instead; each
    /// of those allocates, so a non-zero count breaks the no-allocation rule.
    pub jpeg_fallbacks: u64,
}

/// A V4L2 camera; implements [`Camera`].
pub struct V4lCamera {
    // Field order = drop order: the stream (unmaps, stops) before the device.
    stream: v4l::io::mmap::Stream<'static>,
    _dev: v4l::Device,
    path: Arc<str>,
    conv: FrameConverter,
    last_seq: Option<u32>,
    stats: CameraStats,
    negotiated: (u32, u32, CaptureFormat),
}

impl std::fmt::Debug for V4lCamera {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("V4lCamera")
            .field("device", &self.path)
            .field("negotiated", &self.negotiated)
            .field("stats", &self.stats)
            .finish()
    }
}

/// Classifies a V4L2 I/O error: poll timeout → Timeout; ENODEV/EIO/ENXIO/
/// ENOENT → Disconnected; EBUSY/EACCES/EPERM → Refused.
pub fn classify(e: &std::io::Error) -> ErrorKind {
    if e.kind() == std::io::ErrorKind::TimedOut {
        return ErrorKind::Timeout;
    }
    crate::device::io_kind(e)
}

impl V4lCamera {
    /// Opens and configures the camera, and maps its buffers.
    pub fn open(cfg: &CameraConfig) -> Result<Self, DeviceError> {
        let path: Arc<str> = Arc::from(cfg.device.as_str());
        let fail = |kind: ErrorKind, what: &'static str, e: &std::io::Error| {
            let k = match classify(e) {
                ErrorKind::Other => kind,
                k => k,
            };
            DeviceError::new(k, &path, what, HINT).io(e)
        };
        let dev = v4l::Device::with_path(&cfg.device)
            .map_err(|e| fail(ErrorKind::Disconnected, "cannot open the camera", &e))?;
        let caps = dev
            .query_caps()
            .map_err(|e| fail(ErrorKind::InvalidInput, "not a V4L2 video device", &e))?;
        if !caps
            .capabilities
            .contains(v4l::capability::Flags::VIDEO_CAPTURE)
        {
            return Err(DeviceError::new(
                ErrorKind::InvalidInput,
                &path,
                "the device cannot capture video",
                HINT,
            )
            .detail(format!("driver {}, card {}", caps.driver, caps.card)));
        }
        let want = v4l::FourCC::new(&cfg.format.fourcc());
        let mut fmt = dev
            .format()
            .map_err(|e| fail(ErrorKind::Other, "cannot read the capture format", &e))?;
        fmt.width = cfg.width;
        fmt.height = cfg.height;
        fmt.fourcc = want;
        let got = dev.set_format(&fmt).map_err(|e| {
            fail(
                ErrorKind::Refused,
                "the camera refused the capture format",
                &e,
            )
        })?;
        if got.fourcc != want || got.width != cfg.width || got.height != cfg.height {
            let offered = dev
                .enum_formats()
                .map(|v| {
                    v.iter()
                        .map(|d| d.fourcc.to_string())
                        .collect::<Vec<_>>()
                        .join(", ")
                })
                .unwrap_or_default();
            return Err(DeviceError::new(
                ErrorKind::Refused,
                &path,
                "the camera does not offer the configured size/format",
                "set camera.format/width/height in robot.toml to one the camera offers (`v4l2-ctl --list-formats-ext`)",
            )
            .detail(format!(
                "asked {}x{} {}, got {}x{} {}; it offers [{offered}]",
                cfg.width, cfg.height, want, got.width, got.height, got.fourcc
            )));
        }
        // The rate is a request; drivers round it, and some cannot set it.
        let _ = dev.set_params(&v4l::video::capture::Parameters::with_fps(cfg.fps));
        let mut stream =
            v4l::io::mmap::Stream::with_buffers(&dev, v4l::buffer::Type::VideoCapture, cfg.buffers)
                .map_err(|e| fail(ErrorKind::Other, "cannot map the camera's buffers", &e))?;
        stream.set_timeout(cfg.timeout);
        let conv = FrameConverter::new(
            cfg.format,
            got.width,
            got.height,
            got.stride,
            cfg.out_width,
            cfg.out_height,
            got.size as usize,
            &cfg.device,
        )?;
        Ok(V4lCamera {
            stream,
            _dev: dev,
            path,
            conv,
            last_seq: None,
            stats: CameraStats::default(),
            negotiated: (got.width, got.height, cfg.format),
        })
    }

    /// Counters.
    pub fn stats(&self) -> CameraStats {
        CameraStats {
            jpeg_fallbacks: self.conv.jpeg_fallbacks(),
            ..self.stats
        }
    }
    /// The negotiated capture width, height (pixels) and format.
    pub fn negotiated(&self) -> (u32, u32, CaptureFormat) {
        self.negotiated
    }
    /// The full-resolution luma plane of the last frame.
    pub fn luma(&self) -> &[u8] {
        self.conv.luma()
    }
}

impl ErrorType for V4lCamera {
    type Error = DeviceError;
}

impl Camera for V4lCamera {
    fn format(&self) -> FrameFormat {
        self.conv.out_format()
    }

    fn capture(&mut self, out: &mut [u8]) -> Result<Stamp, DeviceError> {
        let (buf, meta) = match CaptureStream::next(&mut self.stream) {
            Ok(x) => x,
            Err(e) => {
                let kind = classify(&e);
                let what = match kind {
                    ErrorKind::Timeout => {
                        self.stats.timeouts += 1;
                        "no frame within camera.timeout_ms"
                    }
                    ErrorKind::Disconnected => "the camera vanished",
                    _ => "capture failed",
                };
                let err = DeviceError::new(kind, &self.path, what, HINT);
                // A timeout carries no OS error; skip formatting it (no allocation).
                return Err(if kind == ErrorKind::Timeout {
                    err
                } else {
                    err.io(&e)
                });
            }
        };
        let used = if meta.bytesused == 0 {
            buf.len()
        } else {
            (meta.bytesused as usize).min(buf.len())
        };
        if let Err(e) = self.conv.convert(&buf[..used], out) {
            self.stats.bad_frames += 1;
            return Err(e);
        }
        if let Some(prev) = self.last_seq {
            self.stats.skipped += meta.sequence.wrapping_sub(prev).saturating_sub(1) as u64;
        }
        self.last_seq = Some(meta.sequence);
        self.stats.frames += 1;
        let ns = meta.timestamp.sec as u64 * 1_000_000_000 + meta.timestamp.usec as u64 * 1_000;
        Ok(Stamp {
            time: Instant(ns),
            sequence: meta.sequence,
        })
    }
}
