//! Optional real-time settings of the loop thread: SCHED_FIFO priority, CPU affinity,
//! locked memory; and what the node's other threads inherit: the priority ([`apply_io`]) and
//! the cores ([`apply_affinity`]). Each returns a clear message when the system refuses it.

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

/// The CPU cores this thread may run on, ascending.
pub fn affinity() -> Vec<usize> {
    // SAFETY: cpu_set_t is plain data; pid 0 = this thread; CPU_ISSET with in-range indices.
    unsafe {
        let mut set: libc::cpu_set_t = std::mem::zeroed();
        if libc::sched_getaffinity(0, std::mem::size_of::<libc::cpu_set_t>(), &mut set) != 0 {
            return Vec::new();
        }
        (0..libc::CPU_SETSIZE as usize)
            .filter(|&c| libc::CPU_ISSET(c, &set))
            .collect()
    }
}

/// Pin this thread, and so every thread it creates from now on (Linux threads inherit
/// their creator's mask), to `cpus` (`realtime.cpu_affinity`): called by the I/O thread
/// before the DDS participant exists, it covers RustDDS's threads and the loop threads.
/// Empty: nothing. The kernel keeps of the mask what this machine offers (online cores, the
/// cgroup's cpuset); the cores it left out are named in the warning returned, and when it
/// left none the thread keeps the mask it had.
pub fn apply_affinity(cpus: &[usize]) -> Option<String> {
    if cpus.is_empty() {
        return None;
    }
    let before = affinity();
    // SAFETY: cpu_set_t is plain data; CPU_SET only with in-range indices; pid 0 = this thread.
    let r = unsafe {
        let mut set: libc::cpu_set_t = std::mem::zeroed();
        for &c in cpus.iter().filter(|&&c| c < libc::CPU_SETSIZE as usize) {
            libc::CPU_SET(c, &mut set);
        }
        libc::sched_setaffinity(0, std::mem::size_of::<libc::cpu_set_t>(), &set)
    };
    let after = if r == 0 { affinity() } else { before.clone() };
    let missing: Vec<usize> = cpus.iter().copied().filter(|c| !after.contains(c)).collect();
    if missing.is_empty() {
        return None;
    }
    let list = |v: &[usize]| v.iter().map(|c| c.to_string()).collect::<Vec<_>>().join(", ");
    Some(if r != 0 {
        format!(
            "realtime.cpu_affinity: cannot pin the node to CPU(s) [{}] ({}); it runs on [{}] as started",
            list(cpus),
            std::io::Error::last_os_error(),
            list(&before)
        )
    } else {
        format!(
            "realtime.cpu_affinity: CPU(s) [{}] not available here; the node runs on [{}]",
            list(&missing),
            list(&after)
        )
    })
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
    /// The mask set on a thread is the one its children get; a core the machine does not have
    /// is named and left out; none left: the mask stays as it was, and the warning says so.
    #[test]
    fn affinity_is_inherited_and_missing_cores_are_named() {
        let (all, one, child, partial, none) = std::thread::spawn(|| {
            let all = affinity();
            let first = all[0];
            let one = (apply_affinity(&[first]), affinity());
            let child = std::thread::spawn(affinity).join().unwrap();
            let partial = (apply_affinity(&[first, 1000]), affinity());
            let none = (apply_affinity(&[1000, 1001]), affinity());
            (all, one, child, partial, none)
        })
        .join()
        .unwrap();
        let first = all[0];
        assert_eq!(one, (None, vec![first]));
        assert_eq!(child, vec![first]);
        assert_eq!(partial.1, vec![first]);
        let w = partial.0.expect("a warning for CPU 1000");
        assert!(
            w.contains("[1000] not available") && w.contains(&format!("runs on [{first}]")),
            "{w}"
        );
        assert_eq!(none.1, vec![first], "no core left: the mask is kept");
        let w = none.0.expect("a warning when no core is left");
        assert!(
            w.contains("cannot pin the node to CPU(s) [1000, 1001]") && w.contains(&format!("[{first}] as started")),
            "{w}"
        );
        assert_eq!(apply_affinity(&[]), None);
    }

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
