//! Monotonic time and absolute-deadline sleeping (CLOCK_MONOTONIC, `clock_nanosleep`
//! with TIMER_ABSTIME), so a fixed-rate loop does not drift.

/// Nanoseconds on CLOCK_MONOTONIC.
#[inline]
pub fn now_ns() -> i64 {
    let mut ts = libc::timespec { tv_sec: 0, tv_nsec: 0 };
    // SAFETY: valid pointer to a timespec; CLOCK_MONOTONIC always exists on Linux.
    unsafe { libc::clock_gettime(libc::CLOCK_MONOTONIC, &mut ts) };
    ts.tv_sec * 1_000_000_000 + ts.tv_nsec
}

/// Sleep until the absolute monotonic time `deadline_ns` (returns at once if past).
#[inline]
pub fn sleep_until_ns(deadline_ns: i64) {
    let ts = libc::timespec {
        tv_sec: deadline_ns / 1_000_000_000,
        tv_nsec: deadline_ns % 1_000_000_000,
    };
    loop {
        // SAFETY: valid timespec; a null remainder is allowed with TIMER_ABSTIME.
        let r = unsafe { libc::clock_nanosleep(libc::CLOCK_MONOTONIC, libc::TIMER_ABSTIME, &ts, std::ptr::null_mut()) };
        if r != libc::EINTR {
            break;
        }
    }
}

/// Ask the kernel for the finest timer slack for this thread (default 50 µs), so
/// deadlines are met to a few µs. Returns false if refused.
pub fn set_min_timer_slack() -> bool {
    // SAFETY: prctl with PR_SET_TIMERSLACK takes an unsigned long value.
    unsafe { libc::prctl(libc::PR_SET_TIMERSLACK, 1 as libc::c_ulong, 0, 0, 0) == 0 }
}

/// Wall-clock time (CLOCK_REALTIME) as (sec, nanosec), for message stamps.
pub fn wall_time() -> (i32, u32) {
    let mut ts = libc::timespec { tv_sec: 0, tv_nsec: 0 };
    // SAFETY: valid pointer.
    unsafe { libc::clock_gettime(libc::CLOCK_REALTIME, &mut ts) };
    (ts.tv_sec as i32, ts.tv_nsec as u32)
}
