//! The `rpp_controller` daemon: ROS I/O on a tokio current-thread runtime, the fixed-rate
//! loop on its own thread, publishing on a third. Hand-offs never block the loop:
//! inputs arrive through [`Slot`]s the loop only `try_lock`s, outputs leave through a
//! bounded channel the loop only `try_send`s to.

use std::collections::VecDeque;
use std::sync::atomic::{AtomicBool, AtomicI64, AtomicU64, Ordering::Relaxed};
use std::sync::mpsc::{sync_channel, Receiver, RecvTimeoutError, SyncSender, TrySendError};
use std::sync::{Arc, Mutex};
use std::time::Duration;

use anyhow::Result;
use futures::StreamExt;
use ros2_client::{NodeName, NodeOptions, ParameterValue};
use tracing::{info, warn};

use super::iae::IaeMonitor;
use super::log_throttle::LogThrottle;
use super::loop_core::{Activation, CycleEvents, CycleOutput, LoopCore, SetpointCmd};
use crate::control::{Command, Controller, ControllerConfig, Estimates, Reference};
use crate::gains::ParamMap;
use crate::node::NodeStart;
use crate::ros::bus::{make_context, qos_publisher, qos_reliable_subscription, qos_stream_subscription, topic};
use crate::ros::msgs::{
    self as m, AdaptiveState, DiagnosticArray, DiagnosticStatus, Float64MultiArray, FuzzyPdState, JointState,
    JointTrajectory, JointTrajectoryControllerState, JointTrajectoryPoint, KeyValue, StringMsg, TfMessage,
};
use crate::ros::node_params::{self as np, CommandInterface, ControllerParams};
use crate::ros::setpoint::{state_from_msg, trajectory_from_msg, StateSample};
use crate::rt::clock::{now_ns, set_min_timer_slack, sleep_until_ns, wall_time};
use crate::rt::handoff::Slot;
use crate::rt::phase::PhaseLock;
use crate::rt::realtime;
use crate::rt::stats::LoopStats;

/// Parameters that can only be set at start-up.
pub const READ_ONLY: &[&str] = &[
    "rate_hz",
    "use_sim_time",
    "realtime.priority",
    "realtime.cpu",
    "realtime.mlockall",
    "phase_lock.enabled",
    "phase_lock.offset",
    "model",
    "joint_names",
    "publish_tf",
    "command_interface",
    "joints",
];

/// What the loop hands to the publisher thread.
#[derive(Clone, Copy, Debug)]
struct Outgoing {
    state: StateSample,
    reference: Reference,
    command: Command,
    with_state_topics: bool,
    /// The adaptive mode's estimates after this step (on state-topic steps only).
    estimates: Option<Estimates>,
}

/// Shared between the I/O side and the loop.
struct Shared {
    state: Slot<StateSample>,
    setpoint: Slot<SetpointCmd>,
    config: Slot<(ControllerConfig, f64)>,
    stats: LoopStats,
    shutdown: AtomicBool,
    stale: AtomicBool,
    stale_events: AtomicU64,
    resume_events: AtomicU64,
    older_states: AtomicU64,
    commands_sent: AtomicU64,
    /// The phase lock's last error (ns; > 0: the cycle came later than wanted after the state).
    phase_error_ns: AtomicI64,
    /// The setpoint the loop applied last (read by the IAE monitor).
    activation: Slot<Activation>,
    /// ∫|e| dt per joint since that setpoint (f64 bits), from the IAE monitor.
    iae_bits: [AtomicU64; 3],
    /// The adaptive mode's newest published estimates (written by the publisher thread).
    estimates: Slot<Estimates>,
}

/// Refusals kept for diagnostics (all counted; identical ones logged at most once a second).
struct Rejections {
    count: u64,
    recent: VecDeque<String>,
    log: LogThrottle,
}

impl Default for Rejections {
    fn default() -> Self {
        Self {
            count: 0,
            recent: VecDeque::new(),
            log: LogThrottle::new(1.0),
        }
    }
}

impl Rejections {
    fn push(&mut self, what: String) {
        let what = crate::ros::setpoint::truncate(&what, 512);
        if let Some(skipped) = self.log.admit(&what, now_ns()) {
            warn!("refused: {}", LogThrottle::line(&what, skipped));
        }
        self.count += 1;
        if self.recent.len() == 8 {
            self.recent.pop_front();
        }
        self.recent.push_back(what);
    }
}

fn stamp(ns: i64) -> m::Time {
    m::Time::from_nanos(ns)
}

/// How the loop is clocked.
struct LoopTiming {
    rate_hz: f64,
    /// One step per new joint state instead of the timer.
    sim_time: bool,
    /// controller_state/fuzzy_state every N commands.
    every: u32,
    /// Phase lock to the states' arrival (wall-clock mode only).
    phase: Option<PhaseLock>,
    /// Wall-clock mode: how long a cycle whose state has not come yet waits for it (ns),
    /// woken by the I/O side as it arrives (a quarter period, at most 250 µs).
    grace_ns: i64,
}

fn run_loop(
    shared: Arc<Shared>,
    mut core: LoopCore,
    timing: LoopTiming,
    out: SyncSender<Outgoing>,
    notify: Option<Receiver<()>>,
) {
    let LoopTiming {
        rate_hz,
        sim_time,
        every,
        mut phase,
        grace_ns,
    } = timing;
    let period_ns = (1e9 / rate_hz).round() as i64;
    let dt = period_ns as f64 * 1e-9;
    let (mut seen_state, mut seen_sp, mut seen_cfg) = (0u64, 0u64, 0u64);
    let mut next = now_ns() + period_ns;
    let mut events = CycleEvents::default();
    let mut k: u64 = 0;
    let mut last_stamp: Option<i64> = None;
    let mut activation_sent = 0u64;
    while !shared.shutdown.load(Relaxed) {
        let t_start;
        match notify.as_ref() {
            Some(rx) if sim_time => {
                // simulated time: one step per new joint state
                match rx.recv_timeout(Duration::from_millis(50)) {
                    Ok(()) => {}
                    Err(RecvTimeoutError::Timeout) => continue,
                    Err(RecvTimeoutError::Disconnected) => break,
                }
                t_start = now_ns();
            }
            arrival => {
                sleep_until_ns(next);
                let t_wake = now_ns();
                let late = t_wake - next;
                shared.stats.jitter.record(late.unsigned_abs());
                if late > period_ns {
                    let missed = late / period_ns;
                    shared.stats.missed_cycles.fetch_add(missed as u64, Relaxed);
                    next += missed * period_ns;
                }
                next += period_ns;
                // take the state as it arrives: when this period's state is a little late, wait
                // for it (woken by the I/O side) rather than answer it a whole period later
                if let Some(rx) = arrival {
                    let limit = t_wake + grace_ns;
                    while !shared.state.has_newer(seen_state) {
                        let left = limit - now_ns();
                        if left <= 0 || rx.recv_timeout(Duration::from_nanos(left as u64)).is_err() {
                            break;
                        }
                    }
                }
                t_start = now_ns();
            }
        }
        if let Some((s, (cfg, timeout))) = shared.config.try_read_newer(seen_cfg) {
            seen_cfg = s;
            core.apply_config(cfg);
            core.set_state_timeout(timeout);
        }
        let st = shared.state.try_read_newer(seen_state).map(|(s, v)| {
            seen_state = s;
            v
        });
        let sp = shared.setpoint.try_read_newer(seen_sp).map(|(s, v)| {
            seen_sp = s;
            v
        });
        if let (Some(pl), Some(s), false) = (phase.as_mut(), st.as_ref(), sim_time) {
            next += pl.correction(t_start - s.recv_ns);
            shared.phase_error_ns.store(pl.last_error_ns(), Relaxed);
        }
        let step_dt = match (sim_time, st, last_stamp) {
            (true, Some(s), Some(l)) if s.stamp_ns > l => (s.stamp_ns - l) as f64 * 1e-9,
            _ => dt,
        };
        let out_cycle = core.cycle(t_start, step_dt, st, sp, &mut events);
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
        if let Some(a) = core.activation() {
            if a.seq > activation_sent && shared.activation.try_write(a) {
                activation_sent = a.seq;
            }
        }
        match out_cycle {
            CycleOutput::Stale => {
                shared.stats.stale_cycles.fetch_add(1, Relaxed);
            }
            CycleOutput::Command {
                state,
                reference,
                command,
            } => {
                last_stamp = Some(state.stamp_ns);
                if command.saturated.iter().any(|s| *s) {
                    shared.stats.saturated_cycles.fetch_add(1, Relaxed);
                }
                k += 1;
                let with_state_topics = k % every as u64 == 0;
                let o = Outgoing {
                    state,
                    reference,
                    command,
                    with_state_topics,
                    // a Copy of fixed-size arrays: no allocation in the loop
                    estimates: if with_state_topics {
                        core.controller().estimates()
                    } else {
                        None
                    },
                };
                if let Err(TrySendError::Full(_)) = out.try_send(o) {
                    shared.stats.outgoing_dropped.fetch_add(1, Relaxed);
                }
            }
        }
        shared.stats.compute.record((now_ns() - t_start).max(0) as u64);
    }
}

/// `joint_commands` as `command_interface` says.
enum CommandPublisher {
    /// `sensor_msgs/JointState`: `name` = `joint_names`, `effort` in that order.
    JointState(ros2_client::Publisher<JointState>),
    /// `std_msgs/Float64MultiArray`: `data[k]` = effort of `joint_names[order[k]]` (`joints`).
    Array(ros2_client::Publisher<Float64MultiArray>, [usize; 3]),
}

impl CommandPublisher {
    fn publish(&self, header: &m::Header, names: &[String], effort: &nalgebra::Vector3<f64>) -> bool {
        match self {
            Self::JointState(p) => p
                .publish(JointState {
                    header: header.clone(),
                    name: names.to_vec(),
                    position: vec![],
                    velocity: vec![],
                    effort: effort.as_slice().to_vec(),
                })
                .is_ok(),
            Self::Array(p, order) => p
                .publish(Float64MultiArray {
                    layout: Default::default(),
                    data: order.iter().map(|&i| effort[i]).collect(),
                })
                .is_ok(),
        }
    }
}

struct Publishers {
    command: CommandPublisher,
    state: ros2_client::Publisher<JointTrajectoryControllerState>,
    fuzzy: ros2_client::Publisher<FuzzyPdState>,
    adaptive: ros2_client::Publisher<AdaptiveState>,
    /// `/tf` (publish_tf): publisher, base height, period and next time (monotonic ns).
    tf: Option<(ros2_client::Publisher<TfMessage>, f64, i64)>,
}

fn run_publisher(
    shared: Arc<Shared>,
    pubs: Publishers,
    names: [String; 3],
    mode: Arc<Mutex<String>>,
    initial_theta: Vec<f64>,
    rx: Receiver<Outgoing>,
) {
    let names: Vec<String> = names.to_vec();
    let mut next_tf_ns = 0i64;
    while let Ok(o) = rx.recv() {
        let header = m::Header {
            stamp: stamp(o.state.stamp_ns),
            frame_id: String::new(),
        };
        if let Some((tf, base_height_m, period_ns)) = &pubs.tf {
            let now = now_ns();
            if now >= next_tf_ns {
                next_tf_ns = now + period_ns;
                let mut transforms = crate::view::tf::link_transforms(*base_height_m, &o.state.position, header.stamp);
                transforms.push(crate::view::tf::setpoint_transform(
                    *base_height_m,
                    &o.reference.position,
                    header.stamp,
                ));
                let _ = tf.publish(TfMessage { transforms });
            }
        }
        if !pubs.command.publish(&header, &names, &o.command.effort) {
            shared.stats.outgoing_dropped.fetch_add(1, Relaxed);
        } else {
            shared.commands_sent.fetch_add(1, Relaxed);
        }
        shared.stats.latency.record((now_ns() - o.state.recv_ns).max(0) as u64);
        if !o.with_state_topics {
            continue;
        }
        let v = |x: &nalgebra::Vector3<f64>| x.as_slice().to_vec();
        let point = |p: Vec<f64>, vel: Vec<f64>| JointTrajectoryPoint {
            positions: p,
            velocities: vel,
            ..Default::default()
        };
        let cs = JointTrajectoryControllerState {
            header: header.clone(),
            joint_names: names.clone(),
            reference: JointTrajectoryPoint {
                positions: v(&o.reference.position),
                velocities: v(&o.reference.velocity),
                accelerations: v(&o.reference.acceleration),
                ..Default::default()
            },
            feedback: point(v(&o.state.position), v(&o.state.velocity)),
            error: point(v(&o.command.error), v(&o.command.error_rate)),
            output: JointTrajectoryPoint {
                effort: v(&o.command.effort),
                ..Default::default()
            },
            speed_scaling_factor: 1.0,
            ..Default::default()
        };
        let _ = pubs.state.publish(cs);
        if let Some(est) = o.estimates {
            shared.estimates.write(est);
            let ad = AdaptiveState {
                header: header.clone(),
                names: est.names.iter().map(|n| n.to_string()).collect(),
                estimates: est.values.to_vec(),
                lower: est.lower.to_vec(),
                upper: est.upper.to_vec(),
                initial: initial_theta.clone(),
                joint_names: names.clone(),
                sliding: v(&o.command.sliding),
            };
            let _ = pubs.adaptive.publish(ad);
        }
        let fz = FuzzyPdState {
            header,
            joint_names: names.clone(),
            mode: mode.lock().map(|g| g.clone()).unwrap_or_default(),
            kp: v(&o.command.kp),
            kd: v(&o.command.kd),
            dw1: v(&o.command.dw1),
            dw2: v(&o.command.dw2),
            saturated: o.command.saturated.to_vec(),
            effort_unsaturated: v(&o.command.effort_unsaturated),
        };
        let _ = pubs.fuzzy.publish(fz);
    }
}

fn kv(k: &str, v: impl ToString) -> KeyValue {
    KeyValue {
        key: k.to_string(),
        value: v.to_string(),
    }
}

fn diagnostics(shared: &Shared, fqn: &str, p: &ControllerParams, rej: &Rejections, mode: &str) -> DiagnosticArray {
    let s = shared.stats.snapshot();
    let stale = shared.stale.load(Relaxed);
    let (level, message) = if stale {
        (
            DiagnosticStatus::WARN,
            "no fresh joint state: not commanding".to_string(),
        )
    } else if s.missed_cycles > 0 && s.missed_cycles * 1000 > s.cycles {
        (DiagnosticStatus::WARN, "missing more than 0.1 % of cycles".to_string())
    } else {
        (DiagnosticStatus::OK, "running".to_string())
    };
    let mut values = vec![
        kv("mode", mode),
        kv("rate_hz", p.rate_hz),
        kv("watchdog", if stale { "stale" } else { "ok" }),
        kv("state_timeout_s", p.state_timeout_s),
        kv("cycles", s.cycles),
        kv("missed_cycles", s.missed_cycles),
        kv("stale_cycles", s.stale_cycles),
        kv("saturated_cycles", s.saturated_cycles),
        kv("outgoing_dropped", s.outgoing_dropped),
        kv("commands_sent", shared.commands_sent.load(Relaxed)),
        kv("stale_events", shared.stale_events.load(Relaxed)),
        kv("resume_events", shared.resume_events.load(Relaxed)),
        kv("older_states_discarded", shared.older_states.load(Relaxed)),
        kv("jitter_p50_us", format!("{:.2}", s.jitter.p50_us)),
        kv("jitter_p99_us", format!("{:.2}", s.jitter.p99_us)),
        kv("jitter_max_us", format!("{:.2}", s.jitter.max_us)),
        kv("compute_p50_us", format!("{:.2}", s.compute.p50_us)),
        kv("compute_p99_us", format!("{:.2}", s.compute.p99_us)),
        kv("latency_p50_us", format!("{:.2}", s.latency.p50_us)),
        kv("latency_p99_us", format!("{:.2}", s.latency.p99_us)),
        kv("latency_max_us", format!("{:.2}", s.latency.max_us)),
        kv("phase_lock", if p.phase_lock && !p.use_sim_time { "on" } else { "off" }),
        kv(
            "phase_error_us",
            format!("{:.1}", shared.phase_error_ns.load(Relaxed) as f64 * 1e-3),
        ),
        kv("rejected_inputs", rej.count),
    ];
    for (i, n) in p.joint_names.iter().enumerate() {
        values.push(kv(
            &format!("iae_{n}"),
            format!("{:?}", f64::from_bits(shared.iae_bits[i].load(Relaxed))),
        ));
    }
    if mode == "adaptive" {
        if let Some((_, est)) = shared.estimates.read() {
            // one key per estimated parameter, and which of them sit on a bound of the box
            let mut at_bound = Vec::new();
            for k in 0..est.names.len() {
                values.push(kv(
                    &format!("adaptive.{}", est.names[k]),
                    format!("{:?}", est.values[k]),
                ));
                if est.values[k] <= est.lower[k] || est.values[k] >= est.upper[k] {
                    at_bound.push(est.names[k]);
                }
            }
            values.push(kv("adaptive.at_bound", at_bound.join(",")));
        }
    }
    if let Some(last) = rej.recent.back() {
        values.push(kv("last_rejection", last));
    }
    let (sec, nanosec) = wall_time();
    DiagnosticArray {
        header: m::Header {
            stamp: m::Time { sec, nanosec },
            frame_id: String::new(),
        },
        status: vec![DiagnosticStatus {
            level,
            name: format!("{fqn}: control loop"),
            message,
            hardware_id: "rpp_arm".into(),
            values,
        }],
    }
}

/// Validate a parameter change against the whole set (returns the new map and view);
/// the error is the reason `set_parameters` gives, naming the parameter.
pub fn candidate(
    current: &ParamMap,
    name: &str,
    value: &ParameterValue,
    fqn: &str,
) -> Result<(ParamMap, ControllerParams), String> {
    if READ_ONLY.contains(&name) {
        return Err(format!(
            "`{name}` is read-only at run time: restart the node to change it"
        ));
    }
    let Some(v) = np::from_ros(value) else {
        return Err(format!("`{name}`: unsupported value type"));
    };
    let mut map = current.clone();
    if let Some(old) = map.get(name) {
        if std::mem::discriminant(old) != std::mem::discriminant(&v)
            && !matches!(
                (old, &v),
                (
                    crate::gains::ParamValue::Double(_),
                    crate::gains::ParamValue::Integer(_)
                )
            )
        {
            return Err(format!(
                "`{name}` must be a {}, got a {}",
                old.type_name(),
                v.type_name()
            ));
        }
    } else {
        return Err(format!("`{name}` is not a parameter of this node"));
    }
    map.insert(name.to_string(), v.clone());
    if name == "gains_file" {
        if let crate::gains::ParamValue::String(path) = &v {
            if !path.is_empty() {
                np::apply_gains_file(&mut map, std::path::Path::new(path), fqn).map_err(|e| e.to_string())?;
            }
        }
    }
    let p = ControllerParams::from_map(&map).map_err(|e| e.to_string())?;
    Ok((map, p))
}

/// Run the daemon with the process arguments (`--ros-args …` as ros2 run/launch pass them).
pub fn main(argv: Vec<String>) -> Result<()> {
    let NodeStart {
        args,
        name,
        ns,
        fqn,
        map,
        params,
    } = NodeStart::from_argv_completed(
        argv,
        "rpp_controller",
        np::controller_defaults(),
        np::complete_controller_params,
        ControllerParams::from_map,
    )?;
    let (ctx, domain) = make_context()?;
    info!(
        "{fqn}: domain {domain}, mode {}, rate {} Hz, model {}, sim time {}, phase lock {}",
        params.mode(),
        params.rate_hz,
        params.model_spec,
        params.use_sim_time,
        if params.phase_lock && !params.use_sim_time {
            format!("{:.1} µs after each state", params.phase_lock_offset_s * 1e6)
        } else {
            "off".to_string()
        }
    );

    // Parameters: declared with their current values; changes are validated against the
    // whole set and then forwarded to the loop.
    let current = Arc::new(Mutex::new(map.clone()));
    // (previous map, new map, new view): the I/O loop mirrors values a gain file changed
    // back into the node's declared parameters
    let (param_tx, param_rx) = std::sync::mpsc::channel::<(ParamMap, ParamMap, ControllerParams)>();
    // true while the node writes back values it already validated (a gain file's)
    let syncing = Arc::new(AtomicBool::new(false));
    let mut opts = NodeOptions::new().enable_rosout(true).start_parameter_services(false);
    for (k, v) in &map {
        opts = opts.declare_parameter(k, np::to_ros(v));
    }
    let (cur_v, fqn_v) = (current.clone(), fqn.clone());
    let pending_change: Arc<Mutex<Option<(ParamMap, ControllerParams)>>> = Arc::new(Mutex::new(None));
    let pend_v = pending_change.clone();
    let rejected_params: Arc<Mutex<Vec<String>>> = Arc::new(Mutex::new(Vec::new()));
    let rej_v = rejected_params.clone();
    let startup_done = Arc::new(AtomicBool::new(false));
    let started_v = startup_done.clone();
    let sync_v = syncing.clone();
    opts = opts.parameter_validator(Box::new(move |pname, value| {
        if !started_v.load(Relaxed) || sync_v.load(Relaxed) {
            return Ok(()); // start-up declaration or write-back: validated as a whole already
        }
        let cur = cur_v.lock().map_err(|_| "internal lock error".to_string())?.clone();
        match candidate(&cur, pname, value, &fqn_v) {
            Ok(c) => {
                if let Ok(mut g) = pend_v.lock() {
                    *g = Some(c);
                }
                Ok(())
            }
            Err(e) => {
                if let Ok(mut g) = rej_v.lock() {
                    g.push(format!("parameter {pname}: {e}"));
                }
                Err(e)
            }
        }
    }));
    let (cur_a, pend_a) = (current.clone(), pending_change.clone());
    let started = startup_done.clone();
    let sync_a = syncing.clone();
    opts = opts.parameter_set_action(Box::new(move |_pname, _value| {
        if !started.load(Relaxed) || sync_a.load(Relaxed) {
            return Ok(());
        }
        let change = pend_a.lock().ok().and_then(|mut g| g.take());
        if let Some((map, p)) = change {
            let old = match cur_a.lock() {
                Ok(mut g) => std::mem::replace(&mut *g, map.clone()),
                Err(_) => ParamMap::new(),
            };
            let _ = param_tx.send((old, map, p));
        }
        Ok(())
    }));
    let mut node = ctx.new_node(NodeName::new(&ns, &name)?, opts)?;
    startup_done.store(true, Relaxed);
    let services =
        crate::ros::param_services::ParameterServices::new(&mut node)?.with_describer(Arc::new(|n: &str| {
            np::controller_description(n).map(|(description, constraints)| crate::ros::param_services::ParameterInfo {
                description,
                constraints,
                read_only: READ_ONLY.contains(&n),
            })
        }));

    let resolve = |t: &str| args.resolve_topic(t, &ns);
    // in simulated time every state must be answered (lockstep), so the stream is reliable
    let state_qos = if params.use_sim_time {
        qos_reliable_subscription(10)
    } else {
        qos_stream_subscription(10)
    };
    let t_states = topic(
        &mut node,
        &resolve("joint_states"),
        "sensor_msgs",
        "JointState",
        &state_qos,
    )?;
    let (cmd_pkg, cmd_type) = match params.command_interface {
        CommandInterface::JointState => ("sensor_msgs", "JointState"),
        CommandInterface::Float64MultiArray => ("std_msgs", "Float64MultiArray"),
    };
    let t_cmd = topic(
        &mut node,
        &resolve("joint_commands"),
        cmd_pkg,
        cmd_type,
        &qos_publisher(10),
    )?;
    let t_traj = topic(
        &mut node,
        &resolve(&format!("{name}/joint_trajectory")),
        "trajectory_msgs",
        "JointTrajectory",
        &qos_reliable_subscription(10),
    )?;
    let t_cs = topic(
        &mut node,
        &resolve(&format!("{name}/controller_state")),
        "control_msgs",
        "JointTrajectoryControllerState",
        &qos_publisher(10),
    )?;
    let t_fz = topic(
        &mut node,
        &resolve(&format!("{name}/fuzzy_state")),
        "rpp_msgs",
        "FuzzyPdState",
        &qos_publisher(10),
    )?;
    let t_ad = topic(
        &mut node,
        &resolve(&format!("{name}/adaptive_state")),
        "rpp_msgs",
        "AdaptiveState",
        &qos_publisher(10),
    )?;
    let t_diag = topic(
        &mut node,
        &resolve("/diagnostics"),
        "diagnostic_msgs",
        "DiagnosticArray",
        &qos_publisher(10),
    )?;
    let sub_states = node.create_subscription::<JointState>(&t_states, None)?;
    let sub_traj = node.create_subscription::<JointTrajectory>(&t_traj, None)?;
    // /tf and robot_description (transient local) when publish_tf
    let (tf, _pub_description) = if params.publish_tf {
        let t_tf = topic(&mut node, "/tf", "tf2_msgs", "TFMessage", &qos_publisher(10))?;
        let desc_qos = qos_publisher(1).durability(ros2_client::qos::Durability::TransientLocal);
        let t_desc = topic(
            &mut node,
            &resolve("robot_description"),
            "std_msgs",
            "String",
            &desc_qos,
        )?;
        let pub_desc = node.create_publisher::<StringMsg>(&t_desc, None)?;
        let _ = pub_desc.publish(StringMsg {
            data: crate::model::urdf::to_urdf(&params.model),
        });
        let tf = node.create_publisher::<TfMessage>(&t_tf, None)?;
        let period_ns = (crate::ros::node_params::SIM_TF_PERIOD_S * 1e9) as i64;
        (Some((tf, params.model.base_height_m, period_ns)), Some(pub_desc))
    } else {
        (None, None)
    };
    let pubs = Publishers {
        command: match params.command_interface {
            CommandInterface::JointState => CommandPublisher::JointState(node.create_publisher(&t_cmd, None)?),
            CommandInterface::Float64MultiArray => {
                CommandPublisher::Array(node.create_publisher(&t_cmd, None)?, params.command_order)
            }
        },
        state: node.create_publisher(&t_cs, None)?,
        fuzzy: node.create_publisher(&t_fz, None)?,
        adaptive: node.create_publisher(&t_ad, None)?,
        tf,
    };
    let pub_diag = node.create_publisher::<DiagnosticArray>(&t_diag, None)?;

    let shared = Arc::new(Shared {
        state: Slot::new(),
        setpoint: Slot::new(),
        config: Slot::new(),
        stats: LoopStats::default(),
        shutdown: AtomicBool::new(false),
        stale: AtomicBool::new(true),
        stale_events: AtomicU64::new(0),
        resume_events: AtomicU64::new(0),
        older_states: AtomicU64::new(0),
        commands_sent: AtomicU64::new(0),
        phase_error_ns: AtomicI64::new(0),
        activation: Slot::new(),
        iae_bits: [AtomicU64::new(0), AtomicU64::new(0), AtomicU64::new(0)],
        estimates: Slot::new(),
    });
    let controller = Controller::new(params.controller)?;
    let core = LoopCore::new(controller, params.state_timeout_s, params.use_sim_time);
    let (out_tx, out_rx) = sync_channel::<Outgoing>(256);
    // a token per accepted state: drives the loop in simulated time, wakes a cycle waiting
    // for a late state in wall-clock time
    let (notify_tx, notify_rx) = {
        let (t, r) = sync_channel::<()>(1);
        (Some(t), Some(r))
    };
    let mode = Arc::new(Mutex::new(params.mode().to_string()));
    let rt_warnings = Arc::new(Mutex::new(Vec::<String>::new()));
    let loop_thread = {
        let (shared, rate, sim, every, rtw) = (
            shared.clone(),
            params.rate_hz,
            params.use_sim_time,
            params.state_publish_every,
            rt_warnings.clone(),
        );
        let (prio, cpu, lock) = (params.realtime_priority, params.realtime_cpu, params.realtime_mlockall);
        let phase = params.phase_lock.then(|| {
            PhaseLock::new(
                (1e9 / params.rate_hz).round() as i64,
                (params.phase_lock_offset_s * 1e9).round() as i64,
            )
        });
        std::thread::Builder::new()
            .name("rpp_control_loop".into())
            .spawn(move || {
                set_min_timer_slack();
                let w = realtime::apply(prio, cpu, lock);
                if let Ok(mut g) = rtw.lock() {
                    *g = w;
                }
                let timing = LoopTiming {
                    rate_hz: rate,
                    sim_time: sim,
                    every,
                    phase,
                    grace_ns: ((0.25e9 / rate) as i64).min(250_000),
                };
                run_loop(shared, core, timing, out_tx, notify_rx)
            })?
    };
    let pub_thread = {
        let (shared, names, mode) = (shared.clone(), params.joint_names.clone(), mode.clone());
        let initial_theta: Vec<f64> = crate::control::regressor::theta_of(&params.controller.model)
            .iter()
            .copied()
            .collect();
        // with a real-time loop, the thread that hands its commands to DDS runs just below it
        // (SCHED_FIFO priority − 1), so a command is not left waiting behind ordinary threads;
        // it blocks between commands, so it cannot starve them. A refusal was already reported
        // for the loop.
        let pub_priority = params.realtime_priority - 1;
        std::thread::Builder::new()
            .name("rpp_publisher".into())
            .spawn(move || {
                if pub_priority > 0 {
                    let _ = realtime::apply(pub_priority, -1, false);
                }
                run_publisher(shared, pubs, names, mode, initial_theta, out_rx)
            })?
    };

    let rt = tokio::runtime::Builder::new_current_thread().enable_all().build()?;
    let local = tokio::task::LocalSet::new();
    let mut params_now = params.clone();
    let result: Result<()> = local.block_on(&rt, async {
        let spinner = node.spinner()?;
        tokio::task::spawn_local(async move {
            let _ = spinner.spin().await;
        });
        let mut states = Box::pin(sub_states.async_stream());
        let mut trajs = Box::pin(sub_traj.async_stream());
        let mut rejections = Rejections::default();
        let mut diag_tick = tokio::time::interval(Duration::from_secs_f64(params_now.diagnostics_period_s));
        let mut svc_tick = tokio::time::interval(Duration::from_millis(5));
        let mut sigint = tokio::signal::unix::signal(tokio::signal::unix::SignalKind::interrupt())?;
        let mut sigterm = tokio::signal::unix::signal(tokio::signal::unix::SignalKind::terminate())?;
        let mut sighup = tokio::signal::unix::signal(tokio::signal::unix::SignalKind::hangup())?;
        let mut last_stamp: Option<i64> = None;
        let mut last_accept_ns: i64 = 0;
        let mut iae = IaeMonitor::new();
        let mut seen_activation = 0u64;
        for w in rt_warnings.lock().map(|g| g.clone()).unwrap_or_default() {
            warn!("{w}");
        }
        loop {
            tokio::select! {
                _ = sigint.recv() => break,
                _ = sigterm.recv() => break,
                _ = sighup.recv() => {
                    let gf = current.lock().ok().and_then(|g| match g.get("gains_file") { Some(crate::gains::ParamValue::String(s)) => Some(s.clone()), _ => None });
                    match gf.filter(|s| !s.is_empty()) {
                        Some(path) => match node.set_parameter("gains_file", ParameterValue::String(path.clone())) {
                            Ok(()) => info!("SIGHUP: reloaded gains from {path}"),
                            Err(e) => rejections.push(format!("reload of {path}: {e}")),
                        },
                        None => rejections.push("SIGHUP: no gains_file parameter set, nothing to reload".into()),
                    }
                }
                Some(r) = states.next() => match r {
                    Ok((msg, _info)) => match state_from_msg(&msg, &params_now.joint_names, now_ns()) {
                        Ok(s) => {
                            // in lockstep the sim repeats a state it got no answer for: answer it again
                            let repeat_ok = params_now.use_sim_time && last_stamp == Some(s.stamp_ns);
                            // in simulated time, after a silence longer than state_timeout an older
                            // stamp is a restarted plant clock, not a late sample: start over
                            let silent = params_now.use_sim_time
                                && s.recv_ns - last_accept_ns > (params_now.state_timeout_s * 1e9) as i64;
                            if silent && last_stamp.is_some_and(|l| s.stamp_ns < l) {
                                info!("joint_states: plant clock restarted ({} ns after {} ns) after a silence; starting over", s.stamp_ns, last_stamp.unwrap_or_default());
                            }
                            if !repeat_ok && !silent && last_stamp.is_some_and(|l| s.stamp_ns <= l) {
                                shared.older_states.fetch_add(1, Relaxed);
                                rejections.push(format!("joint_states: stamp {} ns is not newer than the last accepted {} ns (late, duplicated or out of order)", s.stamp_ns, last_stamp.unwrap_or_default()));
                            } else {
                                let fresh = last_stamp != Some(s.stamp_ns);
                                last_stamp = Some(s.stamp_ns);
                                last_accept_ns = s.recv_ns;
                                shared.state.write(s);
                                if let Some(t) = notify_tx.as_ref() {
                                    let _ = t.try_send(());
                                }
                                if fresh {
                                    iae.on_state(s.stamp_ns, &s.position);
                                    let v = iae.iae();
                                    for (i, a) in shared.iae_bits.iter().enumerate() {
                                        a.store(v[i].to_bits(), Relaxed);
                                    }
                                }
                            }
                        }
                        Err(e) => rejections.push(e),
                    },
                    Err(e) => rejections.push(format!("joint_states: undecodable message: {e:?}")),
                },
                Some(r) = trajs.next() => match r {
                    Ok((msg, _)) => match trajectory_from_msg(&msg, &params_now.joint_names, &params_now.model.limits()) {
                        Ok(Some(t)) => { shared.setpoint.write(SetpointCmd::Run(t)); info!("setpoint accepted: {} point(s)", msg.points.len()); }
                        Ok(None) => { shared.setpoint.write(SetpointCmd::Hold); info!("empty setpoint: holding"); }
                        Err(e) => rejections.push(e),
                    },
                    Err(e) => rejections.push(format!("joint_trajectory: undecodable message: {e:?}")),
                },
                _ = svc_tick.tick() => {
                    if let Some((s, a)) = shared.activation.read().filter(|(s, _)| *s > seen_activation) {
                        seen_activation = s;
                        iae.on_activation(a);
                    }
                    services.poll(&node);
                    if let Ok(mut g) = rejected_params.lock() {
                        for r in g.drain(..) {
                            rejections.push(r);
                        }
                    }
                    while let Ok((old, new, p)) = param_rx.try_recv() {
                        info!("parameters changed: mode {}, saturate {}", p.mode(), p.saturate);
                        // values that came with a gain file: make `ros2 param get` show them
                        syncing.store(true, Relaxed);
                        for (k, v) in &new {
                            if old.get(k) != Some(v) && node.get_parameter(k).and_then(|x| np::from_ros(&x)).as_ref() != Some(v) {
                                if let Err(e) = node.set_parameter(k, np::to_ros(v)) {
                                    warn!("could not mirror parameter {k}: {e}");
                                }
                            }
                        }
                        syncing.store(false, Relaxed);
                        if let Ok(mut g) = mode.lock() {
                            *g = p.mode().to_string();
                        }
                        shared.config.write((p.controller, p.state_timeout_s));
                        params_now = p;
                    }
                }
                _ = diag_tick.tick() => {
                    let md = mode.lock().map(|g| g.clone()).unwrap_or_default();
                    let _ = pub_diag.publish(diagnostics(&shared, &fqn, &params_now, &rejections, &md));
                }
            }
        }
        let md = mode.lock().map(|g| g.clone()).unwrap_or_default();
        let _ = pub_diag.publish(diagnostics(&shared, &fqn, &params_now, &rejections, &md));
        Ok(())
    });
    shared.shutdown.store(true, Relaxed);
    let _ = loop_thread.join();
    let _ = pub_thread.join();
    let snap = shared.stats.snapshot();
    let line = snap.summary_line(params_now.rate_hz);
    info!("{fqn}: {line}");
    println!("{fqn}: {line}");
    result
}
