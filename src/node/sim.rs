//! The `rpp_sim` node: the core's plant (same model, same RK4, same end stops as the
//! offline episode) on the bus. Wall-clock mode integrates in real time at `rate_hz`;
//! simulated-time mode publishes `/clock` and, in lockstep, advances only when the
//! command answering its last state has arrived, so a closed loop over the bus
//! reproduces the offline episode sample for sample.

use std::sync::atomic::{AtomicBool, AtomicU64, Ordering::Relaxed};
use std::sync::mpsc::{sync_channel, Receiver, RecvTimeoutError};
use std::sync::{Arc, Mutex};
use std::time::Duration;

use anyhow::Result;
use futures::StreamExt;
use nalgebra::Vector3;
use ros2_client::{NodeName, NodeOptions};
use tracing::{info, warn};

use super::log_throttle::LogThrottle;
use crate::model::JointState as PlantState;
use crate::node::NodeStart;
use crate::ros::bus::{make_context, qos_publisher, qos_reliable_subscription, qos_stream_subscription, topic};
use crate::ros::msgs::{
    self as m, Clock, DiagnosticArray, DiagnosticStatus, Float64MultiArray, JointState, KeyValue, StringMsg, TfMessage,
};
use crate::ros::node_params::{self as np, CommandInterface, SimParams, TimeoutAction};
use crate::rt::clock::{now_ns, set_min_timer_slack, sleep_until_ns, wall_time};
use crate::rt::handoff::Slot;
use crate::sim::episode::Noise;
use crate::sim::Plant;

/// A validated command (model order).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CommandSample {
    pub effort: Vector3<f64>,
    pub stamp_ns: i64,
    pub recv_ns: i64,
}

/// Validate a `joint_commands` message: efforts for our three joints, matched by name.
pub fn command_from_msg(msg: &JointState, joints: &[String; 3], recv_ns: i64) -> Result<CommandSample, String> {
    if msg.effort.len() != msg.name.len() {
        return Err(format!(
            "joint_commands: effort has {} values for {} names",
            msg.effort.len(),
            msg.name.len()
        ));
    }
    let mut effort = Vector3::zeros();
    for (i, j) in joints.iter().enumerate() {
        let Some(k) = msg.name.iter().position(|n| n == j) else {
            return Err(format!(
                "joint_commands: joint `{j}` missing (got: {})",
                crate::ros::setpoint::name_list(&msg.name)
            ));
        };
        if msg.name.iter().filter(|n| *n == j).count() > 1 {
            return Err(format!("joint_commands: joint `{j}` named more than once"));
        }
        let e = msg.effort[k];
        if !e.is_finite() {
            return Err(format!("joint_commands: effort of `{j}` = {e} is not finite"));
        }
        effort[i] = e;
    }
    let st = &msg.header.stamp;
    Ok(CommandSample {
        effort,
        stamp_ns: st.sec as i64 * 1_000_000_000 + st.nanosec as i64,
        recv_ns,
    })
}

/// Validate a `std_msgs/Float64MultiArray` command (ros2_control's
/// `JointGroupEffortController` layout): `data[k]` is the effort of joint
/// `joints[order[k]]`. It carries no stamp: `stamp_ns` is the wall time it arrived
/// (`wall_ns`), so its age counts from then.
pub fn command_from_array(
    msg: &crate::ros::msgs::Float64MultiArray,
    joints: &[String; 3],
    order: &[usize; 3],
    recv_ns: i64,
    wall_ns: i64,
) -> Result<CommandSample, String> {
    if msg.data.len() != 3 {
        return Err(format!(
            "joint_commands: Float64MultiArray has {} values, needs 3 (joints {:?})",
            msg.data.len(),
            order.map(|i| joints[i].as_str())
        ));
    }
    let mut effort = Vector3::zeros();
    for (k, &i) in order.iter().enumerate() {
        let e = msg.data[k];
        if !e.is_finite() {
            return Err(format!(
                "joint_commands: data[{k}] (effort of `{}`) = {e} is not finite",
                joints[i]
            ));
        }
        effort[i] = e;
    }
    Ok(CommandSample {
        effort,
        stamp_ns: wall_ns,
        recv_ns,
    })
}

/// The disturbance force acting at plant time `t_s` (zero before `disturbance.start`).
pub fn disturbance_at(p: &SimParams, t_s: f64) -> Vector3<f64> {
    if t_s >= p.disturbance_start_s {
        p.disturbance_effort
    } else {
        Vector3::zeros()
    }
}

/// The force the plant feels when commands have timed out.
pub fn timeout_force(plant: &Plant, action: TimeoutAction, brake_rate: f64, x: &PlantState) -> Vector3<f64> {
    match action {
        TimeoutAction::ZeroEffort => Vector3::zeros(),
        // viscous brake holding against gravity: τ = G(q) − D(q) b q̇
        TimeoutAction::Brake => {
            let d = &plant.dynamics;
            d.gravity(&x.position) - d.mass_diagonal(&x.position).component_mul(&x.velocity) * brake_rate
        }
    }
}

struct Shared {
    command: Slot<CommandSample>,
    shutdown: AtomicBool,
    timed_out: AtomicBool,
    timeouts: AtomicU64,
    steps: AtomicU64,
    clamped: AtomicU64,
    lockstep_retries: AtomicU64,
    rejected: AtomicU64,
    last_rejection: Mutex<String>,
}

fn kv(k: &str, v: impl ToString) -> KeyValue {
    KeyValue {
        key: k.to_string(),
        value: v.to_string(),
    }
}

struct SimPubs {
    states: ros2_client::Publisher<JointState>,
    clock: Option<ros2_client::Publisher<Clock>>,
    tf: Option<TfPub>,
}

/// `/tf` of the published states, at most every `period_ns` (monotonic).
struct TfPub {
    publisher: ros2_client::Publisher<TfMessage>,
    base_height_m: f64,
    period_ns: i64,
    next_ns: std::cell::Cell<i64>,
}

fn publish_state(p: &SimPubs, names: &[String], x: &PlantState, effort: &Vector3<f64>, stamp: m::Time) {
    let msg = JointState {
        header: m::Header {
            stamp,
            frame_id: String::new(),
        },
        name: names.to_vec(),
        position: x.position.as_slice().to_vec(),
        velocity: x.velocity.as_slice().to_vec(),
        effort: effort.as_slice().to_vec(),
    };
    let _ = p.states.publish(msg);
    if let Some(tf) = &p.tf {
        let now = now_ns();
        if now >= tf.next_ns.get() {
            tf.next_ns.set(now + tf.period_ns);
            let _ = tf.publisher.publish(TfMessage {
                transforms: crate::view::tf::link_transforms(tf.base_height_m, &x.position, stamp),
            });
        }
    }
    if let Some(c) = &p.clock {
        let _ = c.publish(Clock { clock: stamp });
    }
}

fn run_loop(shared: Arc<Shared>, p: SimParams, plant: Plant, pubs: SimPubs, notify: Option<Receiver<()>>) {
    let names: Vec<String> = p.joint_names.to_vec();
    let period_ns = (1e9 / p.rate_hz).round() as i64;
    let dt = 1.0 / p.rate_hz;
    let timeout_ns = (p.command_timeout_s * 1e9) as i64;
    let limit = plant.limits.effort_max;
    let mut x = PlantState::new(p.initial_position, Vector3::zeros());
    let mut noise = (p.noise_position_std.norm() > 0.0 || p.noise_velocity_std.norm() > 0.0)
        .then(|| Noise::new(p.noise_seed, p.noise_position_std, p.noise_velocity_std));
    let mut measure = |x: &PlantState| match noise.as_mut() {
        Some(n) => n.measure(x),
        None => *x,
    };
    let mut seen = 0u64;
    let mut applied = Vector3::zeros();
    // the disturbance acts on the plant from plant time disturbance_start_s = k·dt on
    let disturbance = |k: i64| disturbance_at(&p, k as f64 * dt);
    let clamp = |u: Vector3<f64>, shared: &Shared| {
        let c = u.zip_map(&limit, |v, l| v.clamp(-l, l));
        if c != u {
            shared.clamped.fetch_add(1, Relaxed);
        }
        c
    };
    if let Some(rx) = notify {
        // simulated time, lockstep: state k (stamp k·dt) out, wait for its command, step
        let mut k: i64 = 0;
        // the measurement of state k, kept so a repeat sends exactly the same sample
        let mut measured = measure(&x);
        publish_state(&pubs, &names, &measured, &applied, m::Time::from_nanos(0));
        while !shared.shutdown.load(Relaxed) {
            let stamp_k = k * period_ns;
            let cmd = match shared.command.try_read_newer(seen) {
                Some((s, c)) => {
                    seen = s;
                    Some(c)
                }
                None => None,
            };
            match cmd {
                Some(c) if c.stamp_ns == stamp_k => {
                    applied = clamp(c.effort, &shared);
                    x = plant.step(&x, &(applied + disturbance(k)), dt);
                    k += 1;
                    shared.steps.fetch_add(1, Relaxed);
                    measured = measure(&x);
                    publish_state(&pubs, &names, &measured, &applied, m::Time::from_nanos(k * period_ns));
                }
                Some(_) => {} // a command for another state: ignore
                None => match rx.recv_timeout(Duration::from_millis(50)) {
                    Ok(()) => {}
                    Err(RecvTimeoutError::Timeout) => {
                        // nobody answered (discovery not done, or controller down): say it again
                        shared.lockstep_retries.fetch_add(1, Relaxed);
                        publish_state(&pubs, &names, &measured, &applied, m::Time::from_nanos(stamp_k));
                    }
                    Err(RecvTimeoutError::Disconnected) => break,
                },
            }
        }
        return;
    }
    // wall clock (or simulated time without lockstep: free-running, stamps = plant time)
    let sim_stamps = p.use_sim_time;
    let start = now_ns();
    let mut next = start + period_ns;
    let mut k: i64 = 0;
    let mut last: Option<CommandSample> = None;
    while !shared.shutdown.load(Relaxed) {
        sleep_until_ns(next);
        let now = now_ns();
        // after a stall, do not replay the missed periods back to back with old commands
        let late = now - next;
        if late > period_ns {
            next += (late / period_ns) * period_ns;
        }
        next += period_ns;
        if let Some((s, c)) = shared.command.try_read_newer(seen) {
            seen = s;
            last = Some(c);
        }
        // a command's age: since it was read, and (wall clock) since the state it answers
        // was stamped, so commands queued during a stall of this process count as old
        let (wsec, wnsec) = wall_time();
        let wall_ns = wsec as i64 * 1_000_000_000 + wnsec as i64;
        let fresh =
            last.is_some_and(|c| now - c.recv_ns <= timeout_ns && (sim_stamps || wall_ns - c.stamp_ns <= timeout_ns));
        let force = if fresh {
            if shared.timed_out.swap(false, Relaxed) {
                info!("commands resumed");
            }
            clamp(last.map(|c| c.effort).unwrap_or_default(), &shared)
        } else {
            if last.is_some() && !shared.timed_out.swap(true, Relaxed) {
                shared.timeouts.fetch_add(1, Relaxed);
                warn!("no command for {:.3} s: {:?}", p.command_timeout_s, p.timeout_action);
            }
            if last.is_none() {
                shared.timed_out.store(true, Relaxed);
            }
            timeout_force(&plant, p.timeout_action, p.brake_rate, &x)
        };
        applied = force;
        x = plant.step(&x, &(force + disturbance(k)), dt);
        k += 1;
        shared.steps.fetch_add(1, Relaxed);
        let stamp = if sim_stamps {
            m::Time::from_nanos(k * period_ns)
        } else {
            let (sec, nanosec) = wall_time();
            m::Time { sec, nanosec }
        };
        publish_state(&pubs, &names, &measure(&x), &applied, stamp);
    }
}

/// Run the sim node with the process arguments.
pub fn main(argv: Vec<String>) -> Result<()> {
    let NodeStart {
        args,
        name,
        ns,
        fqn,
        map,
        params: p,
    } = NodeStart::from_argv(argv, "rpp_sim", np::sim_defaults(), SimParams::from_map)?;
    let (ctx, domain) = make_context()?;
    let lockstep = p.use_sim_time && p.lockstep;
    info!(
        "{fqn}: domain {domain}, model {}, rate {} Hz, {}",
        p.model_spec,
        p.rate_hz,
        if lockstep {
            "lockstep simulated time"
        } else if p.use_sim_time {
            "simulated time"
        } else {
            "wall clock"
        }
    );
    let mut opts = NodeOptions::new().enable_rosout(true).start_parameter_services(false);
    for (k, v) in &map {
        opts = opts.declare_parameter(k, np::to_ros(v));
    }
    // the sim's parameters are read at start-up; refuse run-time changes with a reason
    let started = Arc::new(AtomicBool::new(false));
    let started_v = started.clone();
    opts = opts.parameter_validator(Box::new(move |name, _| {
        if started_v.load(Relaxed) {
            Err(format!(
                "`{name}`: rpp_sim parameters are read-only at run time; restart the node"
            ))
        } else {
            Ok(())
        }
    }));
    let mut node = ctx.new_node(NodeName::new(&ns, &name)?, opts)?;
    started.store(true, Relaxed);
    let services =
        crate::ros::param_services::ParameterServices::new(&mut node)?.with_describer(Arc::new(|n: &str| {
            np::sim_description(n).map(|(description, constraints)| crate::ros::param_services::ParameterInfo {
                description,
                constraints,
                read_only: true,
            })
        }));
    let resolve = |t: &str| args.resolve_topic(t, &ns);
    let t_states = topic(
        &mut node,
        &resolve("joint_states"),
        "sensor_msgs",
        "JointState",
        &qos_publisher(10),
    )?;
    let cmd_qos = if lockstep {
        qos_reliable_subscription(10)
    } else {
        qos_stream_subscription(10)
    };
    let (cmd_pkg, cmd_type) = match p.command_interface {
        CommandInterface::JointState => ("sensor_msgs", "JointState"),
        CommandInterface::Float64MultiArray => ("std_msgs", "Float64MultiArray"),
    };
    let t_cmd = topic(&mut node, &resolve("joint_commands"), cmd_pkg, cmd_type, &cmd_qos)?;
    let t_diag = topic(
        &mut node,
        &resolve("/diagnostics"),
        "diagnostic_msgs",
        "DiagnosticArray",
        &qos_publisher(10),
    )?;
    let clock = if p.use_sim_time {
        let t = topic(&mut node, "/clock", "rosgraph_msgs", "Clock", &qos_publisher(1))?;
        Some(node.create_publisher::<Clock>(&t, None)?)
    } else {
        None
    };
    // /tf and robot_description (transient local: a late RViz still gets the URDF)
    let (tf, _pub_description) = if p.publish_tf {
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
            data: crate::model::urdf::to_urdf(&p.model),
        });
        let tf = TfPub {
            publisher: node.create_publisher::<TfMessage>(&t_tf, None)?,
            base_height_m: p.model.base_height_m,
            period_ns: (np::SIM_TF_PERIOD_S * 1e9) as i64,
            next_ns: std::cell::Cell::new(0),
        };
        (Some(tf), Some(pub_desc))
    } else {
        (None, None)
    };
    let pubs = SimPubs {
        states: node.create_publisher(&t_states, None)?,
        clock,
        tf,
    };
    let is_array = p.command_interface == CommandInterface::Float64MultiArray;
    let sub_js = (!is_array)
        .then(|| node.create_subscription::<JointState>(&t_cmd, None))
        .transpose()?;
    let sub_array = is_array
        .then(|| node.create_subscription::<Float64MultiArray>(&t_cmd, None))
        .transpose()?;
    let pub_diag = node.create_publisher::<DiagnosticArray>(&t_diag, None)?;
    let plant = {
        let mut pl = Plant::new(
            p.model.dynamics().with_payload(p.payload_kg),
            p.model.limits(),
            p.substeps,
        );
        pl.end_stops = p.end_stops;
        pl
    };
    let shared = Arc::new(Shared {
        command: Slot::new(),
        shutdown: AtomicBool::new(false),
        timed_out: AtomicBool::new(true),
        timeouts: AtomicU64::new(0),
        steps: AtomicU64::new(0),
        clamped: AtomicU64::new(0),
        lockstep_retries: AtomicU64::new(0),
        rejected: AtomicU64::new(0),
        last_rejection: Mutex::new(String::new()),
    });
    let (notify_tx, notify_rx) = if lockstep {
        let (t, r) = sync_channel::<()>(1);
        (Some(t), Some(r))
    } else {
        (None, None)
    };
    let loop_thread = {
        let (shared, p) = (shared.clone(), p.clone());
        std::thread::Builder::new().name("rpp_sim_loop".into()).spawn(move || {
            set_min_timer_slack();
            run_loop(shared, p, plant, pubs, notify_rx)
        })?
    };
    let rt = tokio::runtime::Builder::new_current_thread().enable_all().build()?;
    let local = tokio::task::LocalSet::new();
    let t0 = now_ns();
    let result: Result<()> = local.block_on(&rt, async {
        let spinner = node.spinner()?;
        tokio::task::spawn_local(async move {
            let _ = spinner.spin().await;
        });
        // each command validated as it arrives: Ok(command) or Err(reason it was refused)
        let (names, order) = (p.joint_names.clone(), p.command_order);
        let mut log_throttle = LogThrottle::new(1.0);
        let mut cmds: std::pin::Pin<Box<dyn futures::Stream<Item = Result<CommandSample, String>> + '_>> =
            match (&sub_js, &sub_array) {
                (Some(s), _) => Box::pin(s.async_stream().map(move |r| match r {
                    Ok((msg, _)) => command_from_msg(&msg, &names, now_ns()),
                    Err(e) => Err(format!("joint_commands: undecodable message: {e:?}")),
                })),
                (_, Some(s)) => Box::pin(s.async_stream().map(move |r| match r {
                    Ok((msg, _)) => {
                        let (sec, nsec) = wall_time();
                        command_from_array(&msg, &names, &order, now_ns(), sec as i64 * 1_000_000_000 + nsec as i64)
                    }
                    Err(e) => Err(format!("joint_commands: undecodable message: {e:?}")),
                })),
                (None, None) => Box::pin(futures::stream::pending()),
            };
        let mut diag_tick = tokio::time::interval(Duration::from_secs_f64(p.diagnostics_period_s));
        let mut svc_tick = tokio::time::interval(Duration::from_millis(5));
        let mut sigint = tokio::signal::unix::signal(tokio::signal::unix::SignalKind::interrupt())?;
        let mut sigterm = tokio::signal::unix::signal(tokio::signal::unix::SignalKind::terminate())?;
        loop {
            tokio::select! {
                _ = sigint.recv() => break,
                _ = sigterm.recv() => break,
                Some(r) = cmds.next() => match r {
                    Ok(c) => {
                        shared.command.write(c);
                        if let Some(t) = notify_tx.as_ref() {
                            let _ = t.try_send(());
                        }
                    }
                    Err(e) => {
                        // an undecodable message is counted like a refused command, so
                        // /diagnostics shows it too; identical ones logged at most once a second
                        if let Some(skipped) = log_throttle.admit(&e, now_ns()) {
                            warn!("refused: {}", LogThrottle::line(&e, skipped));
                        }
                        shared.rejected.fetch_add(1, Relaxed);
                        if let Ok(mut g) = shared.last_rejection.lock() {
                            *g = e;
                        }
                    }
                },
                _ = svc_tick.tick() => { services.poll(&node); }
                _ = diag_tick.tick() => {
                    let steps = shared.steps.load(Relaxed);
                    let elapsed = (now_ns() - t0) as f64 * 1e-9;
                    // also judged here from the newest command's age (read time and the wall stamp of
                    // the state it answers), so a status sent right after a stall is already right
                    let (wsec, wnsec) = wall_time();
                    let wall_ns = wsec as i64 * 1_000_000_000 + wnsec as i64;
                    let timeout_ns = (p.command_timeout_s * 1e9) as i64;
                    let old_cmd = match shared.command.read() {
                        Some((_, c)) => now_ns() - c.recv_ns > timeout_ns || (!p.use_sim_time && wall_ns - c.stamp_ns > timeout_ns),
                        None => true,
                    };
                    let timed_out = shared.timed_out.load(Relaxed) || (old_cmd && !lockstep);
                    let mut values = vec![
                        kv("rate_hz", p.rate_hz),
                        kv("mode", if lockstep { "lockstep" } else if p.use_sim_time { "sim_time" } else { "wall_clock" }),
                        kv("steps", steps),
                        kv("sim_time_s", format!("{:.3}", steps as f64 / p.rate_hz)),
                        kv("real_time_factor", format!("{:.3}", steps as f64 / p.rate_hz / elapsed.max(1e-9))),
                        kv("watchdog", if timed_out { format!("command timeout: {}", p.timeout_action.name()) } else { "ok".into() }),
                        kv("command_timeouts", shared.timeouts.load(Relaxed)),
                        kv("effort_clamped", shared.clamped.load(Relaxed)),
                        kv("lockstep_retries", shared.lockstep_retries.load(Relaxed)),
                        kv("rejected_inputs", shared.rejected.load(Relaxed)),
                        kv("disturbance_effort", format!("{:?}", p.disturbance_effort.as_slice())),
                        kv("disturbance_start_s", p.disturbance_start_s),
                        kv("disturbance_active", steps as f64 / p.rate_hz >= p.disturbance_start_s && p.disturbance_effort != Vector3::zeros()),
                    ];
                    if let Ok(g) = shared.last_rejection.lock() {
                        if !g.is_empty() {
                            values.push(kv("last_rejection", g.clone()));
                        }
                    }
                    let (sec, nanosec) = wall_time();
                    let level = if timed_out { DiagnosticStatus::WARN } else { DiagnosticStatus::OK };
                    let msg = if timed_out { "no fresh command: braking".to_string() } else { "running".to_string() };
                    let _ = pub_diag.publish(DiagnosticArray {
                        header: m::Header { stamp: m::Time { sec, nanosec }, frame_id: String::new() },
                        status: vec![DiagnosticStatus { level, name: format!("{fqn}: plant"), message: msg, hardware_id: "rpp_arm_sim".into(), values }],
                    });
                }
            }
        }
        Ok(())
    });
    shared.shutdown.store(true, Relaxed);
    let _ = loop_thread.join();
    println!(
        "{fqn}: stopped after {} steps ({:.3} s of plant time)",
        shared.steps.load(Relaxed),
        shared.steps.load(Relaxed) as f64 / p.rate_hz
    );
    result
}
