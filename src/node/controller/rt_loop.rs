//! The controller's loop: on the wall clock a fixed-rate thread (absolute deadlines) that runs
//! [`LoopCore::cycle`] and then, with `realtime.publish_on_loop` (the default), sends the
//! command itself ([`RtLoop::timed_cycle`], after the cycle is computed and timed); in
//! simulated time (lockstep) one step per new joint state, run by the I/O thread as the
//! state comes in ([`RtLoop::step_now`]), which publishes everything itself. The cycle
//! allocates nothing and never blocks on I/O: inputs come through
//! [`Slot`](crate::rt::handoff::Slot)s it only `try_lock`s, what the publisher thread
//! publishes leaves through a [`Ring`](crate::rt::ring::Ring) it only `push`es to — every command without
//! `realtime.publish_on_loop`, with it a state-topic step only while a state topic is read
//! (the writers' matched-reader counts, atomic loads) and a `/tf` step. An on-time cycle wakes
//! nobody (the publisher thread finds each item on its own schedule, just after the deadline
//! the loop announces in `next_cycle_ns`); only a late cycle unparks a publisher that is
//! waiting for it. What the loop thread does beyond the cycle with `realtime.publish_on_loop`
//! is what ros2_control's `write()` does on its control thread: serialize, take the DDS
//! writer's send-buffer lock (the event loop holds it for map lookups only; the writers are
//! KEEP_LAST and never block) and `sendto`. In simulated time there is no deadline to
//! protect and lockstep speed is one round trip per step, made of thread hops, so the
//! stepping thread publishes: state → I/O thread → bus.

use std::sync::atomic::{Ordering::Relaxed, Ordering::SeqCst};
use std::sync::Arc;
use std::time::Duration;

use super::publisher::{CommandOut, Publishing, StateReaders};
use super::shared::GoalSample;
use super::shared::{Outgoing, Shared};
use crate::node::loop_core::{CycleEvents, CycleOutput, LoopCore};
use crate::rt::clock::{now_ns, sleep_until_ns};
use crate::rt::phase::PhaseLock;

/// How the loop is clocked.
pub(super) struct LoopTiming {
    pub rate_hz: f64,
    /// One step per new joint state (run by the I/O thread) instead of the timer.
    pub sim_time: bool,
    /// controller_state/fuzzy_state every N commands.
    pub every: u32,
    /// Phase lock to the states' arrival (wall-clock mode only).
    pub phase: Option<PhaseLock>,
    /// Wall-clock mode: how long a cycle whose state has not come yet waits for it (ns),
    /// parked and unparked by the state intake as it arrives (`state_grace`; 0 = answer what is
    /// there).
    pub grace_ns: i64,
    /// Wall-clock mode: wake this long before each deadline and spin to it (ns; 0 = sleep).
    pub spin_ns: i64,
    /// `publish_tf`: the `/tf` period (ns); the loop marks the command each is due with.
    pub tf_period_ns: Option<i64>,
}

/// What the loop puts on the bus from its own thread.
pub(super) enum OnLoop {
    /// Nothing: it hands every command to the publisher thread.
    Nothing,
    /// `realtime.publish_on_loop` (wall clock): the commands; a state-topic step goes to
    /// the publisher thread only while a state topic is read, a `/tf` one always.
    Commands(Box<CommandOut>, StateReaders),
    /// Simulated time: everything (the I/O thread steps the loop).
    Everything(Box<Publishing>),
}

/// The loop's own state between cycles.
pub(super) struct RtLoop {
    shared: Arc<Shared>,
    core: LoopCore,
    timing: LoopTiming,
    /// What the loop publishes itself.
    on_loop: OnLoop,
    /// With [`OnLoop::Commands`] or [`OnLoop::Everything`]: this cycle's command, published
    /// after its compute time is taken.
    pending: Option<Outgoing>,
    /// When the next `/tf` is due (monotonic ns).
    next_tf_ns: i64,
    period_ns: i64,
    seen: (u64, u64, u64),
    next: i64,
    events: CycleEvents,
    k: u64,
    last_stamp: Option<i64>,
    activation_sent: u64,
}

impl RtLoop {
    /// `on_loop`: what this thread publishes itself (the rest goes to the publisher thread).
    pub fn new(shared: Arc<Shared>, core: LoopCore, timing: LoopTiming, on_loop: OnLoop) -> Self {
        let period_ns = (1e9 / timing.rate_hz).round() as i64;
        Self {
            shared,
            core,
            timing,
            on_loop,
            pending: None,
            next_tf_ns: 0,
            period_ns,
            seen: (0, 0, 0),
            next: now_ns() + period_ns,
            events: CycleEvents::default(),
            k: 0,
            last_stamp: None,
            activation_sent: 0,
        }
    }

    /// Wall clock: run the loop on this thread until `shared.shutdown`.
    pub fn run(mut self) {
        let _ = self.shared.loop_thread.set(std::thread::current());
        while !self.shared.shutdown.load(Relaxed) {
            let t_start = self.wait_for_deadline();
            self.timed_cycle(t_start);
        }
    }

    /// One cycle from `t_start`, its compute time recorded; then what this thread publishes
    /// itself goes on the bus, after the cycle (the allocation-free part) is timed.
    fn timed_cycle(&mut self, t_start: i64) {
        self.cycle(t_start);
        self.shared.stats.compute.record((now_ns() - t_start).max(0) as u64);
        if let Some(o) = self.pending.take() {
            match &self.on_loop {
                OnLoop::Commands(c, _) => c.publish(&o),
                OnLoop::Everything(p) => p.publish(&o),
                OnLoop::Nothing => {}
            }
        }
    }

    /// No spin before the deadlines (the loop is not running SCHED_FIFO).
    pub fn stop_spinning(&mut self) {
        self.timing.spin_ns = 0;
    }

    /// Simulated time: one step for the state the I/O side has just stored (its command
    /// is published before this returns).
    pub fn step_now(&mut self) {
        self.timed_cycle(now_ns());
    }

    /// Sleep to the next absolute deadline (or to `spin_ns` before it, then spin), count lateness and missed periods; then take
    /// the state as it arrives: when this period's state is a little late, wait for it
    /// (woken by the I/O side) up to the grace rather than answer it a period later.
    /// Returns the cycle's start (monotonic ns).
    fn wait_for_deadline(&mut self) -> i64 {
        if matches!(self.on_loop, OnLoop::Nothing) {
            // the publisher takes every command: it looks after each deadline
            self.shared.next_cycle_ns.store(self.next, SeqCst);
        }
        if self.timing.spin_ns > 0 {
            sleep_until_ns(self.next - self.timing.spin_ns);
            while now_ns() < self.next {
                std::hint::spin_loop();
            }
        } else {
            sleep_until_ns(self.next);
        }
        let t_wake = now_ns();
        let late = t_wake - self.next;
        self.shared.stats.jitter.record(late.unsigned_abs());
        if late > self.period_ns {
            let missed = late / self.period_ns;
            self.shared.stats.missed_cycles.fetch_add(missed as u64, Relaxed);
            self.next += missed * self.period_ns;
        }
        self.next += self.period_ns;
        if self.timing.grace_ns > 0 {
            self.grace(t_wake + self.timing.grace_ns);
        }
        now_ns()
    }

    /// Wait (parked: no spinning) until a state newer than the last one is in, or `limit`.
    fn grace(&mut self, limit: i64) {
        let shared = &self.shared;
        shared.waiting_for_state.store(true, SeqCst);
        // (an unpark between this check and the park makes the park return at once)
        while !shared.state.has_newer(self.seen.0) {
            let left = limit - now_ns();
            if left <= 0 {
                break;
            }
            std::thread::park_timeout(Duration::from_nanos(left as u64));
        }
        shared.waiting_for_state.store(false, SeqCst);
    }

    /// One control step from the newest inputs.
    fn cycle(&mut self, t_start: i64) {
        let shared = &self.shared;
        if let Some((s, (cfg, timeout))) = shared.config.try_read_newer(self.seen.2) {
            self.seen.2 = s;
            self.core.apply_config(cfg);
            self.core.set_state_timeout(timeout);
        }
        let st = shared.state.try_read_newer(self.seen.0).map(|(s, v)| {
            self.seen.0 = s;
            v
        });
        let sp = shared.setpoint.try_read_newer(self.seen.1).map(|(s, v)| {
            self.seen.1 = s;
            v
        });
        if let (Some(pl), Some(s), false) = (self.timing.phase.as_mut(), st.as_ref(), self.timing.sim_time) {
            self.next += pl.correction(t_start - s.recv_ns);
            shared.phase_error_ns.store(pl.last_error_ns(), Relaxed);
        }
        let step_dt = match (self.timing.sim_time, st, self.last_stamp) {
            (true, Some(s), Some(l)) if s.stamp_ns > l => (s.stamp_ns - l) as f64 * 1e-9,
            _ => self.period_ns as f64 * 1e-9,
        };
        self.core.set_active(shared.active.load(SeqCst));
        let out = self.core.cycle(t_start, step_dt, st, sp, &mut self.events);
        self.report_goal(&out);
        self.count_events();
        self.emit(out, t_start);
    }

    /// The action goal's verdict and, while it runs, its last cycle (lock-free slots).
    fn report_goal(&self, out: &CycleOutput) {
        if let Some(v) = self.events.verdict {
            self.shared.verdict.write(v);
        }
        if let (Some((token, t_s)), CycleOutput::Command { state, reference, .. }) = (self.core.goal_progress(), out) {
            self.shared.goal_sample.write(GoalSample {
                token,
                t_s,
                state: *state,
                reference: *reference,
            });
        }
    }

    fn count_events(&mut self) {
        let (shared, events) = (&self.shared, &self.events);
        if events.older_state {
            shared.older_states.fetch_add(1, Relaxed);
        }
        if events.became_stale {
            shared.stale_events.fetch_add(1, Relaxed);
            shared.stale.store(true, Relaxed);
        }
        if events.resumed {
            shared.resume_events.fetch_add(1, Relaxed);
            shared.stale.store(false, Relaxed);
        }
        shared.stats.cycles.fetch_add(1, Relaxed);
        if let Some(a) = self.core.activation() {
            if a.seq > self.activation_sent && shared.activation.try_write(a) {
                self.activation_sent = a.seq;
            }
        }
    }

    /// Keep the command for [`Self::timed_cycle`] when this thread publishes it, and hand
    /// the publisher thread what it publishes ([`Self::hand_over`]).
    fn emit(&mut self, out: CycleOutput, t_start: i64) {
        let stats = &self.shared.stats;
        match out {
            CycleOutput::Stale => {
                stats.stale_cycles.fetch_add(1, Relaxed);
            }
            CycleOutput::Inactive => {
                self.shared.inactive_cycles.fetch_add(1, Relaxed);
            }
            CycleOutput::Command {
                state,
                reference,
                command,
            } => {
                let fresh_state = self.last_stamp != Some(state.stamp_ns);
                if !fresh_state {
                    stats.held_cycles.fetch_add(1, Relaxed);
                }
                self.last_stamp = Some(state.stamp_ns);
                if command.saturated.iter().any(|s| *s) {
                    stats.saturated_cycles.fetch_add(1, Relaxed);
                }
                self.k += 1;
                let with_state_topics = self.k % self.timing.every as u64 == 0;
                let with_tf = match self.timing.tf_period_ns {
                    Some(period) if t_start >= self.next_tf_ns => {
                        self.next_tf_ns = t_start + period;
                        true
                    }
                    _ => false,
                };
                // a Copy of fixed-size arrays: no allocation in the loop
                let estimates = if with_state_topics {
                    self.core.controller().estimates()
                } else {
                    None
                };
                if let Some(est) = estimates {
                    // for /diagnostics (kept on contention: the next step's lands)
                    self.shared.estimates.try_write(est);
                }
                let o = Outgoing {
                    state,
                    reference,
                    command,
                    with_state_topics,
                    with_tf,
                    fresh_state,
                    estimates,
                };
                match &self.on_loop {
                    OnLoop::Nothing => self.hand_over(o, self.next),
                    OnLoop::Commands(_, readers) => {
                        self.pending = Some(o);
                        if with_tf || (with_state_topics && readers.any()) {
                            // the publisher's next look: at the next state-topic step
                            let every = self.timing.every.max(1);
                            let since = (self.k % u64::from(every)) as u32;
                            self.hand_over(o, look_ns(self.next, self.period_ns, every, since));
                        }
                    }
                    OnLoop::Everything(_) => self.pending = Some(o),
                }
            }
        }
    }

    /// Push `o` to the publisher thread (dropped and counted when its queue is full) and
    /// tell it when to look next (`next_look_ns`, a deadline); unpark it if it parked for
    /// this one.
    fn hand_over(&self, o: Outgoing, next_look_ns: i64) {
        if !self.shared.outgoing.push(o) {
            self.shared.stats.outgoing_dropped.fetch_add(1, Relaxed);
            return;
        }
        // (stored after the push: a publisher that reads it finds the item; one that read
        // the old deadline parks, and is unparked just below)
        self.shared.next_cycle_ns.store(next_look_ns, SeqCst);
        // (a full fence between the stores and the flag's load: no store→load
        // reordering, so a parked publisher is never missed)
        std::sync::atomic::fence(SeqCst);
        if self.shared.publisher_waiting.load(SeqCst) {
            if let Some(t) = self.shared.publisher_thread.get() {
                t.unpark();
            }
        }
    }
}

/// The deadline (monotonic ns) of the next state-topic step, with the loop's next deadline
/// `next_ns`, period `period_ns`, a state-topic step every `every` commands and `since`
/// commands since the last one (`k mod every`): `next + (every − since − 1)·T` (the command
/// `m` ahead is computed just after `next + (m − 1)·T`). Pure.
pub(super) fn look_ns(next_ns: i64, period_ns: i64, every: u32, since: u32) -> i64 {
    let m = i64::from(every) - i64::from(since);
    next_ns + (m - 1) * period_ns
}

#[cfg(test)]
mod tests {
    use super::look_ns;

    #[test]
    fn the_publisher_looks_at_the_next_state_topic_step() {
        let (next, t) = (1_000_000_000i64, 1_000_000i64);
        // every command: the next cycle's deadline
        assert_eq!(look_ns(next, t, 1, 0), next);
        // every 10th command: at a state-topic step the next one is 10 commands on
        assert_eq!(look_ns(next, t, 10, 0), next + 9 * t);
        // a /tf step 3 commands after a state-topic step: the next one is 7 on (it was
        // announced 10 on, so the publisher slept through it)
        assert_eq!(look_ns(next, t, 10, 3), next + 6 * t);
        assert_eq!(look_ns(next, t, 10, 9), next);
    }
}
