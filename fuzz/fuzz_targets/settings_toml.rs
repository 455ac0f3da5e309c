//! `--settings FILE.toml` recipes, through the real reader (a file on /dev/shm).
#![no_main]
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let p = std::path::PathBuf::from(format!("/dev/shm/dcoach-fuzz-{}.toml", std::process::id()));
    std::fs::write(&p, data).unwrap();
    if let Ok(flags) = dcoach_robot::recipe::flags(&p, &[]) {
        // Every flag it hands the command line is a flag.
        assert!(flags.iter().filter(|f| f.starts_with("--")).count() * 2 >= flags.len());
    }
});
