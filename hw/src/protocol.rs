//! The serial motor-controller link protocol (`no_std`; firmware uses it too).
//!
//! A frame on the wire is `COBS(postcard(message) ‖ CRC32(postcard(message)))`
//! followed by one `0x00` delimiter. The CRC is CRC-32/ISO-HDLC (the zlib
//! `crc32`, check value `0xCBF43926`), stored little-endian. The host sends
//! [`HostMessage`]s; the controller answers each one with a
//! [`DeviceMessage::Status`]. See `docs/serial-protocol.md` for the byte
//! layout and the controller's obligations (time-to-live stop).

use serde::{de::DeserializeOwned, Deserialize, Serialize};

/// Version of this protocol, reported by the controller in [`Status::protocol`].
pub const PROTOCOL_VERSION: u8 = 1;

/// Largest postcard payload of any message (bytes, without CRC).
pub const MAX_PAYLOAD: usize = 32;

/// Largest encoded frame including COBS overhead and the `0x00` delimiter (bytes).
pub const MAX_FRAME: usize = cobs::max_encoding_length(MAX_PAYLOAD + 4) + 1;

/// Wheel command units per full speed: `left`/`right` are in 1/10000 of full
/// speed, so ±10000 = ±1.0.
pub const WHEEL_SCALE: f32 = 10_000.0;

/// The CRC used by frames: CRC-32/ISO-HDLC.
pub const CRC32: crc::Crc<u32> = crc::Crc::<u32>::new(&crc::CRC_32_ISO_HDLC);

/// A wheel command: hold these speeds for at most `ttl_ms` milliseconds.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct WheelCommand {
    /// Sequence number (host-incremented, wrapping); acknowledged in [`Status::ack_seq`].
    pub seq: u32,
    /// Time-to-live in milliseconds: the controller stops both wheels this
    /// long after receiving the command unless a newer command arrived.
    pub ttl_ms: u16,
    /// Left wheel, 1/10000 of full speed in [-10000, 10000] (sign = direction).
    pub left: i16,
    /// Right wheel, 1/10000 of full speed in [-10000, 10000] (sign = direction).
    pub right: i16,
}

impl WheelCommand {
    /// Builds a command from wheel fractions in [-1, 1] (clamped; NaN → 0).
    pub fn from_fractions(seq: u32, ttl_ms: u16, left: f32, right: f32) -> WheelCommand {
        WheelCommand {
            seq,
            ttl_ms,
            left: fraction_to_units(left),
            right: fraction_to_units(right),
        }
    }
}

/// Converts a wheel fraction in [-1, 1] to protocol units (clamped; NaN → 0).
pub fn fraction_to_units(x: f32) -> i16 {
    if x.is_nan() {
        return 0;
    }
    let c = x.clamp(-1.0, 1.0) * WHEEL_SCALE;
    // Round half away from zero without libm.
    (if c >= 0.0 { c + 0.5 } else { c - 0.5 }) as i16
}

/// Converts protocol units to a wheel fraction in [-1, 1].
pub fn units_to_fraction(u: i16) -> f32 {
    (u as f32 / WHEEL_SCALE).clamp(-1.0, 1.0)
}

/// Messages from the host (the robot computer) to the controller.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum HostMessage {
    /// Drive the wheels (variant index 0).
    Wheels(WheelCommand),
    /// Stop and release both motors now (variant index 1).
    Stop {
        /// Sequence number.
        seq: u32,
    },
    /// Link check: the controller replies with a status and changes nothing;
    /// it does not extend a wheel command's time-to-live (variant index 2).
    Heartbeat {
        /// Sequence number.
        seq: u32,
    },
}

impl HostMessage {
    /// The message's sequence number.
    pub const fn seq(&self) -> u32 {
        match *self {
            HostMessage::Wheels(c) => c.seq,
            HostMessage::Stop { seq } | HostMessage::Heartbeat { seq } => seq,
        }
    }
}

/// Fault flags reported by the controller, as a bit set.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Hash, Serialize, Deserialize)]
pub struct Faults(pub u16);

impl Faults {
    /// No fault.
    pub const NONE: Faults = Faults(0);
    /// The last wheel command's time-to-live expired and the wheels were
    /// stopped; cleared by the next wheel command.
    pub const TTL_EXPIRED: Faults = Faults(1 << 0);
    /// A frame with a bad COBS encoding, CRC or payload arrived since the last
    /// status (it was dropped).
    pub const BAD_FRAME: Faults = Faults(1 << 1);
    /// Battery voltage below the controller's threshold.
    pub const UNDERVOLTAGE: Faults = Faults(1 << 2);
    /// Motor over-current or driver fault.
    pub const MOTOR_FAULT: Faults = Faults(1 << 3);
    /// The controller restarted (set in the first status after boot).
    pub const RESET: Faults = Faults(1 << 4);
    /// A hardware emergency stop on the controller is engaged.
    pub const ESTOP: Faults = Faults(1 << 5);

    /// True if every flag of `other` is set.
    pub const fn contains(self, other: Faults) -> bool {
        self.0 & other.0 == other.0 && other.0 != 0
    }
    /// Sets the flags of `other`.
    pub fn insert(&mut self, other: Faults) {
        self.0 |= other.0;
    }
    /// Clears the flags of `other`.
    pub fn remove(&mut self, other: Faults) {
        self.0 &= !other.0;
    }
    /// True if no flag is set.
    pub const fn is_empty(self) -> bool {
        self.0 == 0
    }
}

/// The controller's reply to every host message.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct Status {
    /// Sequence number of the host message this status answers.
    pub ack_seq: u32,
    /// Fault flags ([`Faults`]).
    pub faults: Faults,
    /// Battery voltage in millivolts; 0 if the controller cannot measure it.
    pub battery_mv: u16,
    /// Left wheel output now applied, 1/10000 of full speed.
    pub left: i16,
    /// Right wheel output now applied, 1/10000 of full speed.
    pub right: i16,
    /// Frames the controller dropped since boot (wrapping).
    pub rx_errors: u16,
    /// The controller's [`PROTOCOL_VERSION`].
    pub protocol: u8,
}

/// Messages from the controller to the host.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum DeviceMessage {
    /// Reply to a host message (variant index 0).
    Status(Status),
}

/// Why a frame could not be encoded or decoded.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FrameError {
    /// The output buffer is too small (encode) or the frame exceeds the
    /// decoder's buffer (decode; bytes up to the next delimiter are dropped).
    TooLong,
    /// The COBS encoding is invalid.
    Cobs,
    /// The CRC does not match.
    Crc,
    /// The payload is not a valid message (unknown variant, truncated).
    Payload,
}

impl core::fmt::Display for FrameError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.write_str(match self {
            FrameError::TooLong => "frame too long",
            FrameError::Cobs => "bad COBS encoding",
            FrameError::Crc => "CRC mismatch",
            FrameError::Payload => "undecodable payload",
        })
    }
}

impl crate::Error for FrameError {
    fn kind(&self) -> crate::ErrorKind {
        match self {
            FrameError::TooLong => crate::ErrorKind::InvalidInput,
            _ => crate::ErrorKind::InvalidData,
        }
    }
}

/// Encodes `msg` as one frame (including the trailing `0x00`) into `out`;
/// returns the frame length in bytes.
pub fn encode_frame<T: Serialize>(msg: &T, out: &mut [u8]) -> Result<usize, FrameError> {
    let mut raw = [0u8; MAX_PAYLOAD + 4];
    let n = postcard::to_slice(msg, &mut raw[..MAX_PAYLOAD])
        .map_err(|_| FrameError::TooLong)?
        .len();
    let crc = CRC32.checksum(&raw[..n]);
    raw[n..n + 4].copy_from_slice(&crc.to_le_bytes());
    let m = cobs::try_encode(&raw[..n + 4], out).map_err(|_| FrameError::TooLong)?;
    if m >= out.len() {
        return Err(FrameError::TooLong);
    }
    out[m] = 0;
    Ok(m + 1)
}

/// Decodes one frame body (the bytes between delimiters, without the `0x00`)
/// in place.
pub fn decode_frame<T: DeserializeOwned>(body: &mut [u8]) -> Result<T, FrameError> {
    let n = cobs::decode_in_place(body).map_err(|_| FrameError::Cobs)?;
    if n < 5 {
        return Err(FrameError::Cobs);
    }
    let (payload, crc) = body[..n].split_at(n - 4);
    let want = u32::from_le_bytes([crc[0], crc[1], crc[2], crc[3]]);
    if CRC32.checksum(payload) != want {
        return Err(FrameError::Crc);
    }
    postcard::from_bytes(payload).map_err(|_| FrameError::Payload)
}

/// Reassembles frames from a byte stream with a fixed buffer of `N` bytes.
///
/// Bytes are fed one at a time; a `0x00` ends a frame. Empty frames (repeated
/// delimiters, used to resynchronise) are skipped silently.
#[derive(Debug, Clone)]
pub struct FrameDecoder<const N: usize = MAX_FRAME> {
    buf: [u8; N],
    len: usize,
    overflow: bool,
}

impl<const N: usize> Default for FrameDecoder<N> {
    fn default() -> Self {
        Self::new()
    }
}

impl<const N: usize> FrameDecoder<N> {
    /// An empty decoder.
    pub const fn new() -> Self {
        FrameDecoder {
            buf: [0; N],
            len: 0,
            overflow: false,
        }
    }

    /// Discards a partly received frame.
    pub fn reset(&mut self) {
        self.len = 0;
        self.overflow = false;
    }

    /// Feeds one byte; returns a message or an error when a frame ends.
    pub fn feed<T: DeserializeOwned>(&mut self, byte: u8) -> Option<Result<T, FrameError>> {
        if byte != 0 {
            if self.len < N {
                self.buf[self.len] = byte;
                self.len += 1;
            } else {
                self.overflow = true;
            }
            return None;
        }
        let (len, overflow) = (self.len, self.overflow);
        self.reset();
        if overflow {
            return Some(Err(FrameError::TooLong));
        }
        if len == 0 {
            return None;
        }
        Some(decode_frame(&mut self.buf[..len]))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn roundtrip<T: Serialize + DeserializeOwned + PartialEq + core::fmt::Debug>(m: T) {
        let mut buf = [0u8; MAX_FRAME];
        let n = encode_frame(&m, &mut buf).unwrap();
        assert_eq!(buf[n - 1], 0);
        assert!(buf[..n - 1].iter().all(|&b| b != 0));
        let mut d = FrameDecoder::<MAX_FRAME>::new();
        let mut got = None;
        for &b in &buf[..n] {
            if let Some(r) = d.feed::<T>(b) {
                got = Some(r.unwrap());
            }
        }
        assert_eq!(got.unwrap(), m);
    }

    #[test]
    fn crc_is_zlib_crc32() {
        assert_eq!(CRC32.checksum(b"123456789"), 0xCBF4_3926);
    }

    #[test]
    fn messages_round_trip() {
        roundtrip(HostMessage::Wheels(WheelCommand {
            seq: u32::MAX,
            ttl_ms: u16::MAX,
            left: -10_000,
            right: 10_000,
        }));
        roundtrip(HostMessage::Stop { seq: 7 });
        roundtrip(HostMessage::Heartbeat { seq: 0 });
        roundtrip(DeviceMessage::Status(Status {
            ack_seq: u32::MAX,
            faults: Faults(u16::MAX),
            battery_mv: u16::MAX,
            left: i16::MIN,
            right: i16::MAX,
            rx_errors: u16::MAX,
            protocol: u8::MAX,
        }));
    }

    #[test]
    fn documented_example_frame() {
        // The example in docs/serial-protocol.md; keep the two in step.
        let m = HostMessage::Wheels(WheelCommand {
            seq: 1,
            ttl_ms: 250,
            left: 5000,
            right: -5000,
        });
        let mut raw = [0u8; MAX_PAYLOAD];
        let p = postcard::to_slice(&m, &mut raw).unwrap();
        assert_eq!(p, &[0x00, 0x01, 0xfa, 0x01, 0x90, 0x4e, 0x8f, 0x4e]);
        let mut buf = [0u8; MAX_FRAME];
        let n = encode_frame(&m, &mut buf).unwrap();
        let crc = CRC32.checksum(p).to_le_bytes();
        let mut expect = [0u8; 16];
        let k = cobs::encode(
            &[
                p[0], p[1], p[2], p[3], p[4], p[5], p[6], p[7], crc[0], crc[1], crc[2], crc[3],
            ],
            &mut expect,
        );
        assert_eq!(&buf[..n - 1], &expect[..k]);
        assert_eq!(
            &buf[..n],
            &[0x01, 0x0c, 0x01, 0xfa, 0x01, 0x90, 0x4e, 0x8f, 0x4e, 0x6f, 0x6e, 0x07, 0xa0, 0x00]
        );
    }

    #[test]
    fn corrupted_frames_are_rejected_and_stream_resyncs() {
        let m = HostMessage::Stop { seq: 42 };
        let mut buf = [0u8; MAX_FRAME];
        let n = encode_frame(&m, &mut buf).unwrap();
        let mut d = FrameDecoder::<MAX_FRAME>::new();
        // Flip one bit in every position: each must fail, never decode wrong.
        for i in 0..n - 1 {
            let mut bad = buf;
            bad[i] ^= 0x04;
            if bad[i] == 0 {
                bad[i] = 0x80;
            }
            let mut res = None;
            for &b in &bad[..n] {
                if let Some(r) = d.feed::<HostMessage>(b) {
                    res = Some(r);
                }
            }
            // A flip may split the frame at a new zero; what arrives last
            // must be an error, not a message.
            assert!(
                res.map(|r| r.is_err()).unwrap_or(true),
                "flip at {i} decoded"
            );
            d.reset();
        }
        // Garbage then a good frame: the good one still decodes.
        let mut got = 0;
        for &b in [0x55u8, 0x13, 0x00].iter().chain(buf[..n].iter()) {
            if let Some(Ok(HostMessage::Stop { seq: 42 })) = d.feed::<HostMessage>(b) {
                got += 1;
            }
        }
        assert_eq!(got, 1);
    }

    #[test]
    fn overlong_frame_is_dropped() {
        let mut d = FrameDecoder::<8>::new();
        for _ in 0..20 {
            assert!(d.feed::<HostMessage>(0x11).is_none());
        }
        assert_eq!(d.feed::<HostMessage>(0), Some(Err(FrameError::TooLong)));
    }

    #[test]
    fn fractions_clamp_and_round() {
        assert_eq!(fraction_to_units(2.0), 10_000);
        assert_eq!(fraction_to_units(-0.5), -5_000);
        assert_eq!(fraction_to_units(f32::NAN), 0);
        assert_eq!(units_to_fraction(-10_000), -1.0);
    }
}
