//! The controller's own integral of absolute error, IAE_i = ∫|q_i − q*_i| dt, from the
//! setpoint the loop applied (q* its final target) on, over *every* joint state received
//! (trapezoid rule on the states' header stamps) — the definition the bag analysis uses,
//! so the two can be compared. Runs on the I/O side, fed with each accepted state; a short
//! history covers the states that arrived before it learns which state the loop applied
//! the setpoint on. Pure.

use std::collections::VecDeque;

use nalgebra::Vector3;

use super::loop_core::Activation;

const HISTORY: usize = 1024;

/// Running IAE since the last applied setpoint.
#[derive(Clone, Debug, Default)]
pub struct IaeMonitor {
    history: VecDeque<(i64, Vector3<f64>)>,
    active: Option<Activation>,
    iae: Vector3<f64>,
    last: Option<(i64, Vector3<f64>)>,
}

impl IaeMonitor {
    pub fn new() -> Self {
        Self::default()
    }

    fn add(&mut self, stamp_ns: i64, q: &Vector3<f64>) {
        let Some(a) = self.active else { return };
        if stamp_ns < a.stamp_ns {
            return;
        }
        let e = (q - a.target).abs();
        match self.last {
            Some((t, prev)) if stamp_ns > t => {
                self.iae += (e + prev) * (0.5 * (stamp_ns - t) as f64 * 1e-9);
                self.last = Some((stamp_ns, e));
            }
            Some(_) => {}
            None => self.last = Some((stamp_ns, e)),
        }
    }

    /// A state was accepted (stamps increase).
    pub fn on_state(&mut self, stamp_ns: i64, q: &Vector3<f64>) {
        if self.history.len() == HISTORY {
            self.history.pop_front();
        }
        self.history.push_back((stamp_ns, *q));
        self.add(stamp_ns, q);
    }

    /// The loop applied a (new) setpoint: restart from its state, replaying the history.
    pub fn on_activation(&mut self, a: Activation) {
        if self.active.map(|x| x.seq) == Some(a.seq) {
            return;
        }
        self.active = Some(a);
        self.iae = Vector3::zeros();
        self.last = None;
        let past: Vec<(i64, Vector3<f64>)> = self.history.iter().copied().collect();
        for (t, q) in past {
            self.add(t, &q);
        }
    }

    /// ∫|e| dt per joint (rad·s, m·s) since the applied setpoint (zero before any).
    pub fn iae(&self) -> Vector3<f64> {
        self.iae
    }
}
