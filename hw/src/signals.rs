//! What a teacher's input device reports each tick.

/// Teacher signals held at this tick plus the control events since the last
/// poll.
///
/// `held` is a bit set of *signal indices* (bit `i` = signal `i` is held).
/// What a signal means is configuration: the agent's feedback mapping turns
/// the held set into a correction vector `h`. The conventional decoupled
/// layout gives action dimension `d` the signals `2d` ("larger", h_d = +1) and
/// `2d + 1` ("smaller", h_d = -1); see [`TeacherSignals::decoupled`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct TeacherSignals {
    /// Bit `i` set: signal `i` is held now.
    pub held: u32,
    /// Control events since the last poll.
    pub events: ControlEvents,
}

impl TeacherSignals {
    /// No signal held, no event.
    pub const NONE: TeacherSignals = TeacherSignals {
        held: 0,
        events: ControlEvents::NONE,
    };

    /// Clears the held set and the events.
    pub fn clear(&mut self) {
        *self = Self::NONE;
    }

    /// True if signal `index` is held.
    pub const fn is_held(&self, index: u8) -> bool {
        self.held & (1 << index) != 0
    }

    /// Marks signal `index` held.
    pub fn hold(&mut self, index: u8) {
        self.held |= 1 << index;
    }

    /// Index of the decoupled signal for dimension `dim` in direction `sign`
    /// (+1 → `2*dim`, -1 → `2*dim + 1`).
    pub const fn decoupled(dim: u8, sign: i8) -> u8 {
        if sign >= 0 {
            2 * dim
        } else {
            2 * dim + 1
        }
    }
}

/// Control events from the teacher (buttons, keys), as a bit set.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Hash)]
pub struct ControlEvents(pub u16);

impl ControlEvents {
    /// No event.
    pub const NONE: ControlEvents = ControlEvents(0);
    /// End the current episode.
    pub const END_EPISODE: ControlEvents = ControlEvents(1 << 0);
    /// Toggle learning paused / running.
    pub const TOGGLE_PAUSE: ControlEvents = ControlEvents(1 << 1);
    /// Emergency stop: stop the motors now and stay stopped until START.
    pub const EMERGENCY_STOP: ControlEvents = ControlEvents(1 << 2);
    /// Write a checkpoint now.
    pub const SAVE_CHECKPOINT: ControlEvents = ControlEvents(1 << 3);
    /// Start (or resume after a stop) an episode.
    pub const START: ControlEvents = ControlEvents(1 << 4);
    /// Quit the session (after saving).
    pub const QUIT: ControlEvents = ControlEvents(1 << 5);
    /// The input device was lost (unplugged); no corrections until it returns.
    pub const LINK_LOST: ControlEvents = ControlEvents(1 << 6);
    /// The input device came back.
    pub const LINK_RESTORED: ControlEvents = ControlEvents(1 << 7);

    /// True if every event in `other` is set.
    pub const fn contains(self, other: ControlEvents) -> bool {
        self.0 & other.0 == other.0 && other.0 != 0
    }
    /// Adds the events of `other`.
    pub fn insert(&mut self, other: ControlEvents) {
        self.0 |= other.0;
    }
    /// True if no event is set.
    pub const fn is_empty(self) -> bool {
        self.0 == 0
    }
}

impl core::ops::BitOr for ControlEvents {
    type Output = ControlEvents;
    fn bitor(self, rhs: ControlEvents) -> ControlEvents {
        ControlEvents(self.0 | rhs.0)
    }
}
