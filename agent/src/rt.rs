//! Real-time setup of the control thread (Linux): `SCHED_FIFO` priority and
//! locked memory when the process is permitted (root or `CAP_SYS_NICE` /
//! `CAP_IPC_LOCK`), and a plain statement of what was not granted.

/// What [`setup`] obtained.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct RtStatus {
    /// `Ok(priority)` if the calling thread now runs under `SCHED_FIFO`, else why not.
    pub fifo: Result<i32, String>,
    /// `Ok(())` if all current and future pages are locked in RAM, else why not.
    pub mlock: Result<(), String>,
}

impl RtStatus {
    /// One line for the operator, e.g. "SCHED_FIFO 50, memory locked".
    pub fn describe(&self) -> String {
        let a = match &self.fifo {
            Ok(p) => format!("SCHED_FIFO priority {p}"),
            Err(e) => format!("normal scheduling (SCHED_FIFO refused: {e})"),
        };
        let b = match &self.mlock {
            Ok(()) => "memory locked".to_string(),
            Err(e) => format!("memory not locked (mlockall refused: {e})"),
        };
        format!("{a}, {b}")
    }
    /// True when both were granted.
    pub fn full(&self) -> bool {
        self.fifo.is_ok() && self.mlock.is_ok()
    }
}

fn errno_text(what: &str) -> String {
    let e = std::io::Error::last_os_error();
    let hint = match e.raw_os_error() {
        Some(libc::EPERM) => "; run as root or grant CAP_SYS_NICE/CAP_IPC_LOCK (e.g. `setcap cap_sys_nice,cap_ipc_lock+ep dcoach-robot`, or `docker run --privileged`)",
        _ => "",
    };
    format!("{what}: {e}{hint}")
}

/// Moves the *calling* thread to `SCHED_FIFO` at `priority` (1..=99) and
/// locks the process's memory; call it on the control thread before the
/// first tick. Nothing is fatal: the run continues with what was granted.
pub fn setup(priority: i32) -> RtStatus {
    let fifo = {
        let max = unsafe { libc::sched_get_priority_max(libc::SCHED_FIFO) };
        let p = priority.clamp(1, max.max(1));
        // Zeroed, then the priority: musl's struct has more fields than glibc's.
        // SAFETY: sched_param is plain integers; all-zero is valid.
        let mut param: libc::sched_param = unsafe { core::mem::zeroed() };
        param.sched_priority = p;
        // SAFETY: valid parameter struct; pid 0 = the calling thread.
        let r = unsafe { libc::sched_setscheduler(0, libc::SCHED_FIFO, &param) };
        if r == 0 {
            Ok(p)
        } else {
            Err(errno_text("sched_setscheduler"))
        }
    };
    // SAFETY: no pointers; locks current and future mappings.
    let r = unsafe { libc::mlockall(libc::MCL_CURRENT | libc::MCL_FUTURE) };
    let mlock = if r == 0 {
        Ok(())
    } else {
        Err(errno_text("mlockall"))
    };
    RtStatus { fifo, mlock }
}

/// The calling thread's scheduling policy (`libc::SCHED_*`).
pub fn current_policy() -> i32 {
    // SAFETY: pid 0 = the calling thread.
    unsafe { libc::sched_getscheduler(0) }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn setup_reports_what_it_got() {
        // On a thread of its own, so the test harness is not affected.
        let (st, policy) = std::thread::spawn(|| {
            let st = setup(10);
            (st, current_policy())
        })
        .join()
        .unwrap();
        assert_eq!(st.fifo.is_ok(), policy == libc::SCHED_FIFO, "{st:?}");
        let d = st.describe();
        assert!(d.contains("SCHED_FIFO") && d.contains("memory"), "{d}");
        if let Err(e) = &st.fifo {
            assert!(e.contains("sched_setscheduler"), "{e}");
        }
        // Undo the lock so other tests are not constrained.
        unsafe { libc::munlockall() };
    }
}
