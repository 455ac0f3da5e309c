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
