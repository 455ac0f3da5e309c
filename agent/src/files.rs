//! Files and fingerprints below every run: the atomic write that never
//! leaves a half-written file, and the SHA-256 of weights that runs,
//! replays and tests compare (feature `std`).

use sha2::{Digest, Sha256};
use std::path::PathBuf;

/// Writes `bytes` to `path` atomically: temporary file, fsync, rename, fsync
/// of the directory. On failure (a full disk, say) the temporary file is
/// removed and `path` is as it was.
pub fn write_atomic(path: &std::path::Path, bytes: &[u8]) -> std::io::Result<()> {
    let dir = match path.parent() {
        Some(d) if !d.as_os_str().is_empty() => d.to_path_buf(),
        _ => PathBuf::from("."),
    };
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    let tmp = dir.join(format!(".{name}.tmp{}", std::process::id()));
    let written = (|| {
        use std::io::Write;
        let mut f = std::fs::File::create(&tmp)?;
        f.write_all(bytes)?;
        f.sync_all()?;
        drop(f);
        std::fs::rename(&tmp, path)
    })();
    if let Err(e) = written {
        // A partial temporary file would keep a full disk full.
        let _ = std::fs::remove_file(&tmp);
        return Err(e);
    }
    if let Ok(d) = std::fs::File::open(&dir) {
        let _ = d.sync_all();
    }
    Ok(())
}

/// The largest model, encoder, policy bundle or checkpoint file dcoach
/// reads, bytes (the largest it writes is a few tens of MB).
pub const MAX_MODEL_BYTES: u64 = 256 << 20;
/// The largest session-log segment dcoach reads, bytes (`--log-max-mb`
/// is held below it).
pub const MAX_LOG_SEGMENT_BYTES: u64 = 1 << 30;
/// The largest text file (settings, calibration, summary) dcoach reads, bytes.
pub const MAX_TEXT_BYTES: u64 = 16 << 20;

/// Reads the file at `path`, refusing one of more than `max` bytes before
/// holding more than that in memory: a character device that never ends
/// (`/dev/zero`) or a wrong file cannot fill the memory.
pub fn read_bounded(path: &std::path::Path, max: u64) -> std::io::Result<Vec<u8>> {
    use std::io::Read;
    let f = std::fs::File::open(path)?;
    let hint = f.metadata().map_or(0, |m| m.len()).min(max);
    let mut v = Vec::with_capacity(hint as usize);
    f.take(max + 1).read_to_end(&mut v)?;
    if v.len() as u64 > max {
        return Err(std::io::Error::new(
            std::io::ErrorKind::InvalidData,
            format!(
                "more than {} MiB, the most dcoach reads of such a file (a device or the wrong file?)",
                max >> 20
            ),
        ));
    }
    Ok(v)
}

/// [`read_bounded`] as UTF-8 text.
pub fn read_text_bounded(path: &std::path::Path, max: u64) -> std::io::Result<String> {
    String::from_utf8(read_bounded(path, max)?)
        .map_err(|_| std::io::Error::new(std::io::ErrorKind::InvalidData, "not UTF-8 text"))
}

/// SHA-256 of a parameter slice (little-endian f32), hex.
pub fn params_sha256(params: &[f32]) -> String {
    sha256_hex([params])
}

/// SHA-256 of the weights of every head in use, the learner's own first
/// (for one head, [`params_sha256`] of its policy).
pub fn learner_sha256<
    const S: usize,
    const H1: usize,
    const H2: usize,
    const A: usize,
    const K: usize,
    const X: usize,
>(
    learner: &crate::learner::Learner<S, H1, H2, A, K, X>,
) -> String {
    sha256_hex(learner.policies().map(|p| p.params()))
}

/// Lowercase hex SHA-256 of the little-endian bytes of `parts`, one after another.
fn sha256_hex<'a>(parts: impl IntoIterator<Item = &'a [f32]>) -> String {
    let mut h = Sha256::new();
    for p in parts.into_iter().flatten() {
        h.update(p.to_le_bytes());
    }
    h.finalize().iter().map(|b| format!("{b:02x}")).collect()
}
