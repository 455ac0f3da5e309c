//! The frame every dcoach file shares (`no_std`): an 8-byte magic naming
//! the format, a little-endian `u16` format version, the contents, and a
//! CRC-32 over every byte before it. The model file, the checkpoint and
//! the session log each declare a [`Format`] and check their frame here,
//! with one CRC definition and one error type, [`FrameError`]; each says
//! what its own contents mean.

use core::fmt;

/// The CRC-32 of every dcoach file and record (ISO-HDLC, as zlib; the
/// serial link's is the same, `dcoach_hw::protocol::CRC32`).
pub const CRC32: crc::Crc<u32> = crc::Crc::<u32>::new(&crc::CRC_32_ISO_HDLC);

/// A file format: the magic that names it and the versions this build reads.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Format {
    /// The first 8 bytes of every file of the format.
    pub magic: [u8; 8],
    /// What a file of the format is called in messages ("model file").
    pub name: &'static str,
    /// What to do about a damaged or truncated file, for the messages.
    pub damaged_fix: &'static str,
    /// The oldest version this build reads.
    pub oldest: u16,
    /// The version this build writes (and the newest it reads).
    pub newest: u16,
}

/// Why a file's frame was refused (or could not be written).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FrameError {
    /// The output buffer cannot hold the file.
    BufferTooSmall {
        /// Bytes needed.
        needed: usize,
    },
    /// Fewer bytes than the header or the declared contents need.
    Truncated {
        /// Bytes the file should have.
        expected: usize,
        /// Bytes it has.
        found: usize,
    },
    /// More bytes than the header declares.
    TrailingBytes {
        /// Bytes the file should have.
        expected: usize,
        /// Bytes it has.
        found: usize,
    },
    /// Not a file of this format.
    BadMagic,
    /// A format version this build does not read.
    UnsupportedVersion {
        /// Version in the file.
        found: u16,
    },
    /// Contents do not match the checksum: the file is damaged.
    Checksum {
        /// CRC stored in the file.
        stored: u32,
        /// CRC of the contents.
        computed: u32,
    },
}

/// A [`FrameError`] of a file of a [`Format`], displayed: its message names
/// the file and the fix.
#[derive(Debug, Clone, Copy)]
pub struct Described<'a>(pub FrameError, pub &'a Format);

impl FrameError {
    /// The error as a message about a file of `format`.
    pub fn of(self, format: &Format) -> Described<'_> {
        Described(self, format)
    }
}

impl fmt::Display for Described<'_> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let Described(e, format) = *self;
        let (name, fix) = (format.name, format.damaged_fix);
        match e {
            FrameError::BufferTooSmall { needed } => {
                write!(f, "output buffer too small for the {name}: {needed} bytes needed")
            }
            FrameError::Truncated { expected, found } => write!(
                f,
                "{name} truncated: {found} bytes, expected {expected}; {fix}"
            ),
            FrameError::TrailingBytes { expected, found } => write!(
                f,
                "{name} has trailing bytes: {found} bytes, expected {expected}; it is not a single {name}"
            ),
            FrameError::BadMagic => write!(
                f,
                "not a dcoach {name} (bad magic); pass a file written by dcoach"
            ),
            FrameError::UnsupportedVersion { found } => {
                if format.oldest == format.newest {
                    write!(f, "{name} format version {found} is not supported (this build reads version {}); use a matching dcoach", format.newest)
                } else {
                    write!(f, "{name} format version {found} is not supported (this build reads versions {} to {}); use a matching dcoach", format.oldest, format.newest)
                }
            }
            FrameError::Checksum { stored, computed } => write!(
                f,
                "{name} is damaged: checksum {computed:08x} does not match stored {stored:08x}; {fix}"
            ),
        }
    }
}

/// The little-endian `u32` at `at`.
pub fn u32_at(b: &[u8], at: usize) -> u32 {
    u32::from_le_bytes([b[at], b[at + 1], b[at + 2], b[at + 3]])
}

impl Format {
    /// Writes the magic and [`Format::newest`] into `out[..10]`.
    pub fn put_header(&self, out: &mut [u8]) {
        out[..8].copy_from_slice(&self.magic);
        out[8..10].copy_from_slice(&self.newest.to_le_bytes());
    }

    /// The version of the file `bytes`: its magic first (another kind of
    /// file says so whatever its length), then at least `header` bytes,
    /// then a version this build reads.
    pub fn version(&self, bytes: &[u8], header: usize) -> Result<u16, FrameError> {
        if bytes.len() >= 8 && bytes[..8] != self.magic {
            return Err(FrameError::BadMagic);
        }
        if bytes.len() < header.max(10) {
            return Err(FrameError::Truncated {
                expected: header.max(10),
                found: bytes.len(),
            });
        }
        let version = u16::from_le_bytes([bytes[8], bytes[9]]);
        if !(self.oldest..=self.newest).contains(&version) {
            return Err(FrameError::UnsupportedVersion { found: version });
        }
        Ok(version)
    }

    /// Checks that `bytes` is exactly `expected` long and that its last 4
    /// bytes are the CRC-32 of the rest.
    pub fn check_sealed(&self, bytes: &[u8], expected: usize) -> Result<(), FrameError> {
        if bytes.len() < expected {
            return Err(FrameError::Truncated {
                expected,
                found: bytes.len(),
            });
        }
        if bytes.len() > expected {
            return Err(FrameError::TrailingBytes {
                expected,
                found: bytes.len(),
            });
        }
        let stored = u32_at(bytes, expected - 4);
        let computed = CRC32.checksum(&bytes[..expected - 4]);
        if stored != computed {
            return Err(FrameError::Checksum { stored, computed });
        }
        Ok(())
    }
}

/// Writes the CRC-32 of `out[..end]` at `out[end..end + 4]`; returns `end + 4`.
pub fn seal(out: &mut [u8], end: usize) -> usize {
    let crc = CRC32.checksum(&out[..end]);
    out[end..end + 4].copy_from_slice(&crc.to_le_bytes());
    end + 4
}

#[cfg(test)]
mod tests {
    use super::*;

    const F: Format = Format {
        magic: *b"DCOACHTS",
        name: "test file",
        damaged_fix: "write it again",
        oldest: 2,
        newest: 3,
    };

    #[test]
    fn a_sealed_file_checks_and_each_damage_is_named() {
        let mut b = [0u8; 16];
        F.put_header(&mut b);
        b[10] = 7;
        let n = seal(&mut b, 12);
        assert_eq!(n, 16);
        assert_eq!(F.version(&b, 12), Ok(3));
        assert_eq!(F.check_sealed(&b, 16), Ok(()));
        let mut d = b;
        d[10] = 8;
        assert!(matches!(
            F.check_sealed(&d, 16),
            Err(FrameError::Checksum { .. })
        ));
        assert_eq!(
            F.check_sealed(&b[..15], 16),
            Err(FrameError::Truncated {
                expected: 16,
                found: 15
            })
        );
        let mut m = b;
        m[0] = b'X';
        assert_eq!(F.version(&m, 12), Err(FrameError::BadMagic));
        let mut v = b;
        v[8] = 1;
        assert_eq!(
            F.version(&v, 12),
            Err(FrameError::UnsupportedVersion { found: 1 })
        );
        let msg = FrameError::Checksum {
            stored: 1,
            computed: 2,
        }
        .of(&F)
        .to_string();
        assert!(
            msg.starts_with("test file is damaged: checksum 00000002")
                && msg.ends_with("write it again"),
            "{msg}"
        );
        assert_eq!(
            F.version(&b[..5], 12),
            Err(FrameError::Truncated {
                expected: 12,
                found: 5
            })
        );
    }
}
