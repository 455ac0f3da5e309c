//! A baseline JPEG decoder that writes the luma (Y) plane only, into a
//! caller's buffer, with every table and buffer inside [`MjpegDecoder`]
//! (`no_std`, no allocation at all: the struct is fixed arrays, ~12 KiB).
//!
//! Handles what UVC webcams and the Raspberry Pi camera send as MJPEG:
//! SOF0 (baseline) and SOF1 (extended sequential, 8-bit, Huffman) frames,
//! grayscale or YCbCr with any sampling factors 1..4 where luma has the
//! largest (4:4:4, 4:2:2, 4:2:0, 4:4:0, 4:1:1, ...), interleaved or one scan
//! per component, restart intervals (DRI + RSTn), byte stuffing, fill bytes,
//! 8- and 16-bit quantisation tables; APPn/COM segments are skipped. Frames
//! without DHT (MJPEG) use the standard tables of ITU-T T.81 Annex K.3.
//! Chroma blocks are Huffman-decoded (to advance the bitstream) but not
//! dequantised or transformed. The IDCT is the AAN float algorithm in `f32`
//! (no fused multiply-add, fixed operation order: the same bytes on every
//! architecture).
//!
//! Everything else (progressive, arithmetic coding, lossless, hierarchical,
//! 12-bit samples, CMYK/RGB, subsampled luma, heights defined by DNL) is
//! [`MjpegError::Unsupported`], so a caller can hand those frames to a full
//! decoder. Garbage input is an [`MjpegError`], never a panic.

use core::fmt;

/// Bits looked up in one step by the Huffman fast table.
const FAST_BITS: u32 = 9;

/// Zig-zag order → natural (row-major) index of an 8×8 block (T.81 Figure A.6).
const ZIGZAG: [u8; 64] = zigzag();

/// Zig-zag order → transposed index (`u * 8 + v` for natural `v * 8 + u`),
/// the layout [`idct_put`] takes.
const ZIGZAG_T: [u8; 64] = {
    let mut t = [0u8; 64];
    let mut k = 0;
    while k < 64 {
        let z = ZIGZAG[k];
        t[k] = (z % 8) * 8 + z / 8;
        k += 1;
    }
    t
};

const fn zigzag() -> [u8; 64] {
    let mut t = [0u8; 64];
    let (mut x, mut y, mut k) = (0i32, 0i32, 0usize);
    while k < 64 {
        t[k] = (y * 8 + x) as u8;
        if (x + y) % 2 == 0 {
            // Moving up and to the right.
            if x == 7 {
                y += 1;
            } else if y == 0 {
                x += 1;
            } else {
                x += 1;
                y -= 1;
            }
        } else if y == 7 {
            x += 1;
        } else if x == 0 {
            y += 1;
        } else {
            x -= 1;
            y += 1;
        }
        k += 1;
    }
    t
}

/// AAN scale factors: 1 for k = 0, cos(kπ/16)·√2 otherwise.
const AAN: [f32; 8] = [
    1.0,
    1.387_039_8,
    1.306_563,
    1.175_875_6,
    1.0,
    0.785_694_96,
    0.541_196_1,
    0.275_899_38,
];

// ITU-T T.81 Annex K.3 (Tables K.3–K.6): the typical Huffman tables that
// MJPEG frames omit. `*_BITS[i]` = number of codes of length i + 1.
const DC_LUMA_BITS: [u8; 16] = [0, 1, 5, 1, 1, 1, 1, 1, 1, 0, 0, 0, 0, 0, 0, 0];
const DC_CHROMA_BITS: [u8; 16] = [0, 3, 1, 1, 1, 1, 1, 1, 1, 1, 1, 0, 0, 0, 0, 0];
const DC_VALS: [u8; 12] = [0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11];
const AC_LUMA_BITS: [u8; 16] = [0, 2, 1, 3, 3, 2, 4, 3, 5, 5, 4, 4, 0, 0, 1, 0x7D];
const AC_LUMA_VALS: [u8; 162] = [
    0x01, 0x02, 0x03, 0x00, 0x04, 0x11, 0x05, 0x12, 0x21, 0x31, 0x41, 0x06, 0x13, 0x51, 0x61, 0x07,
    0x22, 0x71, 0x14, 0x32, 0x81, 0x91, 0xA1, 0x08, 0x23, 0x42, 0xB1, 0xC1, 0x15, 0x52, 0xD1, 0xF0,
    0x24, 0x33, 0x62, 0x72, 0x82, 0x09, 0x0A, 0x16, 0x17, 0x18, 0x19, 0x1A, 0x25, 0x26, 0x27, 0x28,
    0x29, 0x2A, 0x34, 0x35, 0x36, 0x37, 0x38, 0x39, 0x3A, 0x43, 0x44, 0x45, 0x46, 0x47, 0x48, 0x49,
    0x4A, 0x53, 0x54, 0x55, 0x56, 0x57, 0x58, 0x59, 0x5A, 0x63, 0x64, 0x65, 0x66, 0x67, 0x68, 0x69,
    0x6A, 0x73, 0x74, 0x75, 0x76, 0x77, 0x78, 0x79, 0x7A, 0x83, 0x84, 0x85, 0x86, 0x87, 0x88, 0x89,
    0x8A, 0x92, 0x93, 0x94, 0x95, 0x96, 0x97, 0x98, 0x99, 0x9A, 0xA2, 0xA3, 0xA4, 0xA5, 0xA6, 0xA7,
    0xA8, 0xA9, 0xAA, 0xB2, 0xB3, 0xB4, 0xB5, 0xB6, 0xB7, 0xB8, 0xB9, 0xBA, 0xC2, 0xC3, 0xC4, 0xC5,
    0xC6, 0xC7, 0xC8, 0xC9, 0xCA, 0xD2, 0xD3, 0xD4, 0xD5, 0xD6, 0xD7, 0xD8, 0xD9, 0xDA, 0xE1, 0xE2,
    0xE3, 0xE4, 0xE5, 0xE6, 0xE7, 0xE8, 0xE9, 0xEA, 0xF1, 0xF2, 0xF3, 0xF4, 0xF5, 0xF6, 0xF7, 0xF8,
    0xF9, 0xFA,
];
const AC_CHROMA_BITS: [u8; 16] = [0, 2, 1, 2, 4, 4, 3, 4, 7, 5, 4, 4, 0, 1, 2, 0x77];
const AC_CHROMA_VALS: [u8; 162] = [
    0x00, 0x01, 0x02, 0x03, 0x11, 0x04, 0x05, 0x21, 0x31, 0x06, 0x12, 0x41, 0x51, 0x07, 0x61, 0x71,
    0x13, 0x22, 0x32, 0x81, 0x08, 0x14, 0x42, 0x91, 0xA1, 0xB1, 0xC1, 0x09, 0x23, 0x33, 0x52, 0xF0,
    0x15, 0x62, 0x72, 0xD1, 0x0A, 0x16, 0x24, 0x34, 0xE1, 0x25, 0xF1, 0x17, 0x18, 0x19, 0x1A, 0x26,
    0x27, 0x28, 0x29, 0x2A, 0x35, 0x36, 0x37, 0x38, 0x39, 0x3A, 0x43, 0x44, 0x45, 0x46, 0x47, 0x48,
    0x49, 0x4A, 0x53, 0x54, 0x55, 0x56, 0x57, 0x58, 0x59, 0x5A, 0x63, 0x64, 0x65, 0x66, 0x67, 0x68,
    0x69, 0x6A, 0x73, 0x74, 0x75, 0x76, 0x77, 0x78, 0x79, 0x7A, 0x82, 0x83, 0x84, 0x85, 0x86, 0x87,
    0x88, 0x89, 0x8A, 0x92, 0x93, 0x94, 0x95, 0x96, 0x97, 0x98, 0x99, 0x9A, 0xA2, 0xA3, 0xA4, 0xA5,
    0xA6, 0xA7, 0xA8, 0xA9, 0xAA, 0xB2, 0xB3, 0xB4, 0xB5, 0xB6, 0xB7, 0xB8, 0xB9, 0xBA, 0xC2, 0xC3,
    0xC4, 0xC5, 0xC6, 0xC7, 0xC8, 0xC9, 0xCA, 0xD2, 0xD3, 0xD4, 0xD5, 0xD6, 0xD7, 0xD8, 0xD9, 0xDA,
    0xE2, 0xE3, 0xE4, 0xE5, 0xE6, 0xE7, 0xE8, 0xE9, 0xEA, 0xF2, 0xF3, 0xF4, 0xF5, 0xF6, 0xF7, 0xF8,
    0xF9, 0xFA,
];

/// A JPEG feature [`MjpegDecoder`] does not decode.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
#[non_exhaustive]
pub enum Unsupported {
    /// Progressive DCT (SOF2/SOF6/SOF10/SOF14).
    Progressive,
    /// Arithmetic entropy coding (SOF9..SOF15, DAC).
    Arithmetic,
    /// Lossless coding (SOF3/SOF7/SOF11/SOF15).
    Lossless,
    /// Hierarchical coding (SOF5..SOF7, DHP, EXP).
    Hierarchical,
    /// Sample precision other than 8 bits (the value: bits per sample).
    Precision(u8),
    /// A component count other than 1 (gray) or 3 (YCbCr) — e.g. CMYK.
    Components(u8),
    /// Three components that are RGB, not YCbCr (Adobe transform 0 or ids 'R','G','B').
    Rgb,
    /// The first (luma) component has fewer samples than another component.
    SubsampledLuma,
    /// The frame height is 0 in SOF, to be defined by a later DNL marker.
    HeightFromDnl,
}

impl Unsupported {
    /// What the frame uses, in words.
    pub const fn what(self) -> &'static str {
        match self {
            Unsupported::Progressive => "progressive JPEG",
            Unsupported::Arithmetic => "arithmetic-coded JPEG",
            Unsupported::Lossless => "lossless JPEG",
            Unsupported::Hierarchical => "hierarchical JPEG",
            Unsupported::Precision(_) => "JPEG with other than 8-bit samples",
            Unsupported::Components(_) => "JPEG with other than 1 or 3 components (CMYK?)",
            Unsupported::Rgb => "RGB (not YCbCr) JPEG",
            Unsupported::SubsampledLuma => "JPEG whose luma is subsampled",
            Unsupported::HeightFromDnl => "JPEG whose height is set by a DNL marker",
        }
    }
}

/// Why [`MjpegDecoder::decode_luma`] refused a frame. Every variant means the
/// frame was not (fully) decoded; `out` may hold a partial frame.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
#[non_exhaustive]
pub enum MjpegError {
    /// The data does not start with a JPEG SOI marker (`FF D8`).
    NotJpeg,
    /// The data ends inside a header segment, or the entropy-coded data ends
    /// (end of input or an unexpected marker) before the luma scan's last MCU.
    Truncated,
    /// A feature this decoder does not handle; a full decoder may.
    Unsupported(Unsupported),
    /// The frame (width, height in pixels) is larger than the decoder's maximum.
    TooLarge {
        /// Frame width in pixels.
        width: u16,
        /// Frame height in pixels.
        height: u16,
    },
    /// The output buffer is shorter than width·height bytes (the value: bytes needed).
    OutputTooSmall(usize),
    /// A header segment is malformed (names which and how).
    Malformed(&'static str),
    /// A scan uses a Huffman or quantisation table no segment defined (names which).
    MissingTable(&'static str),
    /// The entropy-coded data holds a bit pattern no Huffman code matches.
    BadHuffmanCode,
    /// A coefficient falls outside its 8×8 block, or a DC size class exceeds 15.
    BadCoefficient,
    /// The marker after a restart interval is missing or out of sequence.
    BadRestart,
}

impl MjpegError {
    /// A fixed description (no allocation), for error types that take a `&'static str`.
    pub const fn what(&self) -> &'static str {
        match *self {
            MjpegError::NotJpeg => "MJPEG frame does not start with a JPEG SOI marker",
            MjpegError::Truncated => "MJPEG frame is truncated",
            MjpegError::Unsupported(u) => u.what(),
            MjpegError::TooLarge { .. } => "MJPEG frame is larger than the negotiated format",
            MjpegError::OutputTooSmall(_) => "luma buffer too small for the MJPEG frame",
            MjpegError::Malformed(m) => m,
            MjpegError::MissingTable(m) => m,
            MjpegError::BadHuffmanCode => {
                "MJPEG frame holds an invalid Huffman code (corrupt data)"
            }
            MjpegError::BadCoefficient => {
                "MJPEG frame holds an out-of-range coefficient (corrupt data)"
            }
            MjpegError::BadRestart => "MJPEG frame has a missing or out-of-sequence restart marker",
        }
    }
}

impl fmt::Display for MjpegError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.what())?;
        match *self {
            MjpegError::TooLarge { width, height } => write!(f, " ({width}x{height})"),
            MjpegError::OutputTooSmall(n) => write!(f, " (needs {n} bytes)"),
            MjpegError::Unsupported(Unsupported::Precision(p)) => write!(f, " ({p}-bit)"),
            MjpegError::Unsupported(Unsupported::Components(n)) => write!(f, " ({n} components)"),
            MjpegError::Unsupported(_) => f.write_str("; decode it with a full JPEG decoder"),
            _ => Ok(()),
        }
    }
}

#[cfg(feature = "std")]
impl std::error::Error for MjpegError {}

/// One Huffman table: a 9-bit lookahead table plus canonical-code limits for
/// longer codes.
#[derive(Clone)]
struct Huffman {
    /// `(length << 8) | symbol` for every 9-bit prefix whose code is ≤ 9 bits; 0 = longer.
    fast: [u16; 1 << FAST_BITS],
    /// For AC tables: `(value << 16) | (run << 8) | bits` for every 9-bit
    /// prefix that holds a whole non-zero coefficient (code and magnitude,
    /// `bits` long in all); 0 = decode the slow way.
    fast_ac: [i32; 1 << FAST_BITS],
    /// Largest code of each length (index = length), −1 if none.
    maxcode: [i32; 17],
    /// Index into `vals` of a code of each length, minus that length's first code.
    valoff: [i32; 17],
    /// Symbols in code order.
    vals: [u8; 256],
}

impl Huffman {
    const EMPTY: Huffman = Huffman {
        fast: [0; 1 << FAST_BITS],
        fast_ac: [0; 1 << FAST_BITS],
        maxcode: [-1; 17],
        valoff: [0; 17],
        vals: [0; 256],
    };

    /// Builds the table from DHT's 16 code counts and its symbols.
    fn build(&mut self, counts: &[u8; 16], vals: &[u8]) -> Result<(), MjpegError> {
        let total: usize = counts.iter().map(|&c| c as usize).sum();
        if total > 256 || total > vals.len() {
            return Err(MjpegError::Malformed(
                "DHT segment has more codes than symbols",
            ));
        }
        self.fast = [0; 1 << FAST_BITS];
        self.maxcode = [-1; 17];
        self.vals[..total].copy_from_slice(&vals[..total]);
        let (mut code, mut k) = (0u32, 0usize);
        for len in 1..=16u32 {
            let n = counts[len as usize - 1] as usize;
            self.valoff[len as usize] = k as i32 - code as i32;
            for _ in 0..n {
                if code >= 1 << len {
                    return Err(MjpegError::Malformed(
                        "DHT segment defines an over-full code",
                    ));
                }
                if len <= FAST_BITS {
                    let shift = FAST_BITS - len;
                    let base = (code << shift) as usize;
                    let entry = ((len as u16) << 8) | vals[k] as u16;
                    self.fast[base..base + (1 << shift)].fill(entry);
                }
                code += 1;
                k += 1;
            }
            if n > 0 {
                self.maxcode[len as usize] = code as i32 - 1;
            }
            code <<= 1;
        }
        // Whole coefficients (run/size symbol plus magnitude) within 9 bits.
        for (i, f) in self.fast_ac.iter_mut().enumerate() {
            *f = 0;
            let e = self.fast[i];
            let (len, rs) = ((e >> 8) as u32, (e & 0xFF) as u32);
            let (run, size) = (rs >> 4, rs & 15);
            if e == 0 || size == 0 || len + size > FAST_BITS {
                continue;
            }
            let m = ((i as u32) >> (FAST_BITS - len - size)) & ((1 << size) - 1);
            let v = if m < 1 << (size - 1) {
                m as i32 - (1 << size) + 1
            } else {
                m as i32
            };
            *f = (v << 16) | ((run as i32) << 8) | (len + size) as i32;
        }
        Ok(())
    }
}

/// Reads the entropy-coded bits of a scan: removes stuffed zero bytes, stops
/// at a marker and then feeds zero bits, counting them so that reading past
/// the real data is detected ([`Bits::overrun`]).
struct Bits<'a> {
    data: &'a [u8],
    pos: usize,
    acc: u64,
    n: u32,
    /// Zero bytes fed after the data stopped (end of input or a marker).
    pad: u32,
    stopped: bool,
}

impl<'a> Bits<'a> {
    fn new(data: &'a [u8], pos: usize) -> Self {
        Bits {
            data,
            pos,
            acc: 0,
            n: 0,
            pad: 0,
            stopped: false,
        }
    }

    /// Tops the accumulator up to at least 57 bits.
    #[inline]
    fn refill(&mut self) {
        // Fast path: the next 8 bytes hold no 0xFF (no stuffing, no marker).
        if let Some(b) = self.data.get(self.pos..self.pos + 8) {
            let w = u64::from_be_bytes([b[0], b[1], b[2], b[3], b[4], b[5], b[6], b[7]]);
            let inv = !w; // a zero byte here is an 0xFF byte in w
            if inv.wrapping_sub(0x0101_0101_0101_0101) & w & 0x8080_8080_8080_8080 == 0
                && !self.stopped
            {
                let take = (64 - self.n) / 8; // ≥ 1 byte: callers refill below 57 bits
                self.acc |= (w >> (64 - 8 * take)) << (64 - 8 * take - self.n);
                self.n += 8 * take;
                self.pos += take as usize;
                return;
            }
        }
        while self.n <= 56 {
            let mut b = 0u8;
            if !self.stopped {
                let d = self.data;
                let p = self.pos;
                if p < d.len() && d[p] != 0xFF {
                    b = d[p];
                    self.pos = p + 1;
                } else if p + 1 < d.len() && d[p + 1] == 0x00 {
                    b = 0xFF;
                    self.pos = p + 2;
                } else {
                    self.stopped = true; // a marker, or the end of the data
                }
            }
            if self.stopped {
                self.pad += 1;
            }
            self.acc |= (b as u64) << (56 - self.n);
            self.n += 8;
        }
    }

    /// True once more bits were consumed than the data held.
    #[inline]
    fn overrun(&self) -> bool {
        self.pad * 8 > self.n
    }

    #[inline]
    fn consume(&mut self, k: u32) {
        self.acc <<= k;
        self.n -= k;
    }

    /// Decodes one Huffman symbol (needs ≥ 16 bits in the accumulator).
    #[inline]
    fn decode(&mut self, t: &Huffman) -> Result<u8, MjpegError> {
        let e = t.fast[(self.acc >> (64 - FAST_BITS)) as usize];
        if e != 0 {
            self.consume((e >> 8) as u32);
            return Ok(e as u8);
        }
        let code = (self.acc >> 48) as i32;
        for len in FAST_BITS + 1..=16 {
            let c = code >> (16 - len);
            if c <= t.maxcode[len as usize] {
                self.consume(len);
                let i = (c + t.valoff[len as usize]) as usize;
                return t.vals.get(i).copied().ok_or(MjpegError::BadHuffmanCode);
            }
        }
        Err(MjpegError::BadHuffmanCode)
    }

    /// Reads an `s`-bit (1..=15) magnitude and sign-extends it (T.81 F.2.2.1).
    #[inline]
    fn extend(&mut self, s: u32) -> i32 {
        let v = (self.acc >> (64 - s)) as i32;
        self.consume(s);
        if v < 1 << (s - 1) {
            v - (1 << s) + 1
        } else {
            v
        }
    }

    /// Ends a restart interval: drops the bits left, expects `RST<expected>`.
    fn restart(&mut self, expected: u8) -> Result<(), MjpegError> {
        let d = self.data;
        let mut p = self.pos;
        while p + 1 < d.len() && d[p] == 0xFF && d[p + 1] == 0xFF {
            p += 1; // fill bytes
        }
        if p + 1 >= d.len() {
            Err(MjpegError::Truncated)
        } else if d[p] == 0xFF && d[p + 1] == 0xD0 + expected {
            *self = Bits::new(d, p + 2);
            Ok(())
        } else {
            Err(MjpegError::BadRestart)
        }
    }
}

/// One frame component (from SOF).
#[derive(Debug, Clone, Copy, Default)]
struct Component {
    id: u8,
    h: u8,
    v: u8,
    tq: u8,
}

/// One component of a scan (from SOS).
#[derive(Debug, Clone, Copy, Default)]
struct ScanComponent {
    /// Index into the frame's components (0 = luma).
    index: usize,
    dc: usize,
    ac: usize,
}

/// Decodes baseline JPEG frames to their luma plane without allocating.
///
/// Construct once (sized for the largest frame) and call
/// [`decode_luma`](Self::decode_luma) per frame.
#[derive(Clone)]
pub struct MjpegDecoder {
    max_width: u16,
    max_height: u16,
    dc: [Huffman; 4],
    ac: [Huffman; 4],
    /// Bit i (DC) / 4 + i (AC): table i was defined by this frame's DHT.
    defined: u8,
    /// Bit i (DC) / 4 + i (AC): table i holds the Annex K default.
    holds_default: u8,
    /// Quantisation tables in zig-zag order, with AAN scaling and 1/8 folded in.
    qt: [[f32; 64]; 4],
    qt_defined: u8,
    block: [f32; 64],
    width: u16,
    height: u16,
    ncomp: usize,
    comps: [Component; 4],
    hmax: u8,
    vmax: u8,
    restart_interval: u16,
    adobe_transform: Option<u8>,
}

impl fmt::Debug for MjpegDecoder {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("MjpegDecoder")
            .field("max_width", &self.max_width)
            .field("max_height", &self.max_height)
            .finish_non_exhaustive()
    }
}

/// Where the block at (`bx`, `by`) (in blocks) lands: the IDCT of `block`
/// (coefficients stored transposed, `[u * 8 + v]`), clipped to the `w`×`h`
/// plane `out`.
///
/// Two column passes, each 8 independent lanes (the compiler vectorises
/// them): the first transforms along u and stores transposed, `[v * 8 + x]`;
/// the second transforms along v, leaving pixels `[y * 8 + x]`.
fn idct_put(block: &[f32; 64], out: &mut [u8], w: usize, h: usize, bx: usize, by: usize) {
    let (x0, y0) = (bx * 8, by * 8);
    let cols = (w - x0).min(8);
    let rows = (h - y0).min(8);
    let mut ws = [0f32; 64];
    idct_columns::<true>(block, &mut ws);
    let mut px = [0f32; 64];
    idct_columns::<false>(&ws, &mut px);
    for r in 0..rows {
        let mut row = [0u8; 8];
        for (d, &v) in row.iter_mut().zip(&px[r * 8..r * 8 + 8]) {
            // Round half up and clamp to 0..=255 (NaN → 0).
            *d = (v + 128.5).clamp(0.0, 255.0) as u8;
        }
        out[(y0 + r) * w + x0..(y0 + r) * w + x0 + cols].copy_from_slice(&row[..cols]);
    }
}

/// The 1-D IDCT of each of the 8 columns of `m` into the columns of `o`
/// (into its rows if `TRANSPOSE`).
#[inline(always)]
fn idct_columns<const TRANSPOSE: bool>(m: &[f32; 64], o: &mut [f32; 64]) {
    for l in 0..8 {
        let r = idct8([
            m[l],
            m[8 + l],
            m[16 + l],
            m[24 + l],
            m[32 + l],
            m[40 + l],
            m[48 + l],
            m[56 + l],
        ]);
        if TRANSPOSE {
            o[l * 8..l * 8 + 8].copy_from_slice(&r);
        } else {
            for (k, v) in r.into_iter().enumerate() {
                o[k * 8 + l] = v;
            }
        }
    }
}

/// Fills the clipped block at (`bx`, `by`) with one value (a DC-only block).
fn dc_put(dc: f32, out: &mut [u8], w: usize, h: usize, bx: usize, by: usize) {
    let (x0, y0) = (bx * 8, by * 8);
    let cols = (w - x0).min(8);
    let v = (dc + 128.5) as u8;
    for r in 0..(h - y0).min(8) {
        out[(y0 + r) * w + x0..(y0 + r) * w + x0 + cols].fill(v);
    }
}

/// The 8-point AAN inverse DCT (inputs pre-scaled by the quantisation table).
#[inline(always)]
fn idct8(x: [f32; 8]) -> [f32; 8] {
    // Even part.
    let tmp10 = x[0] + x[4];
    let tmp11 = x[0] - x[4];
    let tmp13 = x[2] + x[6];
    let tmp12 = (x[2] - x[6]) * core::f32::consts::SQRT_2 - tmp13;
    let t0 = tmp10 + tmp13;
    let t3 = tmp10 - tmp13;
    let t1 = tmp11 + tmp12;
    let t2 = tmp11 - tmp12;
    // Odd part.
    let z13 = x[5] + x[3];
    let z10 = x[5] - x[3];
    let z11 = x[1] + x[7];
    let z12 = x[1] - x[7];
    let t7 = z11 + z13;
    let t11 = (z11 - z13) * core::f32::consts::SQRT_2;
    let z5 = (z10 + z12) * 1.847_759;
    let t10 = 1.082_392_2 * z12 - z5;
    let t12 = -2.613_126 * z10 + z5;
    let t6 = t12 - t7;
    let t5 = t11 - t6;
    let t4 = t10 + t5;
    [
        t0 + t7,
        t1 + t6,
        t2 + t5,
        t3 - t4,
        t3 + t4,
        t2 - t5,
        t1 - t6,
        t0 - t7,
    ]
}

/// Decodes one block's coefficients, dequantised into `block` (transposed,
/// see [`ZIGZAG_T`]). Returns false if only the DC coefficient is non-zero.
#[inline]
fn decode_block(
    bits: &mut Bits,
    dc: &Huffman,
    ac: &Huffman,
    q: &[f32; 64],
    pred: &mut i32,
    block: &mut [f32; 64],
) -> Result<bool, MjpegError> {
    *pred = pred.wrapping_add(decode_dc(bits, dc)?);
    block[0] = *pred as f32 * q[0];
    let mut any_ac = false;
    let mut k = 1usize;
    while k < 64 {
        if bits.n < 32 {
            bits.refill();
        }
        let f = ac.fast_ac[(bits.acc >> (64 - FAST_BITS)) as usize];
        if f != 0 {
            k += ((f >> 8) & 15) as usize;
            bits.consume((f & 0xFF) as u32);
            if k > 63 {
                return Err(MjpegError::BadCoefficient);
            }
            block[ZIGZAG_T[k] as usize] = (f >> 16) as f32 * q[k];
            any_ac = true;
            k += 1;
            continue;
        }
        let rs = bits.decode(ac)?;
        let (r, s) = ((rs >> 4) as usize, (rs & 15) as u32);
        if s == 0 {
            if r != 15 {
                break; // EOB
            }
            k += 16; // ZRL
            continue;
        }
        k += r;
        if k > 63 {
            return Err(MjpegError::BadCoefficient);
        }
        let v = bits.extend(s);
        block[ZIGZAG_T[k] as usize] = v as f32 * q[k];
        any_ac = true;
        k += 1;
    }
    Ok(any_ac)
}

/// Decodes a block's DC difference and skips its AC coefficients.
#[inline]
fn skip_block(bits: &mut Bits, dc: &Huffman, ac: &Huffman) -> Result<i32, MjpegError> {
    let diff = decode_dc(bits, dc)?;
    let mut k = 1usize;
    while k < 64 {
        if bits.n < 32 {
            bits.refill();
        }
        let f = ac.fast_ac[(bits.acc >> (64 - FAST_BITS)) as usize];
        if f != 0 {
            k += ((f >> 8) & 15) as usize;
            bits.consume((f & 0xFF) as u32);
            if k > 63 {
                return Err(MjpegError::BadCoefficient);
            }
            k += 1;
            continue;
        }
        let rs = bits.decode(ac)?;
        let (r, s) = ((rs >> 4) as usize, (rs & 15) as u32);
        if s == 0 {
            if r != 15 {
                break;
            }
            k += 16;
            continue;
        }
        k += r;
        if k > 63 {
            return Err(MjpegError::BadCoefficient);
        }
        bits.consume(s);
        k += 1;
    }
    Ok(diff)
}

#[inline]
fn decode_dc(bits: &mut Bits, dc: &Huffman) -> Result<i32, MjpegError> {
    if bits.n < 32 {
        bits.refill();
    }
    let s = bits.decode(dc)? as u32;
    match s {
        0 => Ok(0),
        1..=15 => Ok(bits.extend(s)),
        _ => Err(MjpegError::BadCoefficient),
    }
}

/// Big-endian u16 at `i` (caller checked the bounds).
fn be16(d: &[u8], i: usize) -> usize {
    u16::from_be_bytes([d[i], d[i + 1]]) as usize
}

impl MjpegDecoder {
    /// A decoder for frames up to `max_width`×`max_height` pixels. Allocates
    /// nothing (the tables are fixed arrays inside the struct).
    pub fn new(max_width: u16, max_height: u16) -> Self {
        MjpegDecoder {
            max_width,
            max_height,
            dc: [
                Huffman::EMPTY,
                Huffman::EMPTY,
                Huffman::EMPTY,
                Huffman::EMPTY,
            ],
            ac: [
                Huffman::EMPTY,
                Huffman::EMPTY,
                Huffman::EMPTY,
                Huffman::EMPTY,
            ],
            defined: 0,
            holds_default: 0,
            qt: [[0.0; 64]; 4],
            qt_defined: 0,
            block: [0.0; 64],
            width: 0,
            height: 0,
            ncomp: 0,
            comps: [Component::default(); 4],
            hmax: 1,
            vmax: 1,
            restart_interval: 0,
            adobe_transform: None,
        }
    }

    /// The largest frame (width, height in pixels) this decoder accepts.
    pub fn max_size(&self) -> (u16, u16) {
        (self.max_width, self.max_height)
    }

    /// Decodes the luma plane of one JPEG frame into `out[..width·height]`
    /// (rows of `width` bytes) and returns (width, height) in pixels.
    /// Allocates nothing. Only the first scan holding luma is decoded; the
    /// data after it (other scans, EOI) is not read.
    pub fn decode_luma(&mut self, jpeg: &[u8], out: &mut [u8]) -> Result<(u16, u16), MjpegError> {
        if jpeg.len() < 2 || jpeg[0] != 0xFF || jpeg[1] != 0xD8 {
            return Err(MjpegError::NotJpeg);
        }
        self.defined = 0;
        self.qt_defined = 0;
        self.ncomp = 0;
        self.restart_interval = 0;
        self.adobe_transform = None;
        let mut i = 2;
        loop {
            if i >= jpeg.len() {
                return Err(MjpegError::Truncated);
            }
            if jpeg[i] != 0xFF {
                return Err(MjpegError::Malformed(
                    "MJPEG frame has data where a marker should be",
                ));
            }
            while i < jpeg.len() && jpeg[i] == 0xFF {
                i += 1; // fill bytes
            }
            if i >= jpeg.len() {
                return Err(MjpegError::Truncated);
            }
            let marker = jpeg[i];
            i += 1;
            // Markers without a length.
            match marker {
                0x01 | 0xD0..=0xD8 => continue,
                0xD9 => {
                    return Err(MjpegError::Malformed(
                        "MJPEG frame ends (EOI) before its luma scan",
                    ))
                }
                0x00 => {
                    return Err(MjpegError::Malformed(
                        "MJPEG frame has a stuffed byte outside a scan",
                    ))
                }
                _ => {}
            }
            if i + 2 > jpeg.len() {
                return Err(MjpegError::Truncated);
            }
            let len = be16(jpeg, i);
            if len < 2 {
                return Err(MjpegError::Malformed(
                    "MJPEG frame has a segment shorter than its length field",
                ));
            }
            if i + len > jpeg.len() {
                return Err(MjpegError::Truncated);
            }
            let seg = &jpeg[i + 2..i + len];
            i += len;
            match marker {
                0xC0 | 0xC1 => self.parse_sof(seg, out.len())?,
                0xC2 | 0xC6 => return Err(MjpegError::Unsupported(Unsupported::Progressive)),
                0xC3 | 0xC7 => return Err(MjpegError::Unsupported(Unsupported::Lossless)),
                0xC5 | 0xDE | 0xDF => {
                    return Err(MjpegError::Unsupported(Unsupported::Hierarchical))
                }
                0xC9..=0xCF => return Err(MjpegError::Unsupported(Unsupported::Arithmetic)),
                0xC4 => self.parse_dht(seg)?,
                0xDB => self.parse_dqt(seg)?,
                0xDD => {
                    if seg.len() < 2 {
                        return Err(MjpegError::Malformed("MJPEG frame has a short DRI segment"));
                    }
                    self.restart_interval = be16(seg, 0) as u16;
                }
                0xEE if seg.len() >= 12 && &seg[..5] == b"Adobe" => {
                    self.adobe_transform = Some(seg[11]);
                }
                0xDA => {
                    let (end, luma) = self.scan(seg, jpeg, i, out)?;
                    if luma {
                        return Ok((self.width, self.height));
                    }
                    i = next_marker(jpeg, end).ok_or(MjpegError::Truncated)?;
                }
                _ => {} // APPn, COM, DNL, reserved: skipped
            }
        }
    }

    fn parse_sof(&mut self, seg: &[u8], out_len: usize) -> Result<(), MjpegError> {
        if self.ncomp != 0 {
            return Err(MjpegError::Malformed("MJPEG frame has two SOF segments"));
        }
        if seg.len() < 6 {
            return Err(MjpegError::Malformed("MJPEG frame has a short SOF segment"));
        }
        if seg[0] != 8 {
            return Err(MjpegError::Unsupported(Unsupported::Precision(seg[0])));
        }
        let height = be16(seg, 1) as u16;
        let width = be16(seg, 3) as u16;
        let n = seg[5];
        if height == 0 {
            return Err(MjpegError::Unsupported(Unsupported::HeightFromDnl));
        }
        if width == 0 {
            return Err(MjpegError::Malformed("MJPEG frame has width 0"));
        }
        if n != 1 && n != 3 {
            return Err(MjpegError::Unsupported(Unsupported::Components(n)));
        }
        if seg.len() < 6 + 3 * n as usize {
            return Err(MjpegError::Malformed("MJPEG frame has a short SOF segment"));
        }
        if width > self.max_width || height > self.max_height {
            return Err(MjpegError::TooLarge { width, height });
        }
        let needed = width as usize * height as usize;
        if out_len < needed {
            return Err(MjpegError::OutputTooSmall(needed));
        }
        let (mut hmax, mut vmax) = (1, 1);
        for c in 0..n as usize {
            let b = &seg[6 + 3 * c..9 + 3 * c];
            let comp = Component {
                id: b[0],
                h: b[1] >> 4,
                v: b[1] & 15,
                tq: b[2],
            };
            if !(1..=4).contains(&comp.h) || !(1..=4).contains(&comp.v) {
                return Err(MjpegError::Malformed(
                    "MJPEG frame has a sampling factor outside 1..4",
                ));
            }
            if comp.tq > 3 {
                return Err(MjpegError::Malformed(
                    "MJPEG frame names a quantisation table above 3",
                ));
            }
            if self.comps[..c].iter().any(|p| p.id == comp.id) {
                return Err(MjpegError::Malformed(
                    "MJPEG frame has two components with one id",
                ));
            }
            hmax = hmax.max(comp.h);
            vmax = vmax.max(comp.v);
            self.comps[c] = comp;
        }
        if self.comps[0].h != hmax || self.comps[0].v != vmax {
            return Err(MjpegError::Unsupported(Unsupported::SubsampledLuma));
        }
        let ids = [self.comps[0].id, self.comps[1].id, self.comps[2].id];
        if n == 3 && (self.adobe_transform == Some(0) || ids == *b"RGB") {
            return Err(MjpegError::Unsupported(Unsupported::Rgb));
        }
        self.width = width;
        self.height = height;
        self.ncomp = n as usize;
        self.hmax = hmax;
        self.vmax = vmax;
        Ok(())
    }

    fn parse_dht(&mut self, mut seg: &[u8]) -> Result<(), MjpegError> {
        while !seg.is_empty() {
            if seg.len() < 17 {
                return Err(MjpegError::Malformed("MJPEG frame has a short DHT segment"));
            }
            let (class, id) = ((seg[0] >> 4) as usize, (seg[0] & 15) as usize);
            if class > 1 || id > 3 {
                return Err(MjpegError::Malformed(
                    "MJPEG frame has a DHT table class above 1 or id above 3",
                ));
            }
            let mut counts = [0u8; 16];
            counts.copy_from_slice(&seg[1..17]);
            let total: usize = counts.iter().map(|&c| c as usize).sum();
            if seg.len() < 17 + total {
                return Err(MjpegError::Malformed("MJPEG frame has a short DHT segment"));
            }
            let table = if class == 0 {
                &mut self.dc[id]
            } else {
                &mut self.ac[id]
            };
            let bit = 1u8 << (class * 4 + id);
            self.holds_default &= !bit;
            table.build(&counts, &seg[17..17 + total])?;
            self.defined |= bit;
            seg = &seg[17 + total..];
        }
        Ok(())
    }

    fn parse_dqt(&mut self, mut seg: &[u8]) -> Result<(), MjpegError> {
        while !seg.is_empty() {
            let (pq, tq) = ((seg[0] >> 4) as usize, (seg[0] & 15) as usize);
            if pq > 1 || tq > 3 {
                return Err(MjpegError::Malformed(
                    "MJPEG frame has a DQT precision above 1 or id above 3",
                ));
            }
            let size = 1 + 64 * (pq + 1);
            if seg.len() < size {
                return Err(MjpegError::Malformed("MJPEG frame has a short DQT segment"));
            }
            for k in 0..64 {
                let q = if pq == 0 {
                    seg[1 + k] as f32
                } else {
                    be16(seg, 1 + 2 * k) as f32
                };
                let z = ZIGZAG[k] as usize;
                self.qt[tq][k] = q * AAN[z / 8] * AAN[z % 8] * 0.125;
            }
            self.qt_defined |= 1 << tq;
            seg = &seg[size..];
        }
        Ok(())
    }

    /// Makes Huffman table `id` of `class` usable: this frame's DHT, or the
    /// Annex K default for ids 0 (luma) and 1 (chroma).
    fn table(&mut self, class: usize, id: usize) -> Result<(), MjpegError> {
        let bit = 1u8 << (class * 4 + id);
        if self.defined & bit != 0 || self.holds_default & bit != 0 {
            return Ok(());
        }
        let (counts, vals): (&[u8; 16], &[u8]) = match (class, id) {
            (0, 0) => (&DC_LUMA_BITS, &DC_VALS),
            (0, 1) => (&DC_CHROMA_BITS, &DC_VALS),
            (1, 0) => (&AC_LUMA_BITS, &AC_LUMA_VALS),
            (1, 1) => (&AC_CHROMA_BITS, &AC_CHROMA_VALS),
            _ => {
                return Err(MjpegError::MissingTable(
                    "MJPEG scan uses a Huffman table (id 2 or 3) no DHT defined",
                ))
            }
        };
        let table = if class == 0 {
            &mut self.dc[id]
        } else {
            &mut self.ac[id]
        };
        table.build(counts, vals)?;
        self.holds_default |= bit;
        Ok(())
    }

    /// Parses SOS `seg` and decodes its scan, which starts at `jpeg[start]`.
    /// Returns where the entropy-coded data stopped and whether the scan held luma.
    fn scan(
        &mut self,
        seg: &[u8],
        jpeg: &[u8],
        start: usize,
        out: &mut [u8],
    ) -> Result<(usize, bool), MjpegError> {
        if self.ncomp == 0 {
            return Err(MjpegError::Malformed(
                "MJPEG frame has a scan before its SOF",
            ));
        }
        let ns = *seg.first().ok_or(MjpegError::Malformed(
            "MJPEG frame has an empty SOS segment",
        ))? as usize;
        if ns == 0 || ns > self.ncomp || seg.len() < 4 + 2 * ns {
            return Err(MjpegError::Malformed(
                "MJPEG frame has a bad SOS component count",
            ));
        }
        let mut sc = [ScanComponent::default(); 4];
        let mut blocks = 0;
        for (j, s) in sc.iter_mut().take(ns).enumerate() {
            let (id, tables) = (seg[1 + 2 * j], seg[2 + 2 * j]);
            let index = self.comps[..self.ncomp]
                .iter()
                .position(|c| c.id == id)
                .ok_or(MjpegError::Malformed(
                    "MJPEG scan names a component the frame lacks",
                ))?;
            let (dc, ac) = ((tables >> 4) as usize, (tables & 15) as usize);
            if dc > 3 || ac > 3 {
                return Err(MjpegError::Malformed(
                    "MJPEG scan names a Huffman table above 3",
                ));
            }
            self.table(0, dc)?;
            self.table(1, ac)?;
            if index == 0 && self.qt_defined & (1 << self.comps[0].tq) == 0 {
                return Err(MjpegError::MissingTable(
                    "MJPEG luma uses a quantisation table no DQT defined",
                ));
            }
            *s = ScanComponent { index, dc, ac };
            blocks += self.comps[index].h as usize * self.comps[index].v as usize;
        }
        let p = 1 + 2 * ns;
        if (seg[p], seg[p + 1], seg[p + 2]) != (0, 63, 0) {
            return Err(MjpegError::Malformed(
                "MJPEG sequential scan has a spectral selection other than 0..63",
            ));
        }
        if ns > 1 && blocks > 10 {
            return Err(MjpegError::Malformed(
                "MJPEG scan has more than 10 blocks per MCU",
            ));
        }
        let has_luma = sc[..ns].iter().any(|s| s.index == 0);
        let (w, h) = (self.width as usize, self.height as usize);
        let (hmax, vmax) = (self.hmax as usize, self.vmax as usize);
        // MCUs across and down: one block each in a single-component scan.
        let (mx, my) = if ns == 1 {
            let c = self.comps[sc[0].index];
            let cw = (w * c.h as usize).div_ceil(hmax);
            let ch = (h * c.v as usize).div_ceil(vmax);
            (cw.div_ceil(8), ch.div_ceil(8))
        } else {
            (w.div_ceil(8 * hmax), h.div_ceil(8 * vmax))
        };
        let luma_q = self.qt[self.comps[0].tq as usize];
        let mut bits = Bits::new(jpeg, start);
        let mut pred = [0i32; 4];
        let ri = self.restart_interval as usize;
        let mut rst = 0u8;
        let (bw, bh) = (w.div_ceil(8), h.div_ceil(8));
        for m in 0..mx * my {
            if ri != 0 && m != 0 && m % ri == 0 {
                bits.restart(rst)?;
                rst = (rst + 1) & 7;
                pred = [0; 4];
            }
            let (mcx, mcy) = (m % mx, m / mx);
            for (j, s) in sc[..ns].iter().enumerate() {
                let c = self.comps[s.index];
                let (ch, cv) = if ns == 1 {
                    (1, 1)
                } else {
                    (c.h as usize, c.v as usize)
                };
                let (dc, ac) = (&self.dc[s.dc], &self.ac[s.ac]);
                for v in 0..cv {
                    for u in 0..ch {
                        if s.index != 0 {
                            skip_block(&mut bits, dc, ac)?;
                            continue;
                        }
                        let (bx, by) = (mcx * ch + u, mcy * cv + v);
                        if bx >= bw || by >= bh {
                            // Padding block outside the picture: keep the DC prediction only.
                            pred[j] = pred[j].wrapping_add(skip_block(&mut bits, dc, ac)?);
                            continue;
                        }
                        let block = &mut self.block;
                        if decode_block(&mut bits, dc, ac, &luma_q, &mut pred[j], block)? {
                            idct_put(block, out, w, h, bx, by);
                        } else {
                            dc_put(block[0], out, w, h, bx, by);
                        }
                        *block = [0.0; 64];
                    }
                }
            }
            if bits.overrun() {
                return Err(MjpegError::Truncated);
            }
        }
        Ok((bits.pos, has_luma))
    }
}

/// The index of the next marker (`FF` then not `00`, `FF` or RSTn) at or
/// after `i`.
fn next_marker(d: &[u8], mut i: usize) -> Option<usize> {
    while i + 1 < d.len() {
        if d[i] == 0xFF && !matches!(d[i + 1], 0x00 | 0xFF | 0xD0..=0xD7) {
            return Some(i);
        }
        i += 1;
    }
    None
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn zigzag_is_the_t81_order() {
        assert_eq!(ZIGZAG[..10], [0, 1, 8, 16, 9, 2, 3, 10, 17, 24]);
        assert_eq!(
            ZIGZAG[54..],
            [31, 39, 46, 53, 60, 61, 54, 47, 55, 62, 63][1..]
        );
        let mut seen = [false; 64];
        for &z in &ZIGZAG {
            seen[z as usize] = true;
        }
        assert!(seen.iter().all(|&s| s));
    }

    #[test]
    fn aan_idct_matches_the_definition() {
        // Random-ish blocks, dequantised with q = 1 (the AAN table folds in the scale).
        let mut s = 12345u32;
        for trial in 0..50 {
            let mut coef = [0f64; 64];
            for (i, c) in coef.iter_mut().enumerate() {
                s = s.wrapping_mul(1_664_525).wrapping_add(1_013_904_223);
                let range = if i == 0 { 1000 } else { 200 >> (trial % 4) };
                *c = ((s >> 8) % (2 * range + 1)) as f64 - range as f64;
            }
            let mut block = [0f32; 64];
            for &z in &ZIGZAG {
                let z = z as usize;
                let t = (z % 8) * 8 + z / 8;
                block[t] = coef[z] as f32 * AAN[z / 8] * AAN[z % 8] * 0.125;
            }
            let mut out = [0u8; 64];
            idct_put(&block, &mut out, 8, 8, 0, 0);
            for y in 0..8 {
                for x in 0..8 {
                    let mut sum = 0.0;
                    for v in 0..8 {
                        for u in 0..8 {
                            let cu = if u == 0 { 1.0 / 2f64.sqrt() } else { 1.0 };
                            let cv = if v == 0 { 1.0 / 2f64.sqrt() } else { 1.0 };
                            let pi = core::f64::consts::PI;
                            sum += cu
                                * cv
                                * coef[v * 8 + u]
                                * ((2 * x + 1) as f64 * u as f64 * pi / 16.0).cos()
                                * ((2 * y + 1) as f64 * v as f64 * pi / 16.0).cos();
                        }
                    }
                    let want = (sum / 4.0 + 128.0).round().clamp(0.0, 255.0);
                    let got = out[y * 8 + x] as f64;
                    assert!(
                        (got - want).abs() <= 1.0,
                        "trial {trial} ({x},{y}): {got} vs {want}"
                    );
                }
            }
        }
    }

    #[test]
    fn huffman_tables_decode_their_codes() {
        let mut t = Huffman::EMPTY;
        t.build(&AC_LUMA_BITS, &AC_LUMA_VALS).unwrap();
        // Annex K.5: 0x01 = "00", 0x00 (EOB) = "1010", 0xF0 (ZRL) = "11111111001",
        // 0xFA = "1111111111111110" (16 bits).
        for (code, len, sym) in [
            (0b00u64, 2, 0x01u8),
            (0b1010, 4, 0x00),
            (0b111_1111_1001, 11, 0xF0),
            (0xFFFE, 16, 0xFA),
        ] {
            let mut b = Bits::new(&[], 0);
            b.acc = code << (64 - len);
            b.n = 64;
            assert_eq!(b.decode(&t), Ok(sym), "code {code:b}");
            assert_eq!(b.n, 64 - len);
        }
        // All ones is no code.
        let mut b = Bits::new(&[], 0);
        b.acc = u64::MAX;
        b.n = 64;
        assert_eq!(b.decode(&t), Err(MjpegError::BadHuffmanCode));
        // An over-full table is refused.
        let mut bits = [0u8; 16];
        bits[0] = 3;
        assert!(matches!(
            t.build(&bits, &[1, 2, 3]),
            Err(MjpegError::Malformed(_))
        ));
    }

    #[test]
    fn bits_unstuff_and_stop_at_markers() {
        let d = [0x12, 0xFF, 0x00, 0x34, 0xFF, 0xD9];
        let mut b = Bits::new(&d, 0);
        b.refill();
        assert_eq!(b.acc >> 40, 0x12FF34);
        assert_eq!(b.pos, 4, "stops at the marker");
        assert!(!b.overrun());
        b.consume(24);
        assert!(!b.overrun());
        b.consume(1);
        assert!(b.overrun());
    }

    #[test]
    fn headers_are_checked() {
        let mut d = MjpegDecoder::new(64, 64);
        let mut out = [0u8; 64 * 64];
        assert_eq!(d.decode_luma(b"xx", &mut out), Err(MjpegError::NotJpeg));
        assert_eq!(
            d.decode_luma(&[0xFF, 0xD8], &mut out),
            Err(MjpegError::Truncated)
        );
        assert_eq!(
            d.decode_luma(&[0xFF, 0xD8, 0xFF, 0xC2, 0, 2], &mut out),
            Err(MjpegError::Unsupported(Unsupported::Progressive))
        );
        let sof = |p: u8, w: u16, h: u16, n: u8| {
            let mut v = [
                0xFF,
                0xD8,
                0xFF,
                0xC0,
                0,
                8 + 3 * n,
                p,
                0,
                0,
                0,
                0,
                n,
                1,
                0x11,
                0,
                2,
                0x11,
                1,
                3,
                0x11,
                1,
            ];
            v[7..9].copy_from_slice(&h.to_be_bytes());
            v[9..11].copy_from_slice(&w.to_be_bytes());
            v
        };
        assert_eq!(
            d.decode_luma(&sof(12, 8, 8, 1)[..15], &mut out),
            Err(MjpegError::Unsupported(Unsupported::Precision(12)))
        );
        assert_eq!(
            d.decode_luma(&sof(8, 65, 8, 1)[..15], &mut out),
            Err(MjpegError::TooLarge {
                width: 65,
                height: 8
            })
        );
        assert_eq!(
            d.decode_luma(&sof(8, 8, 8, 1)[..15], &mut out[..10]),
            Err(MjpegError::OutputTooSmall(64))
        );
        assert_eq!(
            d.decode_luma(&sof(8, 8, 0, 1)[..15], &mut out),
            Err(MjpegError::Unsupported(Unsupported::HeightFromDnl))
        );
        // Header fine, then the data ends.
        assert_eq!(
            d.decode_luma(&sof(8, 8, 8, 3), &mut out),
            Err(MjpegError::Truncated)
        );
    }
}
