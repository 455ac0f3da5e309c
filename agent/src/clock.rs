//! The real clock: CLOCK_MONOTONIC, sleeping to absolute deadlines with
//! `clock_nanosleep(TIMER_ABSTIME)` so periods do not drift.

use dcoach_hw::{Clock, ErrorKind, ErrorType, Instant};

/// Monotonic wall clock for real-time runs (robot, `--realtime`).
#[derive(Debug, Default, Clone, Copy)]
pub struct RealClock;

impl RealClock {
    /// Current CLOCK_MONOTONIC time.
    pub fn monotonic() -> Instant {
        let mut ts = libc::timespec {
            tv_sec: 0,
            tv_nsec: 0,
        };
        // SAFETY: valid pointer to a timespec; CLOCK_MONOTONIC always exists on Linux.
        unsafe { libc::clock_gettime(libc::CLOCK_MONOTONIC, &mut ts) };
        Instant(ts.tv_sec as u64 * 1_000_000_000 + ts.tv_nsec as u64)
    }
}

impl ErrorType for RealClock {
    type Error = ErrorKind;
}

impl Clock for RealClock {
    fn now(&mut self) -> Instant {
        Self::monotonic()
    }

    fn wait_until(&mut self, deadline: Instant) -> Result<(), ErrorKind> {
        let ts = libc::timespec {
            tv_sec: (deadline.0 / 1_000_000_000) as libc::time_t,
            tv_nsec: (deadline.0 % 1_000_000_000) as libc::c_long,
        };
        loop {
            // SAFETY: valid timespec; a null remainder is allowed with TIMER_ABSTIME.
            let r = unsafe {
                libc::clock_nanosleep(
                    libc::CLOCK_MONOTONIC,
                    libc::TIMER_ABSTIME,
                    &ts,
                    core::ptr::null_mut(),
                )
            };
            match r {
                0 => return Ok(()),
                libc::EINTR => continue,
                _ => return Err(ErrorKind::Other),
            }
        }
    }
}
