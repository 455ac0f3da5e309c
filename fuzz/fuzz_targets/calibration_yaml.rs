//! Duckietown kinematics calibration YAML.
#![no_main]
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    if let Ok(text) = std::str::from_utf8(data) {
        if let Ok(k) = dcoach_robot::config::parse_kinematics_yaml(text) {
            // Whatever is accepted is usable: finite wheel commands.
            let (l, r) = k.action_to_wheels(1.0, -1.0);
            assert!(l.is_finite() && r.is_finite());
        }
    }
});
