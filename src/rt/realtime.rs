//! Optional real-time settings of the loop thread: SCHED_FIFO priority, CPU affinity,
//! locked memory; and the priority the node's other threads inherit ([`apply_io`]). Each
//! returns a clear message when the system refuses it.

/// This thread's scheduling policy and priority (`SCHED_OTHER` = 0, `SCHED_FIFO` = 1).
pub fn current() -> (i32, i32) {
    let mut param = libc::sched_param { sched_priority: 0 };
    // SAFETY: pid 0 = this thread; `param` is a valid out-pointer.
    unsafe {
        let policy = libc::sched_getscheduler(0);
        libc::sched_getparam(0, &mut param);
        (policy, param.sched_priority)
    }
}

/// SCHED_FIFO at `priority` for this thread and, as Linux threads inherit their creator's
/// policy, for every thread it creates from now on: called by the I/O thread before the DDS
/// participant exists, it covers RustDDS's event-loop and discovery threads. 0: nothing.
/// Returns the warning when the system refuses it.
pub fn apply_io(priority: i32) -> Option<String> {
    if priority <= 0 || set_fifo(priority) {
        return None;
    }
    Some(format!(
        "realtime.io_priority: SCHED_FIFO priority {priority} not permitted ({}); the I/O and DDS threads run with the default scheduler",
        std::io::Error::last_os_error()
    ))
}

fn set_fifo(priority: i32) -> bool {
    let param = libc::sched_param {
        sched_priority: priority,
    };
    // SAFETY: pid 0 = this thread; valid param.
    unsafe { libc::sched_setscheduler(0, libc::SCHED_FIFO, &param) == 0 }
}

/// Apply what is asked; returns one human-readable warning per refused setting. Priority 0
/// is the default scheduler, also for a thread that inherited SCHED_FIFO from its creator
/// (the I/O thread at `realtime.io_priority`).
pub fn apply(priority: i32, cpu: i32, lock_memory: bool) -> Vec<String> {
    let mut warnings = Vec::new();
    if priority <= 0 && current().0 != libc::SCHED_OTHER {
        let param = libc::sched_param { sched_priority: 0 };
        // SAFETY: pid 0 = this thread; leaving a real-time policy is always permitted.
        unsafe { libc::sched_setscheduler(0, libc::SCHED_OTHER, &param) };
    }
    if priority > 0 && !set_fifo(priority) {
        warnings.push(format!(
            "realtime.priority: SCHED_FIFO priority {priority} not permitted ({}); running with the default scheduler (grant CAP_SYS_NICE or an rtprio limit)",
            std::io::Error::last_os_error()
        ));
    }
    if cpu >= 0 {
        // SAFETY: cpu_set_t is plain data; CPU_SET with an in-range index.
        let r = unsafe {
            let mut set: libc::cpu_set_t = std::mem::zeroed();
            if (cpu as usize) < libc::CPU_SETSIZE as usize {
                libc::CPU_SET(cpu as usize, &mut set);
                libc::sched_setaffinity(0, std::mem::size_of::<libc::cpu_set_t>(), &set)
            } else {
                -1
            }
        };
        if r != 0 {
            warnings.push(format!(
                "realtime.cpu: cannot pin the loop to CPU {cpu} ({})",
                std::io::Error::last_os_error()
            ));
        }
    }
    if lock_memory {
        // SAFETY: flags are valid.
        let r = unsafe { libc::mlockall(libc::MCL_CURRENT | libc::MCL_FUTURE) };
        if r != 0 {
            warnings.push(format!(
                "realtime.mlockall: cannot lock memory ({}); raise RLIMIT_MEMLOCK",
                std::io::Error::last_os_error()
            ));
        }
    }
    warnings
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The I/O thread's priority is inherited by the threads it creates (RustDDS's), and a
    /// loop asked for priority 0 leaves it for the default scheduler. Where SCHED_FIFO is not
    /// permitted, the refusal names the parameter and nothing changes.
    #[test]
    fn io_priority_is_inherited_and_priority_zero_leaves_it() {
        let got = std::thread::spawn(|| {
            let before = current();
            let warning = apply_io(7);
            let io = current();
            let child = std::thread::spawn(current).join().unwrap();
            let reset = std::thread::spawn(|| {
                let w = apply(0, -1, false);
                (w, current())
            })
            .join()
            .unwrap();
            (before, warning, io, child, reset)
        })
        .join()
        .unwrap();
        let (before, warning, io, child, (reset_warnings, reset)) = got;
        assert_eq!(before, (libc::SCHED_OTHER, 0));
        match warning {
            None => {
                assert_eq!(io, (libc::SCHED_FIFO, 7));
                assert_eq!(
                    child,
                    (libc::SCHED_FIFO, 7),
                    "a thread created by the I/O thread inherits"
                );
            }
            Some(w) => {
                assert!(
                    w.starts_with("realtime.io_priority: SCHED_FIFO priority 7 not permitted"),
                    "{w}"
                );
                assert_eq!((io, child), (before, before));
            }
        }
        assert!(reset_warnings.is_empty(), "{reset_warnings:?}");
        assert_eq!(reset, (libc::SCHED_OTHER, 0));
        assert_eq!(apply_io(0), None);
        assert_eq!(current(), (libc::SCHED_OTHER, 0), "the test thread itself is untouched");
    }
}
