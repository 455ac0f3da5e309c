//! The versioned model file: magic, format version, kind, the network's
//! shape descriptor, parameters, CRC-32.
//!
//! Layout (all integers little-endian):
//! ```text
//! offset size  field
//! 0      8     magic  b"DCOACHMD"
//! 8      2     format version (currently 1)
//! 10     1     kind (1 policy, 2 encoder, 4 deployment record; 3 unused)
//! 11     1     number of shape entries n (<= 16)
//! 12     4*n   shape entries (u32): the layer widths, e.g. 4,64,64,1
//! ..     4     parameter count P (u32)
//! ..     4*P   parameters (f32)
//! ..     4     CRC-32 (ISO-HDLC, as zlib) of every byte before it
//! ```
//! Loading checks, in order: length for the header, magic, version, the
//! total length, the checksum (a damaged file), then the shape against the
//! build's (a file of another preset), so each failure says what it is.
//!
//! An encoder file (kind 2) has the descriptor `64,64,1,3,16,8,4` (input
//! height, width, channels, kernel side, filters per layer) and its
//! parameters layer by layer, kernel in HWIO order then biases (see
//! [`crate::encoder`]). A *pixel policy* (what `--save` writes for a world
//! seen through a camera) is a bundle: the encoder file immediately followed
//! by the policy file, each complete with its own checksum, then one more
//! policy file per extra head of an ensemble (driven as the mean of the
//! heads' outputs), and for a policy to be driven made left–right symmetric
//! a last file, a *deployment record* (kind 4, descriptor `1`, no
//! parameters; see [`Deployment`]). A bundle without the record is driven as
//! the network alone, so bundles written before the record existed read as
//! they did.

use crate::frame::{u32_at, Format, FrameError};
use core::fmt;

/// The file's first eight bytes.
pub const MAGIC: [u8; 8] = *b"DCOACHMD";
/// The format version this build writes and reads.
pub const FORMAT_VERSION: u16 = 1;
/// Most shape entries a descriptor holds.
pub const MAX_SHAPE: usize = 8;

/// The model file's frame ([`crate::frame`]).
pub const FORMAT: Format = Format {
    magic: MAGIC,
    name: "model file",
    damaged_fix: "copy the file again from its source, or restore it from a backup",
    oldest: FORMAT_VERSION,
    newest: FORMAT_VERSION,
};

/// What a model file holds.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[repr(u8)]
pub enum ModelKind {
    /// A policy network (tanh MLP).
    Policy = 1,
    /// A frozen convolutional encoder.
    Encoder = 2,
    /// How a pixel policy is driven ([`Deployment`]); descriptor = its code.
    Deployment = 4,
    /// What an encoder was trained on ([`TrainedFor`]); descriptor = its code.
    TrainedFor = 8,
}

/// The frames an encoder was trained on: each world turns its camera into
/// the encoder's 64×64 gray input its own way, so an encoder serves the
/// world it was trained for only. Recorded after the encoder in its file.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum TrainedFor {
    /// Car Racing: 96×96 RGB frames to 64×64 gray (`rgb96::preprocess`).
    CarRacing = 1,
    /// The Duckiebot's camera or the lane simulator: gray frames box-averaged
    /// to 64×64 (`duckie::preprocess_gray`).
    Duckie = 2,
}

impl TrainedFor {
    /// The world's name on the command line.
    pub fn name(self) -> &'static str {
        match self {
            TrainedFor::CarRacing => "car-racing",
            TrainedFor::Duckie => "duckie",
        }
    }
    /// The world named `s` (`car-racing`, `duckie`).
    pub fn parse(s: &str) -> Option<Self> {
        match s {
            "car-racing" => Some(TrainedFor::CarRacing),
            "duckie" => Some(TrainedFor::Duckie),
            _ => None,
        }
    }
    /// What the frames were, in words.
    pub fn frames(self) -> &'static str {
        match self {
            TrainedFor::CarRacing => "Car Racing frames (96x96 RGB to 64x64 gray)",
            TrainedFor::Duckie => "Duckie camera frames (gray, box-averaged to 64x64)",
        }
    }
    /// The world of the record's code.
    pub fn from_code(c: u32) -> Option<Self> {
        match c {
            1 => Some(TrainedFor::CarRacing),
            2 => Some(TrainedFor::Duckie),
            _ => None,
        }
    }
    /// The record's shape.
    pub fn shape(self) -> Shape {
        Shape::new(ModelKind::TrainedFor, &[self as u32])
    }
}

/// How a pixel-policy bundle's head is driven after teaching.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Deployment {
    /// The network's action on the view (no record in the bundle).
    #[default]
    Alone,
    /// Made left–right symmetric: the mean of the action on the view and the
    /// mirrored action on the mirrored view (Car Racing's mirror; record code 1).
    Symmetric,
}

impl Deployment {
    /// The record's code (its one descriptor entry).
    pub fn code(self) -> u32 {
        match self {
            Deployment::Alone => 0,
            Deployment::Symmetric => 1,
        }
    }
    /// The deployment of `code`, if this build knows it.
    pub fn from_code(code: u32) -> Option<Self> {
        match code {
            0 => Some(Deployment::Alone),
            1 => Some(Deployment::Symmetric),
            _ => None,
        }
    }
    /// Bytes the bundle's deployment record takes (0 for [`Deployment::Alone`]).
    pub fn record_len(self) -> usize {
        match self {
            Deployment::Alone => 0,
            _ => Shape::new(ModelKind::Deployment, &[self.code()]).file_len(0),
        }
    }
}

impl ModelKind {
    fn from_u8(v: u8) -> Option<Self> {
        match v {
            1 => Some(ModelKind::Policy),
            2 => Some(ModelKind::Encoder),
            4 => Some(ModelKind::Deployment),
            8 => Some(ModelKind::TrainedFor),
            _ => None,
        }
    }
}

/// A network's shape descriptor: kind plus up to 8 widths.
#[derive(Clone, Copy, PartialEq, Eq)]
pub struct Shape {
    /// What the file holds.
    pub kind: ModelKind,
    len: u8,
    dims: [u32; MAX_SHAPE],
}

impl Shape {
    /// A descriptor from `dims` (at most [`MAX_SHAPE`]).
    pub fn new(kind: ModelKind, dims: &[u32]) -> Self {
        assert!(dims.len() <= MAX_SHAPE);
        let mut d = [0u32; MAX_SHAPE];
        d[..dims.len()].copy_from_slice(dims);
        Shape {
            kind,
            len: dims.len() as u8,
            dims: d,
        }
    }
    /// The widths.
    pub fn dims(&self) -> &[u32] {
        &self.dims[..self.len as usize]
    }
    /// Bytes a file of this shape with `params` parameters occupies.
    pub fn file_len(&self, params: usize) -> usize {
        12 + 4 * self.len as usize + 4 + 4 * params + 4
    }
}

impl fmt::Debug for Shape {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        fmt::Display::fmt(self, f)
    }
}

impl fmt::Display for Shape {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let k = match self.kind {
            ModelKind::Policy => "policy",
            ModelKind::Encoder => "encoder",
            ModelKind::Deployment => "deployment",
            ModelKind::TrainedFor => "trained-for",
        };
        write!(f, "{k} ")?;
        for (i, d) in self.dims().iter().enumerate() {
            if i > 0 {
                write!(f, "-")?;
            }
            write!(f, "{d}")?;
        }
        Ok(())
    }
}

/// Why a model file was refused.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ModelError {
    /// The file's frame: its length, magic, version or checksum.
    Frame(FrameError),
    /// Header fields out of range (unknown kind, shape too long).
    BadHeader,
    /// A valid file for another network shape.
    ShapeMismatch {
        /// Shape in the file.
        file: Shape,
        /// Shape this build uses.
        expected: Shape,
    },
    /// A deployment record of a kind this build does not know.
    UnknownDeployment {
        /// Code in the record.
        code: u32,
    },
    /// A valid file whose weights are NaN or infinite (a diverged training).
    NotFinite {
        /// The file's shape.
        file: Shape,
        /// The first such weight.
        index: usize,
        /// How many there are.
        count: usize,
    },
    /// An encoder trained for another world than the reader's.
    TrainedForOther {
        /// What the file records.
        file: TrainedFor,
        /// What the reader needs.
        expected: TrainedFor,
    },
    /// A bundle claiming more heads than any dcoach writes.
    TooManyHeads {
        /// [`MAX_BUNDLE_HEADS`].
        max: usize,
    },
    /// A whole model file (an encoder alone, a plain policy) given where a
    /// pixel-policy bundle is read.
    NotABundle {
        /// The file's shape.
        file: Shape,
    },
    /// A bundle with another number of heads than the reader takes.
    HeadCount {
        /// Policy heads in the bundle.
        found: usize,
        /// Heads the reader takes.
        expected: usize,
    },
}

impl From<FrameError> for ModelError {
    fn from(e: FrameError) -> Self {
        ModelError::Frame(e)
    }
}

impl fmt::Display for ModelError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            ModelError::Frame(e) => fmt::Display::fmt(&e.of(&FORMAT), f),
            ModelError::BadHeader => write!(f, "model file header is invalid (unknown kind or shape); the file is damaged"),
            ModelError::ShapeMismatch { file, expected } => write!(
                f,
                "model shape mismatch: the file holds {file} but this build expects {expected}; use a model trained for this preset"
            ),
            ModelError::UnknownDeployment { code } => write!(
                f,
                "the bundle's deployment record has code {code}, which this build does not know (0 network alone, 1 symmetric); use a matching dcoach"
            ),
            ModelError::NotFinite { file, index, count } => write!(
                f,
                "the {file} holds {count} NaN or infinite weights (the first is number {index}): its training diverged or its input held NaN; train it again"
            ),
            ModelError::TrainedForOther { file, expected } => write!(
                f,
                "the encoder was trained on {} but this run needs one trained on {}; pass the {} encoder (models/encoder-{}.dcm) or train one with `dcoach train-encoder --for {}`",
                file.frames(),
                expected.frames(),
                expected.name(),
                expected.name(),
                expected.name()
            ),
            ModelError::TooManyHeads { max } => write!(
                f,
                "the bundle holds more than {max} policy heads, more than any dcoach writes; the file is damaged or not a dcoach bundle"
            ),
            ModelError::NotABundle { file } => write!(
                f,
                "the file is a whole model of its own ({file}), not a pixel-policy bundle (an encoder followed by policy heads, as a desk run's --save writes); {}",
                match file.kind {
                    ModelKind::Encoder => "an encoder goes under paths.encoder / --encoder",
                    _ => "a plain policy drives a state world (Cart-Pole), not a camera",
                }
            ),
            ModelError::HeadCount { found, expected } => write!(
                f,
                "the bundle holds {found} policy heads but this reader takes {expected}; drive it with a tool that reads ensembles (dcoach eval)"
            ),
        }
    }
}

/// Writes `params` with `shape` into `out`; returns the bytes written.
pub fn write_model(shape: &Shape, params: &[f32], out: &mut [u8]) -> Result<usize, ModelError> {
    let needed = shape.file_len(params.len());
    if out.len() < needed {
        return Err(ModelError::Frame(FrameError::BufferTooSmall { needed }));
    }
    let mut w = 0usize;
    let mut put = |bytes: &[u8]| {
        out[w..w + bytes.len()].copy_from_slice(bytes);
        w += bytes.len();
    };
    put(&MAGIC);
    put(&FORMAT_VERSION.to_le_bytes());
    put(&[shape.kind as u8, shape.len]);
    for d in shape.dims() {
        put(&d.to_le_bytes());
    }
    put(&(params.len() as u32).to_le_bytes());
    for p in params {
        put(&p.to_le_bytes());
    }
    Ok(crate::frame::seal(out, w))
}

/// Checks a model file's first 12 bytes: length, magic, version, kind.
fn check_prelude(bytes: &[u8]) -> Result<ModelKind, ModelError> {
    FORMAT.version(bytes, 12)?;
    ModelKind::from_u8(bytes[10]).ok_or(ModelError::BadHeader)
}

/// Reads the shape descriptor of a model file after checking magic, version,
/// length and checksum.
pub fn read_shape(bytes: &[u8]) -> Result<Shape, ModelError> {
    let kind = check_prelude(bytes)?;
    let n = bytes[11] as usize;
    if n > MAX_SHAPE {
        return Err(ModelError::BadHeader);
    }
    let head = 12 + 4 * n + 4;
    if bytes.len() < head {
        return Err(ModelError::Frame(FrameError::Truncated {
            expected: head,
            found: bytes.len(),
        }));
    }
    let mut dims = [0u32; MAX_SHAPE];
    for (i, d) in dims.iter_mut().enumerate().take(n) {
        *d = u32_at(bytes, 12 + 4 * i);
    }
    let count = u32_at(bytes, 12 + 4 * n) as usize;
    let shape = Shape {
        kind,
        len: n as u8,
        dims,
    };
    let expected = shape.file_len(count);
    FORMAT.check_sealed(bytes, expected)?;
    Ok(shape)
}

/// Reads a model file into `params`, refusing any file that is damaged or of
/// another shape than `expected`.
pub fn read_model(bytes: &[u8], expected: &Shape, params: &mut [f32]) -> Result<(), ModelError> {
    let shape = read_shape(bytes)?;
    let count = u32_at(bytes, 12 + 4 * shape.len as usize) as usize;
    if shape != *expected || count != params.len() {
        return Err(ModelError::ShapeMismatch {
            file: shape,
            expected: *expected,
        });
    }
    let base = 12 + 4 * shape.len as usize + 4;
    for (i, p) in params.iter_mut().enumerate() {
        *p = f32::from_le_bytes(
            bytes[base + 4 * i..base + 4 * i + 4]
                .try_into()
                .unwrap_or([0; 4]),
        );
    }
    // A sealed file of NaN or infinite weights (a diverged training) would
    // drive the motors with NaN.
    if let Some(index) = params.iter().position(|p| !p.is_finite()) {
        let count = params.iter().filter(|p| !p.is_finite()).count();
        params.fill(0.0);
        return Err(ModelError::NotFinite {
            file: shape,
            index,
            count,
        });
    }
    Ok(())
}

/// Writes an encoder file: the encoder's model file, then the record of what
/// it was trained for; returns the bytes written
/// (`shape.file_len(params.len()) + ENCODER_RECORD_LEN`).
pub fn write_encoder(
    shape: &Shape,
    params: &[f32],
    trained: TrainedFor,
    out: &mut [u8],
) -> Result<usize, ModelError> {
    let n = write_model(shape, params, out)?;
    Ok(n + write_model(&trained.shape(), &[], &mut out[n..])?)
}

/// Bytes of the trained-for record after an encoder.
pub const ENCODER_RECORD_LEN: usize = 24;

/// Reads an encoder file into `params` (as [`read_model`] does) and returns
/// what it records having been trained for (`None`: a file written before
/// dcoach recorded it).
pub fn read_encoder(
    bytes: &[u8],
    expected: &Shape,
    params: &mut [f32],
) -> Result<Option<TrainedFor>, ModelError> {
    let n = whole_part(bytes)?;
    read_model(&bytes[..n], expected, params)?;
    let rest = &bytes[n..];
    if rest.is_empty() {
        return Ok(None);
    }
    let shape = read_shape(rest)?;
    match (shape.kind, shape.dims()) {
        (ModelKind::TrainedFor, [code]) => TrainedFor::from_code(*code)
            .map(Some)
            .ok_or(ModelError::BadHeader),
        _ => Err(ModelError::ShapeMismatch {
            file: shape,
            expected: TrainedFor::Duckie.shape(),
        }),
    }
}

/// Total length the model file at the start of `bytes` declares (header
/// checked for magic, version and kind; contents not yet checked).
pub fn declared_len(bytes: &[u8]) -> Result<usize, ModelError> {
    check_prelude(bytes)?;
    let n = bytes[11] as usize;
    if n > MAX_SHAPE {
        return Err(ModelError::BadHeader);
    }
    let head = 12 + 4 * n + 4;
    if bytes.len() < head {
        return Err(ModelError::Frame(FrameError::Truncated {
            expected: head,
            found: bytes.len(),
        }));
    }
    let count = u32_at(bytes, 12 + 4 * n) as usize;
    Ok(head + 4 * count + 4)
}

/// Writes a pixel-policy bundle (encoder file, one policy file per head,
/// and the deployment record unless [`Deployment::Alone`]) into `out`;
/// returns the bytes written.
pub fn write_bundle(
    enc_shape: &Shape,
    enc_params: &[f32],
    pol_shape: &Shape,
    heads: &[&[f32]],
    deployment: Deployment,
    out: &mut [u8],
) -> Result<usize, ModelError> {
    let per_head = heads.first().map_or(0, |h| h.len());
    let needed = bundle_len(
        enc_shape,
        enc_params.len(),
        pol_shape,
        per_head,
        heads.len(),
        deployment,
    );
    if out.len() < needed {
        return Err(ModelError::Frame(FrameError::BufferTooSmall { needed }));
    }
    let mut n = write_model(enc_shape, enc_params, out)?;
    for h in heads {
        n += write_model(pol_shape, h, &mut out[n..])?;
    }
    if deployment != Deployment::Alone {
        n += write_model(
            &Shape::new(ModelKind::Deployment, &[deployment.code()]),
            &[],
            &mut out[n..],
        )?;
    }
    Ok(n)
}

/// Bytes of a pixel-policy bundle with these shapes, parameter counts
/// (`pol_params` per head), heads and deployment.
pub fn bundle_len(
    enc_shape: &Shape,
    enc_params: usize,
    pol_shape: &Shape,
    pol_params: usize,
    heads: usize,
    deployment: Deployment,
) -> usize {
    enc_shape.file_len(enc_params)
        + heads * pol_shape.file_len(pol_params)
        + deployment.record_len()
}

/// The most policy heads a bundle may hold (dcoach writes up to 3).
pub const MAX_BUNDLE_HEADS: usize = 8;

/// The length of the whole, checksummed model file at the start of `bytes`
/// (its declared length checked against the bytes there).
fn whole_part(bytes: &[u8]) -> Result<usize, ModelError> {
    let n = declared_len(bytes)?;
    if n > bytes.len() {
        return Err(ModelError::Frame(FrameError::Truncated {
            expected: n,
            found: bytes.len(),
        }));
    }
    read_shape(&bytes[..n])?;
    Ok(n)
}

/// The length of a pixel-policy bundle's encoder part and the shape of the
/// part after it; [`ModelError::NotABundle`] for a whole model of its own
/// (a plain policy, or an encoder alone, with or without its trained-for
/// record).
fn bundle_start(bytes: &[u8]) -> Result<(usize, Shape), ModelError> {
    let n = whole_part(bytes)?;
    let first = read_shape(&bytes[..n])?;
    let rest = &bytes[n..];
    if first.kind != ModelKind::Encoder || rest.is_empty() {
        return Err(ModelError::NotABundle { file: first });
    }
    let next = read_shape(&rest[..whole_part(rest)?])?;
    if next.kind == ModelKind::TrainedFor {
        return Err(ModelError::NotABundle { file: first });
    }
    Ok((n, next))
}

/// The shape of a pixel-policy bundle's first head (its input size first).
pub fn first_head_shape(bytes: &[u8]) -> Result<Shape, ModelError> {
    bundle_start(bytes).map(|(_, head)| head)
}

/// Policy heads in a pixel-policy bundle: the policy files after its
/// encoder, each checked whole (length, checksum) before a caller sizes
/// anything by the count, at most [`MAX_BUNDLE_HEADS`].
pub fn bundle_heads(bytes: &[u8]) -> Result<usize, ModelError> {
    let mut at = whole_part(bytes)?;
    let mut heads = 0;
    while at < bytes.len() && check_prelude(&bytes[at..])? == ModelKind::Policy {
        if heads == MAX_BUNDLE_HEADS {
            return Err(ModelError::TooManyHeads {
                max: MAX_BUNDLE_HEADS,
            });
        }
        at += whole_part(&bytes[at..])?;
        heads += 1;
    }
    Ok(heads)
}

/// Reads a pixel-policy bundle into the encoder's parameters and one
/// parameter slice per head (`heads.len()` must be the bundle's head count,
/// [`bundle_heads`]), refusing damaged parts or parts of another shape;
/// returns how the policy is to be driven (the network alone when the
/// bundle has no deployment record).
pub fn read_bundle(
    bytes: &[u8],
    enc_shape: &Shape,
    enc_params: &mut [f32],
    pol_shape: &Shape,
    heads: &mut [&mut [f32]],
) -> Result<Deployment, ModelError> {
    let found = bundle_heads(bytes)?;
    let (n, next) = bundle_start(bytes)?;
    read_model(&bytes[..n], enc_shape, enc_params)?;
    let mut rest = &bytes[n..];
    if found == 0 {
        // No policy file after the encoder: say what is there instead.
        return Err(ModelError::ShapeMismatch {
            file: next,
            expected: *pol_shape,
        });
    }
    if found != heads.len() {
        return Err(ModelError::HeadCount {
            found,
            expected: heads.len(),
        });
    }
    for h in heads.iter_mut() {
        let m = declared_len(rest)?.min(rest.len());
        read_model(&rest[..m], pol_shape, h)?;
        rest = &rest[m..];
    }
    let record = rest;
    if record.is_empty() {
        return Ok(Deployment::Alone);
    }
    let shape = read_shape(record)?;
    let count = u32_at(record, 12 + 4 * shape.len as usize);
    if shape.kind != ModelKind::Deployment || shape.dims().len() != 1 || count != 0 {
        return Err(ModelError::ShapeMismatch {
            file: shape,
            expected: Shape::new(ModelKind::Deployment, &[Deployment::Symmetric.code()]),
        });
    }
    let code = shape.dims()[0];
    Deployment::from_code(code).ok_or(ModelError::UnknownDeployment { code })
}
