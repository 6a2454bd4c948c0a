//! Optional real-time settings of the loop thread: SCHED_FIFO priority, CPU affinity,
//! locked memory. Each returns a clear message when the system refuses it.

/// Apply what is asked; returns one human-readable warning per refused setting.
pub fn apply(priority: i32, cpu: i32, lock_memory: bool) -> Vec<String> {
    let mut warnings = Vec::new();
    if priority > 0 {
        let param = libc::sched_param {
            sched_priority: priority,
        };
        // SAFETY: pid 0 = this thread; valid param.
        let r = unsafe { libc::sched_setscheduler(0, libc::SCHED_FIFO, &param) };
        if r != 0 {
            warnings.push(format!(
                "realtime.priority: SCHED_FIFO priority {priority} not permitted ({}); running with the default scheduler (grant CAP_SYS_NICE or an rtprio limit)",
                std::io::Error::last_os_error()
            ));
        }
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
