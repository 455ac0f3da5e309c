//! What the fuzz targets share: the "reseal" mode, which recomputes the
//! checksums a mutation broke, so the fuzzer gets past them into the parsers
//! behind them (the first input byte's low bit chooses it).

use dcoach_agent::frame::{seal, CRC32};

/// Splits off the mode byte: `(reseal, rest)`.
pub fn mode(data: &[u8]) -> (bool, Vec<u8>) {
    match data.split_first() {
        Some((m, rest)) => (m & 1 == 1, rest.to_vec()),
        None => (false, Vec::new()),
    }
}

/// Recomputes the CRC of each model-file part whose declared length fits.
pub fn reseal_model(b: &mut [u8]) {
    let mut at = 0;
    while at < b.len() {
        let Ok(n) = dcoach_agent::model::declared_len(&b[at..]) else {
            return;
        };
        if n < 4 || at + n > b.len() {
            return;
        }
        seal(&mut b[at..at + n], n - 4);
        at += n;
    }
}

/// Recomputes a checkpoint's CRC over the length its header declares.
pub fn reseal_checkpoint(b: &mut [u8]) {
    if b.len() < 68 {
        return;
    }
    let payload = u64::from_le_bytes(b[56..64].try_into().unwrap_or([0; 8]));
    let end = 64u64.saturating_add(payload).saturating_add(4);
    if end <= b.len() as u64 {
        let end = end as usize;
        seal(&mut b[..end], end - 4);
    }
}

/// Recomputes every whole record's CRC in a session-log segment.
pub fn reseal_log(b: &mut [u8]) {
    let mut at = dcoach_agent::session_log::HEADER_LEN;
    while at + 4 <= b.len() {
        let n = u32::from_le_bytes(b[at..at + 4].try_into().unwrap_or([0; 4])) as usize;
        if n == 0 || at + 8 + n > b.len() {
            return;
        }
        let crc = CRC32.checksum(&b[at + 4..at + 4 + n]);
        b[at + 4 + n..at + 8 + n].copy_from_slice(&crc.to_le_bytes());
        at += 8 + n;
    }
}
