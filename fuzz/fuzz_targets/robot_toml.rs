//! `robot.toml`.
#![no_main]
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    if let Ok(text) = std::str::from_utf8(data) {
        if let Err(e) = dcoach_robot::config::parse(text, None) {
            let _ = e.to_string();
        }
    }
});
