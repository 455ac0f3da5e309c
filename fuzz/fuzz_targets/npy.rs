//! `.npy` frame files, through the real file reader (a file on /dev/shm).
#![no_main]
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let p = std::path::PathBuf::from(format!("/dev/shm/dcoach-fuzz-{}.npy", std::process::id()));
    std::fs::write(&p, data).unwrap();
    if let Ok((shape, v)) = dcoach_agent::npy::read_f32(&p) {
        assert_eq!(shape.iter().product::<usize>(), v.len());
    }
});
