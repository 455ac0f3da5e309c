//! A simulated clock: waiting jumps straight to the deadline, so the runtime
//! runs faster than real time with exactly the code it runs on the robot.

use dcoach_hw::{Clock, ErrorType, Instant};

/// Simulated monotonic time; starts at zero.
#[derive(Debug, Default, Clone, Copy)]
pub struct SimClock {
    now: Instant,
}

impl SimClock {
    /// A clock at time zero.
    pub const fn new() -> Self {
        SimClock { now: Instant(0) }
    }
    /// Moves time forward by `ns` nanoseconds (simulated work).
    pub fn advance(&mut self, ns: u64) {
        self.now = self.now.plus_nanos(ns);
    }
}

impl ErrorType for SimClock {
    type Error = core::convert::Infallible;
}

impl Clock for SimClock {
    fn now(&mut self) -> Instant {
        self.now
    }
    fn wait_until(&mut self, deadline: Instant) -> Result<(), Self::Error> {
        if deadline > self.now {
            self.now = deadline;
        }
        Ok(())
    }
}
