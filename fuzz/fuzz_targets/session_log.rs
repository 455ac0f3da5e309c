//! Session-log segments (`.dlog`).
#![no_main]
use dcoach_agent::session_log::{parse_segment, LogEntry};
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let (reseal, mut b) = dcoach_fuzz::mode(data);
    if reseal {
        dcoach_fuzz::reseal_log(&mut b);
    }
    if let Ok(seg) = parse_segment(&b) {
        // Skipped damage never claims more bytes than the segment has.
        for e in &seg.entries {
            if let LogEntry::Damaged { at, skipped } = e {
                assert!(at + skipped <= b.len());
            }
        }
    }
});
