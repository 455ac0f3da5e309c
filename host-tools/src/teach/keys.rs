//! The keyboard as a [`CorrectionInput`]: the window thread stores held
//! arrows and pressed keys in atomics; the control thread's poll reads them
//! (and, when given, the gamepad through the robot's mapping).

use dcoach_hw::gamepad::Gamepad;
use dcoach_hw::{ControlEvents, CorrectionInput, ErrorType, TeacherSignals};
use std::sync::atomic::{AtomicU16, AtomicU32, Ordering};
use std::sync::Arc;

/// Held signals and pending control events, shared between the window
/// (writer) and the control thread (reader).
#[derive(Debug, Default)]
pub struct KeyState {
    held: AtomicU32,
    events: AtomicU16,
}

impl KeyState {
    /// Replaces the held-signal bit set.
    pub fn set_held(&self, bits: u32) {
        self.held.store(bits, Ordering::Release);
    }
    /// Adds control events for the next poll.
    pub fn push(&self, e: ControlEvents) {
        self.events.fetch_or(e.0, Ordering::AcqRel);
    }
    /// The held set now.
    pub fn held(&self) -> u32 {
        self.held.load(Ordering::Acquire)
    }
    /// Takes the pending events (clearing them).
    pub fn take(&self) -> ControlEvents {
        ControlEvents(self.events.swap(0, Ordering::AcqRel))
    }
}

/// Which teacher signal each arrow key holds (None: the arrow does nothing).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ArrowMap {
    /// Up arrow.
    pub up: Option<u8>,
    /// Down arrow.
    pub down: Option<u8>,
    /// Left arrow.
    pub left: Option<u8>,
    /// Right arrow.
    pub right: Option<u8>,
}

impl ArrowMap {
    /// Cart-Pole (decoupled, one dimension): right → signal 0 (h = +1), left → 1 (h = −1).
    pub const CART_POLE: ArrowMap = ArrowMap {
        up: None,
        down: None,
        left: Some(1),
        right: Some(0),
    };
    /// Car Racing (the authors' coupled table): up 0, down 1, left 2, right 3.
    pub const CAR_RACING: ArrowMap = ArrowMap {
        up: Some(0),
        down: Some(1),
        left: Some(2),
        right: Some(3),
    };
    /// Duckie (decoupled over speed, steer): up 0 (speed +), down 1, left 2
    /// (steer +, turn left), right 3 — the gamepad's default layout.
    pub const DUCKIE: ArrowMap = ArrowMap {
        up: Some(0),
        down: Some(1),
        left: Some(2),
        right: Some(3),
    };

    /// The held bit set for the arrows held (up, down, left, right).
    pub fn held(&self, up: bool, down: bool, left: bool, right: bool) -> u32 {
        let mut bits = 0u32;
        for (on, sig) in [
            (up, self.up),
            (down, self.down),
            (left, self.left),
            (right, self.right),
        ] {
            if let (true, Some(s)) = (on, sig) {
                bits |= 1 << s;
            }
        }
        bits
    }
}

/// The teacher's input in `dcoach teach`: keyboard state plus an optional gamepad.
pub struct KeyboardInput {
    keys: Arc<KeyState>,
    gamepad: Option<Gamepad>,
}

impl KeyboardInput {
    /// Reads `keys` (and `gamepad`, whose held signals and events are added).
    pub fn new(keys: Arc<KeyState>, gamepad: Option<Gamepad>) -> Self {
        KeyboardInput { keys, gamepad }
    }
}

impl ErrorType for KeyboardInput {
    type Error = core::convert::Infallible;
}

impl CorrectionInput for KeyboardInput {
    fn poll(&mut self, action: &[f32], out: &mut TeacherSignals) -> Result<(), Self::Error> {
        out.held = self.keys.held();
        out.events = self.keys.take();
        if let Some(g) = self.gamepad.as_mut() {
            let mut pad = TeacherSignals::NONE;
            // The gamepad never fails: an unplug arrives as LINK_LOST.
            let _ = g.poll(action, &mut pad);
            out.held |= pad.held;
            out.events.insert(pad.events);
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use dcoach_agent::FeedbackMapping;

    #[test]
    fn arrows_reach_the_mapping_as_the_paper_reads() {
        let mut h = [0.0f32; 3];
        // Car Racing: right = (+1, -1, 0), up = (0, +1, -1).
        let m = FeedbackMapping::car_racing_coupled();
        assert!(m.correction(ArrowMap::CAR_RACING.held(false, false, false, true), &mut h));
        assert_eq!(h, [1.0, -1.0, 0.0]);
        m.correction(ArrowMap::CAR_RACING.held(true, false, false, false), &mut h);
        assert_eq!(h, [0.0, 1.0, -1.0]);
        m.correction(ArrowMap::CAR_RACING.held(false, false, true, false), &mut h);
        assert_eq!(h, [-1.0, -1.0, 0.0]);
        // Cart-Pole: right +1, left -1, up/down nothing.
        let m = FeedbackMapping::decoupled(1);
        let mut h = [0.0f32; 1];
        m.correction(ArrowMap::CART_POLE.held(false, false, false, true), &mut h);
        assert_eq!(h, [1.0]);
        m.correction(ArrowMap::CART_POLE.held(false, false, true, false), &mut h);
        assert_eq!(h, [-1.0]);
        assert!(!m.correction(ArrowMap::CART_POLE.held(true, true, false, false), &mut h));
        // Duckie: up = speed +, left = steer + (turn left).
        let m = FeedbackMapping::decoupled(2);
        let mut h = [0.0f32; 2];
        m.correction(ArrowMap::DUCKIE.held(true, false, true, false), &mut h);
        assert_eq!(h, [1.0, 1.0]);
        m.correction(ArrowMap::DUCKIE.held(false, true, false, true), &mut h);
        assert_eq!(h, [-1.0, -1.0]);
    }

    #[test]
    fn poll_reads_held_and_takes_events_once() {
        let keys = Arc::new(KeyState::default());
        let mut input = KeyboardInput::new(keys.clone(), None);
        keys.set_held(0b1010);
        keys.push(ControlEvents::TOGGLE_PAUSE);
        keys.push(ControlEvents::SAVE_CHECKPOINT);
        let mut s = TeacherSignals::NONE;
        input.poll(&[0.0], &mut s).unwrap();
        assert_eq!(s.held, 0b1010);
        assert!(s.events.contains(ControlEvents::TOGGLE_PAUSE));
        assert!(s.events.contains(ControlEvents::SAVE_CHECKPOINT));
        input.poll(&[0.0], &mut s).unwrap();
        assert_eq!(s.held, 0b1010, "held stays until released");
        assert!(s.events.is_empty(), "events are reported once");
    }
}
