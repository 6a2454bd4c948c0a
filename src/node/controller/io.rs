//! The controller's I/O side (step 5 of start-up): a tokio current-thread loop over the
//! joint states, setpoints, parameter changes, signals and the diagnostics timer. Every
//! input is validated here; a refusal is counted, logged (identical ones at most once a
//! second) and leaves the loop running on its last good state.

use std::sync::atomic::Ordering::Relaxed;
use std::sync::{Arc, Mutex};
use std::time::Duration;

use anyhow::Result;
use futures::StreamExt;
use ros2_client::{Node, ParameterValue};
use tracing::{info, warn};

use super::diagnostics::{diagnostics, Rejections};
use super::rt_loop::{RtLoop, Shared};
use super::{Threads, Topics};
use crate::gains::ParamValue;
use crate::node::iae::IaeMonitor;
use crate::node::loop_core::SetpointCmd;
use crate::node::params::{NodeParams, ParamEvent};
use crate::node::NodeStart;
use crate::ros::msgs::{JointState, JointTrajectory};
use crate::ros::node_params::ControllerParams;
use crate::ros::param_services::ParameterServices;
use crate::ros::setpoint::{state_from_msg, trajectory_from_msg, StateSample};
use crate::rt::clock::now_ns;

/// The I/O side's state.
pub(super) struct Io {
    shared: Arc<Shared>,
    fqn: String,
    /// The validated parameters the node runs with now.
    params: ControllerParams,
    node_params: NodeParams<ControllerParams>,
    /// Simulated time: the loop, stepped here as each state comes in.
    inline: Option<RtLoop>,
    mode: Arc<Mutex<String>>,
    rt_warnings: Arc<Mutex<Vec<String>>>,
    rejections: Rejections,
    /// Stamp and receive time of the last accepted state.
    last_stamp: Option<i64>,
    last_accept_ns: i64,
    iae: IaeMonitor,
    seen_activation: u64,
}

impl Io {
    pub fn new(
        shared: Arc<Shared>,
        start: &NodeStart<ControllerParams>,
        threads: &mut Threads,
        node_params: NodeParams<ControllerParams>,
    ) -> Self {
        Self {
            shared,
            fqn: start.fqn.clone(),
            params: start.params.clone(),
            node_params,
            inline: threads.inline.take(),
            mode: threads.mode.clone(),
            rt_warnings: threads.rt_warnings.clone(),
            rejections: Rejections::default(),
            last_stamp: None,
            last_accept_ns: 0,
            iae: IaeMonitor::new(),
            seen_activation: 0,
        }
    }

    /// The parameters in force.
    pub fn params(&self) -> &ControllerParams {
        &self.params
    }

    /// Until SIGINT or SIGTERM; a last `/diagnostics` status on the way out.
    pub fn run(&mut self, mut node: Node, services: ParameterServices, topics: Topics) -> Result<()> {
        let rt = tokio::runtime::Builder::new_current_thread().enable_all().build()?;
        let local = tokio::task::LocalSet::new();
        local.block_on(&rt, async {
            let spinner = node.spinner()?;
            tokio::task::spawn_local(async move {
                let _ = spinner.spin().await;
            });
            let mut states = Box::pin(topics.states.async_stream());
            let mut trajs = Box::pin(topics.trajectories.async_stream());
            let mut diag_tick = tokio::time::interval(Duration::from_secs_f64(self.params.diagnostics_period_s));
            let mut svc_tick = tokio::time::interval(Duration::from_millis(5));
            use tokio::signal::unix::{signal, SignalKind};
            let mut sigint = signal(SignalKind::interrupt())?;
            let mut sigterm = signal(SignalKind::terminate())?;
            let mut sighup = signal(SignalKind::hangup())?;
            for w in self.rt_warnings.lock().map(|g| g.clone()).unwrap_or_default() {
                warn!("{w}");
            }
            loop {
                tokio::select! {
                    _ = sigint.recv() => break,
                    _ = sigterm.recv() => break,
                    _ = sighup.recv() => self.reload_gains(&node),
                    Some(r) = states.next() => match r {
                        Ok((msg, _)) => self.on_state(&msg),
                        Err(e) => self.rejections.push(format!("joint_states: undecodable message: {e:?}")),
                    },
                    Some(r) = trajs.next() => match r {
                        Ok((msg, _)) => self.on_trajectory(&msg),
                        Err(e) => self.rejections.push(format!("joint_trajectory: undecodable message: {e:?}")),
                    },
                    _ = svc_tick.tick() => self.on_service_tick(&node, &services),
                    _ = diag_tick.tick() => self.publish_diagnostics(&topics),
                }
            }
            self.publish_diagnostics(&topics);
            Ok(())
        })
    }

    /// A joint state: validated, then handed to the loop unless it is older than the last
    /// (in lockstep a repeat is answered again; after a silence an older stamp is a
    /// restarted plant clock).
    fn on_state(&mut self, msg: &JointState) {
        let s = match state_from_msg(msg, &self.params.joint_names, now_ns()) {
            Ok(s) => s,
            Err(e) => return self.rejections.push(e),
        };
        let sim = self.params.use_sim_time;
        // in lockstep the sim repeats a state it got no answer for: answer it again
        let repeat_ok = sim && self.last_stamp == Some(s.stamp_ns);
        // in simulated time, after a silence longer than state_timeout an older stamp is a
        // restarted plant clock, not a late sample: start over
        let silent = sim && s.recv_ns - self.last_accept_ns > (self.params.state_timeout_s * 1e9) as i64;
        let last = self.last_stamp.unwrap_or_default();
        if silent && self.last_stamp.is_some_and(|l| s.stamp_ns < l) {
            info!(
                "joint_states: plant clock restarted ({} ns after {last} ns) after a silence; starting over",
                s.stamp_ns
            );
        }
        if !repeat_ok && !silent && self.last_stamp.is_some_and(|l| s.stamp_ns <= l) {
            self.shared.older_states.fetch_add(1, Relaxed);
            self.rejections.push(format!(
                "joint_states: stamp {} ns is not newer than the last accepted {last} ns (late, duplicated or out of order)",
                s.stamp_ns
            ));
            return;
        }
        self.accept_state(s);
    }

    fn accept_state(&mut self, s: StateSample) {
        let fresh = self.last_stamp != Some(s.stamp_ns);
        self.last_stamp = Some(s.stamp_ns);
        self.last_accept_ns = s.recv_ns;
        self.shared.state.write(s);
        match self.inline.as_mut() {
            Some(l) => l.step_now(),
            None => self.shared.state_arrived(),
        }
        if fresh {
            self.iae.on_state(s.stamp_ns, &s.position);
            let v = self.iae.iae();
            for (i, a) in self.shared.iae_bits.iter().enumerate() {
                a.store(v[i].to_bits(), Relaxed);
            }
        }
    }

    fn on_trajectory(&mut self, msg: &JointTrajectory) {
        match trajectory_from_msg(msg, &self.params.joint_names, &self.params.model.limits()) {
            Ok(Some(t)) => {
                self.shared.setpoint.write(SetpointCmd::Run(t));
                info!("setpoint accepted: {} point(s)", msg.points.len());
            }
            Ok(None) => {
                self.shared.setpoint.write(SetpointCmd::Hold);
                info!("empty setpoint: holding");
            }
            Err(e) => self.rejections.push(e),
        }
    }

    /// SIGHUP: set `gains_file` again, which reloads it through the parameter protocol.
    fn reload_gains(&mut self, node: &Node) {
        match self.node_params.get("gains_file") {
            Some(ParamValue::String(path)) if !path.is_empty() => {
                match node.set_parameter("gains_file", ParameterValue::String(path.clone())) {
                    Ok(()) => info!("SIGHUP: reloaded gains from {path}"),
                    Err(e) => self.rejections.push(format!("reload of {path}: {e}")),
                }
            }
            _ => self
                .rejections
                .push("SIGHUP: no gains_file parameter set, nothing to reload".into()),
        }
    }

    /// Every 5 ms: the IAE monitor's setpoint, the parameter services, applied changes.
    fn on_service_tick(&mut self, node: &Node, services: &ParameterServices) {
        if let Some((s, a)) = self.shared.activation.read().filter(|(s, _)| *s > self.seen_activation) {
            self.seen_activation = s;
            self.iae.on_activation(a);
        }
        services.poll(node);
        while let Some(event) = self.node_params.next(node) {
            match event {
                ParamEvent::Refused(r) => self.rejections.push(r),
                ParamEvent::Applied(a) => self.apply(a.view),
            }
        }
    }

    /// A fresh validated view: to the loop (controller and state timeout) and the I/O side.
    fn apply(&mut self, p: ControllerParams) {
        info!("parameters changed: mode {}, saturate {}", p.mode(), p.saturate);
        if let Ok(mut g) = self.mode.lock() {
            *g = p.mode().to_string();
        }
        self.shared.config.write((p.controller, p.state_timeout_s));
        self.params = p;
    }

    fn publish_diagnostics(&self, topics: &Topics) {
        let md = self.mode.lock().map(|g| g.clone()).unwrap_or_default();
        let _ = topics.diagnostics.publish(diagnostics(
            &self.shared,
            &self.fqn,
            &self.params,
            &self.rejections,
            &md,
        ));
    }
}
