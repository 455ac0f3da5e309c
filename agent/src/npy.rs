//! NumPy `.npy` files (format version 1.0) of little-endian `float32` in C
//! order: what `dcoach explore` and `dcoach-robot --record-frames` write and
//! `dcoach train-encoder` reads.
//! `numpy.load(FILE)` opens them as they are.
//!
//! Layout: magic `\x93NUMPY`, version 1.0, a little-endian u16 header length,
//! then an ASCII dict `{'descr': '<f4', 'fortran_order': False, 'shape': (..), }`
//! padded with spaces and a newline so the data starts on a 64-byte boundary,
//! then the values.

use std::io::{Read, Write};
use std::path::Path;

const MAGIC: &[u8; 6] = b"\x93NUMPY";

fn header(shape: &[usize]) -> Vec<u8> {
    let dims: Vec<String> = shape.iter().map(|d| d.to_string()).collect();
    let shape_txt = if dims.len() == 1 {
        format!("({},)", dims[0])
    } else {
        format!("({})", dims.join(", "))
    };
    let mut dict = format!("{{'descr': '<f4', 'fortran_order': False, 'shape': {shape_txt}, }}");
    let unpadded = MAGIC.len() + 2 + 2 + dict.len() + 1;
    let pad = (64 - unpadded % 64) % 64;
    dict.push_str(&" ".repeat(pad));
    dict.push('\n');
    let mut h = Vec::with_capacity(10 + dict.len());
    h.extend_from_slice(MAGIC);
    h.extend_from_slice(&[1, 0]);
    h.extend_from_slice(&(dict.len() as u16).to_le_bytes());
    h.extend_from_slice(dict.as_bytes());
    h
}

/// Streams an `.npy` of shape `(n, rest...)`, row by row; `finish` checks the
/// row count and syncs the file (written to a temporary name, then renamed).
pub struct NpyWriter {
    file: std::io::BufWriter<std::fs::File>,
    tmp: std::path::PathBuf,
    path: std::path::PathBuf,
    row: usize,
    rows: usize,
    written: usize,
}

impl NpyWriter {
    /// Creates `path` for `rows` rows of shape `row_shape`.
    pub fn create(path: &Path, rows: usize, row_shape: &[usize]) -> Result<Self, String> {
        let mut shape = vec![rows];
        shape.extend_from_slice(row_shape);
        let name = path
            .file_name()
            .map(|n| n.to_string_lossy().into_owned())
            .unwrap_or_default();
        let tmp = path.with_file_name(format!(".{name}.tmp{}", std::process::id()));
        let f = std::fs::File::create(&tmp).map_err(|e| format!("{}: {e}", tmp.display()))?;
        let mut file = std::io::BufWriter::new(f);
        file.write_all(&header(&shape))
            .map_err(|e| format!("{}: {e}", tmp.display()))?;
        Ok(NpyWriter {
            file,
            tmp,
            path: path.to_path_buf(),
            row: row_shape.iter().product(),
            rows,
            written: 0,
        })
    }

    /// Appends one row.
    pub fn push(&mut self, row: &[f32]) -> Result<(), String> {
        assert_eq!(row.len(), self.row, "row length");
        #[cfg(not(target_endian = "little"))]
        compile_error!("the npy writer stores native f32 bytes: little-endian hosts only");
        let bytes: &[u8] = bytemuck::cast_slice(row);
        self.file
            .write_all(bytes)
            .map_err(|e| format!("{}: {e}", self.tmp.display()))?;
        self.written += 1;
        Ok(())
    }

    /// Flushes, syncs and moves the file into place.
    pub fn finish(self) -> Result<(), String> {
        if self.written != self.rows {
            return Err(format!(
                "wrote {} rows, header says {}",
                self.written, self.rows
            ));
        }
        let f = self.file.into_inner().map_err(|e| e.to_string())?;
        f.sync_all().map_err(|e| e.to_string())?;
        std::fs::rename(&self.tmp, &self.path).map_err(|e| format!("{}: {e}", self.path.display()))
    }
}

/// The description beside a frames file `path`: `path` + `.json`
/// (`frames.npy.json`), saying which world the frames are from.
pub fn description_path(path: &Path) -> std::path::PathBuf {
    let mut p = path.as_os_str().to_owned();
    p.push(".json");
    p.into()
}

/// Writes the description of the frames file `path`: `{"world": WORLD}`
/// (the world's name, `car-racing` or `duckie`), which `dcoach
/// train-encoder` records in the encoder it trains.
pub fn write_description(path: &Path, world: crate::model::TrainedFor) -> Result<(), String> {
    let d = description_path(path);
    let text = serde_json::json!({ "world": world.name(), "frames": "64x64 gray float32 in 0..1" });
    crate::files::write_atomic(&d, text.to_string().as_bytes())
        .map_err(|e| format!("{}: {e}", d.display()))
}

/// The world the description beside the frames file `path` names (`None`:
/// no description there).
pub fn read_description(path: &Path) -> Result<Option<String>, String> {
    let d = description_path(path);
    if !d.exists() {
        return Ok(None);
    }
    let text = crate::files::read_text_bounded(&d, crate::files::MAX_TEXT_BYTES)
        .map_err(|e| format!("{}: {e}", d.display()))?;
    let v: serde_json::Value =
        serde_json::from_str(&text).map_err(|e| format!("{}: not JSON ({e})", d.display()))?;
    v["world"]
        .as_str()
        .map(|w| Some(w.to_string()))
        .ok_or_else(|| format!("{}: no \"world\" in it", d.display()))
}

/// The longest `.npy` header read, bytes (numpy writes at most a few hundred).
pub const MAX_HEADER: usize = 1 << 16;

/// Reads an `.npy` of little-endian `float32` in C order: (shape, values).
pub fn read_f32(path: &Path) -> Result<(Vec<usize>, Vec<f32>), String> {
    let what = |m: &str| format!("{}: {m}", path.display());
    let mut f = std::fs::File::open(path).map_err(|e| what(&e.to_string()))?;
    // Every length below is checked against the bytes the file holds
    // before anything is allocated for it.
    let meta = f.metadata().map_err(|e| what(&e.to_string()))?;
    if !meta.is_file() {
        return Err(what(
            "not a regular file; pass a .npy file written by `dcoach explore`",
        ));
    }
    let file_len = meta.len();
    let mut pre = [0u8; 10];
    f.read_exact(&mut pre)
        .map_err(|_| what("too short for a .npy file"))?;
    if &pre[..6] != MAGIC {
        return Err(what(
            "not a .npy file (bad magic); pass a file written by `dcoach explore`",
        ));
    }
    let hlen = match pre[6] {
        1 => u16::from_le_bytes([pre[8], pre[9]]) as usize,
        2 | 3 => {
            let mut more = [0u8; 2];
            f.read_exact(&mut more)
                .map_err(|_| what("truncated header"))?;
            u32::from_le_bytes([pre[8], pre[9], more[0], more[1]]) as usize
        }
        v => return Err(what(&format!(".npy format version {v} is not supported"))),
    };
    let prefix = if pre[6] == 1 { 10 } else { 12 };
    if hlen > MAX_HEADER || (prefix + hlen) as u64 > file_len {
        return Err(what(&format!(
            "header length {hlen} is impossible for a file of {file_len} bytes (at most {MAX_HEADER}); the file is damaged"
        )));
    }
    let mut h = vec![0u8; hlen];
    f.read_exact(&mut h).map_err(|_| what("truncated header"))?;
    let h = String::from_utf8_lossy(&h);
    if !h.contains("'descr': '<f4'") {
        return Err(what(
            "values must be little-endian float32 ('<f4'); convert with arr.astype('<f4')",
        ));
    }
    if h.contains("'fortran_order': True") {
        return Err(what(
            "Fortran order is not supported; save with np.ascontiguousarray",
        ));
    }
    let s = h
        .find("'shape': (")
        .ok_or_else(|| what("header has no shape"))?
        + 10;
    let e = h[s..]
        .find(')')
        .ok_or_else(|| what("header shape is malformed"))?
        + s;
    let shape: Vec<usize> = h[s..e]
        .split(',')
        .map(|t| t.trim())
        .filter(|t| !t.is_empty())
        .map(|t| t.parse().map_err(|_| what("header shape is malformed")))
        .collect::<Result<_, _>>()?;
    let data = file_len - (prefix + hlen) as u64;
    let n = shape
        .iter()
        .try_fold(1u64, |n, d| n.checked_mul(*d as u64))
        .filter(|n| n.checked_mul(4) == Some(data))
        .ok_or_else(|| {
            what(&format!(
                "holds {data} data bytes but its shape {shape:?} needs {}; the file is truncated or damaged",
                shape
                    .iter()
                    .try_fold(4u64, |n, d| n.checked_mul(*d as u64))
                    .map_or("more than 2^64".into(), |b| b.to_string())
            ))
        })? as usize;
    let mut bytes = vec![0u8; 4 * n];
    f.read_exact(&mut bytes).map_err(|e| what(&e.to_string()))?;
    let vals = bytes
        .chunks_exact(4)
        .map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]]))
        .collect();
    Ok((shape, vals))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn header_is_aligned_and_round_trips() {
        let h = header(&[3, 64, 64]);
        assert_eq!(h.len() % 64, 0);
        assert!(String::from_utf8_lossy(&h).contains("'shape': (3, 64, 64)"));
        let dir = std::env::temp_dir().join(format!("dcoach-npy-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let p = dir.join("x.npy");
        let mut w = NpyWriter::create(&p, 2, &[3]).unwrap();
        w.push(&[1.0, 2.0, 3.5]).unwrap();
        w.push(&[-1.0, 0.0, 1e-3]).unwrap();
        w.finish().unwrap();
        let (shape, v) = read_f32(&p).unwrap();
        assert_eq!(shape, vec![2, 3]);
        assert_eq!(v, vec![1.0, 2.0, 3.5, -1.0, 0.0, 1e-3]);
        // A truncated file is refused with a clear message.
        let bytes = std::fs::read(&p).unwrap();
        std::fs::write(&p, &bytes[..bytes.len() - 2]).unwrap();
        let e = read_f32(&p).unwrap_err();
        assert!(e.contains("truncated"), "{e}");
        // A 12-byte file claiming a 4 GB header allocates nothing for it.
        let mut tiny = bytes[..12].to_vec();
        tiny[6] = 2;
        tiny[8..12].copy_from_slice(&u32::MAX.to_le_bytes());
        std::fs::write(&p, &tiny).unwrap();
        let e = read_f32(&p).unwrap_err();
        assert!(e.contains("header length 4294967295 is impossible"), "{e}");
        // A shape whose size overflows is refused, not wrapped.
        let mut big = header(&[1 << 40, 1 << 40]);
        big.extend_from_slice(&[0; 8]);
        std::fs::write(&p, &big).unwrap();
        let e = read_f32(&p).unwrap_err();
        assert!(e.contains("more than 2^64"), "{e}");
        // The description beside the frames says their world.
        assert_eq!(read_description(&p).unwrap(), None);
        write_description(&p, crate::model::TrainedFor::Duckie).unwrap();
        assert_eq!(description_path(&p), dir.join("x.npy.json"));
        assert_eq!(read_description(&p).unwrap().as_deref(), Some("duckie"));
        std::fs::write(description_path(&p), "{}").unwrap();
        assert!(read_description(&p).unwrap_err().contains("no \"world\""));
        // A device is not read at all.
        let e = read_f32(Path::new("/dev/zero")).unwrap_err();
        assert!(e.contains("not a regular file"), "{e}");
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
