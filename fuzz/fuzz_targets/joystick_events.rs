//! Linux joystick events (8-byte `js_event` records) into the teacher's signals.
#![no_main]
use dcoach_hw::joystick::{GamepadMapping, JoystickState, JsEvent};
use dcoach_hw::TeacherSignals;
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let map = GamepadMapping::default();
    let mut st = JoystickState::default();
    let mut out = TeacherSignals::NONE;
    for c in data.chunks_exact(8) {
        let ev = JsEvent::from_bytes(c.try_into().unwrap());
        st.apply(ev, &map);
        st.report(&map, &mut out);
    }
});
