//! Linux joystick events and the gamepad → teacher-signal mapping (`no_std`,
//! pure; the device wrapper is [`crate::gamepad`]).
//!
//! An event of `/dev/input/jsN` is 8 bytes, native-endian (little-endian on
//! every Duckiebot): `u32` time in ms, `i16` value, `u8` type (1 button,
//! 2 axis, | 0x80 for the synthetic initial-state events sent at open), `u8`
//! number. Axis values run -32767..=32767; on Linux a stick pushed **up** or
//! **left** is negative.
//!
//! Held-input semantics: a correction signal is held exactly while its stick
//! is deflected past the threshold (or its button is down); buttons mapped to
//! [`ControlEvents`] fire once per press.

use crate::signals::{ControlEvents, TeacherSignals};

/// Event type bit: a button changed.
pub const JS_EVENT_BUTTON: u8 = 0x01;
/// Event type bit: an axis moved.
pub const JS_EVENT_AXIS: u8 = 0x02;
/// Event type flag: synthetic initial-state event sent when the device opens.
pub const JS_EVENT_INIT: u8 = 0x80;
/// Size of one joystick event in bytes.
pub const JS_EVENT_SIZE: usize = 8;
/// Number of axes tracked (higher axis numbers are ignored).
pub const MAX_AXES: usize = 32;
/// Number of buttons tracked (higher button numbers are ignored).
pub const MAX_BUTTONS: usize = 64;

/// One joystick event (`struct js_event`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct JsEvent {
    /// Event timestamp in milliseconds (the driver's clock).
    pub time_ms: u32,
    /// Axis position (-32767..=32767) or button state (0 released, 1 pressed).
    pub value: i16,
    /// Type: [`JS_EVENT_BUTTON`] or [`JS_EVENT_AXIS`], maybe | [`JS_EVENT_INIT`].
    pub kind: u8,
    /// Axis or button number.
    pub number: u8,
}

impl JsEvent {
    /// Parses the 8 wire bytes (little-endian).
    pub fn from_bytes(b: [u8; 8]) -> JsEvent {
        JsEvent {
            time_ms: u32::from_le_bytes([b[0], b[1], b[2], b[3]]),
            value: i16::from_le_bytes([b[4], b[5]]),
            kind: b[6],
            number: b[7],
        }
    }
    /// The 8 wire bytes (little-endian).
    pub fn to_bytes(&self) -> [u8; 8] {
        let t = self.time_ms.to_le_bytes();
        let v = self.value.to_le_bytes();
        [t[0], t[1], t[2], t[3], v[0], v[1], self.kind, self.number]
    }
    /// An axis event.
    pub const fn axis(number: u8, value: i16) -> JsEvent {
        JsEvent {
            time_ms: 0,
            value,
            kind: JS_EVENT_AXIS,
            number,
        }
    }
    /// A button event (`pressed` → value 1).
    pub const fn button(number: u8, pressed: bool) -> JsEvent {
        JsEvent {
            time_ms: 0,
            value: pressed as i16,
            kind: JS_EVENT_BUTTON,
            number,
        }
    }
    /// True for a synthetic initial-state event.
    pub const fn is_init(&self) -> bool {
        self.kind & JS_EVENT_INIT != 0
    }
}

/// One axis → up to two held signals.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct AxisMap {
    /// Axis number.
    pub axis: u8,
    /// Signal held while the value is below -threshold (stick up / left).
    pub negative: Option<u8>,
    /// Signal held while the value is above +threshold (stick down / right).
    pub positive: Option<u8>,
}

/// What a button does.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ButtonAction {
    /// Fires these control events once per press.
    Events(ControlEvents),
    /// Holds this signal while pressed.
    Signal(u8),
}

/// One button → an action.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ButtonMap {
    /// Button number.
    pub button: u8,
    /// The action.
    pub action: ButtonAction,
}

/// Maximum number of axis mappings.
pub const MAX_AXIS_MAPS: usize = 8;
/// Maximum number of button mappings.
pub const MAX_BUTTON_MAPS: usize = 16;

/// Gamepad → teacher-signal mapping.
#[derive(Debug, Clone, PartialEq)]
pub struct GamepadMapping {
    /// Deflection threshold as a fraction of full scale in (0, 1).
    pub threshold: f32,
    /// Axis mappings.
    pub axes: heapless::Vec<AxisMap, MAX_AXIS_MAPS>,
    /// Button mappings.
    pub buttons: heapless::Vec<ButtonMap, MAX_BUTTON_MAPS>,
}

/// Default axis numbers and buttons for an Xbox-layout pad (xpad driver;
/// Logitech F710 in X mode, 8BitDo in X mode): axis 1 left stick vertical,
/// axis 3 right stick horizontal; buttons A 0, B 1, X 2, Y 3, LB 4, RB 5,
/// Back 6, Start 7.
pub mod defaults {
    /// Left stick vertical (up negative).
    pub const SPEED_AXIS: u8 = 1;
    /// Right stick horizontal (left negative).
    pub const STEER_AXIS: u8 = 3;
    /// A: start / resume.
    pub const START: u8 = 0;
    /// B: emergency stop.
    pub const EMERGENCY_STOP: u8 = 1;
    /// X: pause / resume learning.
    pub const TOGGLE_PAUSE: u8 = 2;
    /// Y: save a checkpoint.
    pub const SAVE_CHECKPOINT: u8 = 3;
    /// RB: end the episode.
    pub const END_EPISODE: u8 = 5;
    /// Back: quit.
    pub const QUIT: u8 = 6;
    /// Default threshold (fraction of full deflection).
    pub const THRESHOLD: f32 = 0.3;
}

impl Default for GamepadMapping {
    /// The Duckie default: left stick up → signal 0 (speed +), down → 1
    /// (speed −); right stick left → signal 2 (steer +, turn left), right →
    /// 3 (steer −, turn right); buttons per [`defaults`].
    fn default() -> Self {
        use defaults::*;
        let mut axes = heapless::Vec::new();
        let _ = axes.push(AxisMap {
            axis: SPEED_AXIS,
            negative: Some(0),
            positive: Some(1),
        });
        let _ = axes.push(AxisMap {
            axis: STEER_AXIS,
            negative: Some(2),
            positive: Some(3),
        });
        let mut buttons = heapless::Vec::new();
        for (b, e) in [
            (START, ControlEvents::START),
            (EMERGENCY_STOP, ControlEvents::EMERGENCY_STOP),
            (TOGGLE_PAUSE, ControlEvents::TOGGLE_PAUSE),
            (SAVE_CHECKPOINT, ControlEvents::SAVE_CHECKPOINT),
            (END_EPISODE, ControlEvents::END_EPISODE),
            (QUIT, ControlEvents::QUIT),
        ] {
            let _ = buttons.push(ButtonMap {
                button: b,
                action: ButtonAction::Events(e),
            });
        }
        GamepadMapping {
            threshold: THRESHOLD,
            axes,
            buttons,
        }
    }
}

/// The pad's current axes and buttons plus the events not yet reported.
#[derive(Debug, Clone)]
pub struct JoystickState {
    axes: [i16; MAX_AXES],
    buttons: u64,
    events: ControlEvents,
}

impl Default for JoystickState {
    fn default() -> Self {
        JoystickState {
            axes: [0; MAX_AXES],
            buttons: 0,
            events: ControlEvents::NONE,
        }
    }
}

impl JoystickState {
    /// Applies one event: updates the axis/button and records a press's
    /// control events (initial-state events update state but fire nothing).
    pub fn apply(&mut self, ev: JsEvent, map: &GamepadMapping) {
        let kind = ev.kind & !JS_EVENT_INIT;
        if kind == JS_EVENT_AXIS {
            if let Some(a) = self.axes.get_mut(ev.number as usize) {
                *a = ev.value;
            }
        } else if kind == JS_EVENT_BUTTON && (ev.number as usize) < MAX_BUTTONS {
            let bit = 1u64 << ev.number;
            let was = self.buttons & bit != 0;
            let now = ev.value != 0;
            if now {
                self.buttons |= bit;
            } else {
                self.buttons &= !bit;
            }
            if now && !was && !ev.is_init() {
                for b in map.buttons.iter().filter(|b| b.button == ev.number) {
                    if let ButtonAction::Events(e) = b.action {
                        self.events.insert(e);
                    }
                }
            }
        }
    }

    /// The signals held now under `map`.
    pub fn held(&self, map: &GamepadMapping) -> u32 {
        let th = (map.threshold.clamp(0.0, 1.0) * 32767.0) as i32;
        let mut held = 0u32;
        for a in &map.axes {
            let v = self.axes.get(a.axis as usize).copied().unwrap_or(0) as i32;
            if v < -th {
                if let Some(s) = a.negative {
                    held |= 1u32.checked_shl(s as u32).unwrap_or(0);
                }
            } else if v > th {
                if let Some(s) = a.positive {
                    held |= 1u32.checked_shl(s as u32).unwrap_or(0);
                }
            }
        }
        for b in &map.buttons {
            if let ButtonAction::Signal(s) = b.action {
                if self.button(b.button) {
                    held |= 1u32.checked_shl(s as u32).unwrap_or(0);
                }
            }
        }
        held
    }

    /// Returns and clears the pending control events.
    pub fn take_events(&mut self) -> ControlEvents {
        core::mem::take(&mut self.events)
    }

    /// Axis `n`'s value (0 if untracked).
    pub fn axis(&self, n: u8) -> i16 {
        self.axes.get(n as usize).copied().unwrap_or(0)
    }

    /// True if button `n` is down.
    pub fn button(&self, n: u8) -> bool {
        (n as usize) < MAX_BUTTONS && self.buttons & (1u64 << n) != 0
    }

    /// Centres all axes and releases all buttons (e.g. after an unplug);
    /// pending events are kept.
    pub fn release_all(&mut self) {
        self.axes = [0; MAX_AXES];
        self.buttons = 0;
    }

    /// Fills `out` with the held signals and pending events (clearing them).
    pub fn report(&mut self, map: &GamepadMapping, out: &mut TeacherSignals) {
        out.held = self.held(map);
        out.events = self.take_events();
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn event_bytes_round_trip() {
        let e = JsEvent {
            time_ms: 0x0102_0304,
            value: -12345,
            kind: JS_EVENT_AXIS | JS_EVENT_INIT,
            number: 3,
        };
        assert_eq!(JsEvent::from_bytes(e.to_bytes()), e);
        assert_eq!(e.to_bytes()[..4], [4, 3, 2, 1]);
    }

    #[test]
    fn default_mapping_held_and_events() {
        let map = GamepadMapping::default();
        let mut s = JoystickState::default();
        s.apply(JsEvent::axis(1, -32767), &map); // left stick up
        assert_eq!(s.held(&map), 1 << 0);
        s.apply(JsEvent::axis(3, 20000), &map); // right stick right
        assert_eq!(s.held(&map), (1 << 0) | (1 << 3));
        s.apply(JsEvent::axis(1, 5000), &map); // inside the threshold
        assert_eq!(s.held(&map), 1 << 3);
        s.apply(JsEvent::axis(3, -32767), &map); // right stick left → steer +
        assert_eq!(s.held(&map), 1 << TeacherSignals::decoupled(1, 1));
        s.apply(JsEvent::button(1, true), &map);
        s.apply(JsEvent::button(1, true), &map); // still down: no second event
        assert_eq!(s.take_events(), ControlEvents::EMERGENCY_STOP);
        s.apply(JsEvent::button(1, false), &map);
        assert!(s.take_events().is_empty());
        // Initial-state events set state but do not fire.
        let init = JsEvent {
            kind: JS_EVENT_BUTTON | JS_EVENT_INIT,
            ..JsEvent::button(0, true)
        };
        s.apply(init, &map);
        assert!(s.button(0) && s.take_events().is_empty());
        s.release_all();
        assert_eq!(s.held(&map), 0);
    }

    #[test]
    fn button_held_signal() {
        let mut map = GamepadMapping::default();
        map.buttons
            .push(ButtonMap {
                button: 4,
                action: ButtonAction::Signal(5),
            })
            .unwrap();
        let mut s = JoystickState::default();
        s.apply(JsEvent::button(4, true), &map);
        assert_eq!(s.held(&map), 1 << 5);
        assert!(s.take_events().is_empty());
    }
}
