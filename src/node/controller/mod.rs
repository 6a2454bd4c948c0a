//! The `rpp_controller` daemon: ROS I/O on a tokio current-thread runtime, the fixed-rate
//! loop on its own thread (`rt_loop`), publishing on a third (`publisher`). Hand-offs
//! never block the loop: inputs arrive through [`Slot`](crate::rt::handoff::Slot)s the
//! loop only `try_lock`s, commands leave through a lock-free
//! [`Ring`](crate::rt::ring::Ring) the publisher drains after each cycle's deadline. The
//! joint states are validated and handed to the loop by the state intake (`intake`), on the
//! wall clock run by RustDDS's event loop as each state's datagram comes in. In
//! simulated time (`use_sim_time`) there is no loop or publisher thread: the I/O thread
//! steps the loop once per accepted state and publishes the command itself. Start-up is a
//! sequence of named steps ([`main`]): parse, build the node (parameters from the schema,
//! through a [`ParamStore`]), run the I/O loop (`io`) — a managed node, whose lifecycle
//! `configure` creates the topics and starts the threads and `cleanup` stops them.

mod diagnostics;
mod intake;
mod io;
mod publisher;
mod rt_loop;
mod shared;

use std::rc::Rc;
use std::sync::{Arc, Mutex};

use anyhow::Result;
use ros2_client::{Context, Node, ParameterValue, Subscription};
use tracing::info;

use self::publisher::{CommandPublisher, PublisherWork, Publishers, Publishing};
use self::rt_loop::{LoopTiming, OnLoop, RtLoop};
use self::shared::Shared;
use super::loop_core::LoopCore;
use super::params::{self as node_params, NodeParams};
use crate::control::Controller;
use crate::gains::ParamMap;
use crate::node::NodeStart;
use crate::params::CONTROLLER;
use crate::ros::bus::{
    make_context, publisher, qos_publisher, qos_reliable_subscription, qos_stream_subscription, subscription,
};
use crate::ros::msgs::{DiagnosticArray, JointState, JointTrajectory, StringMsg, TfMessage};
use crate::ros::node_params::{self as np, CommandInterface, ControllerParams};
use crate::ros::param_store::ParamStore;
use crate::rt::clock::set_min_timer_slack;
use crate::rt::phase::PhaseLock;
use crate::rt::realtime;

/// Validate a parameter change against the whole set (returns the new map and view);
/// the error is the reason `set_parameters` gives, naming the parameter. The node's
/// [`ParamStore`] runs the same validation.
pub fn candidate(
    current: &ParamMap,
    name: &str,
    value: &ParameterValue,
    fqn: &str,
) -> Result<(ParamMap, ControllerParams), String> {
    let Some(v) = np::from_ros(value) else {
        return Err(format!("`{name}`: unsupported value type"));
    };
    controller_store(current.clone(), fqn)
        .map_err(|e| e.to_string())?
        .validate(name, &v)
}

/// The controller's parameter store over `map`.
fn controller_store(map: ParamMap, fqn: &str) -> Result<ParamStore<ControllerParams>, np::NodeParamError> {
    ParamStore::new(
        &CONTROLLER,
        fqn,
        map,
        ControllerParams::from_map,
        Some(np::expand_gains_file),
    )
}

/// Step 1: the node's name and its start-up parameters (defaults < files < `-p`).
fn parse(argv: Vec<String>) -> Result<NodeStart<ControllerParams>> {
    let start = NodeStart::from_argv_completed(
        argv,
        "rpp_controller",
        np::controller_defaults(),
        np::complete_controller_params,
        ControllerParams::from_map,
    )?;
    start.warn_unknown(&CONTROLLER);
    Ok(start)
}

fn log_start(start: &NodeStart<ControllerParams>, domain: u16) {
    let p = &start.params;
    let phase = if p.phase_lock && !p.use_sim_time {
        format!("{:.1} µs after each state", p.phase_lock_offset_s * 1e6)
    } else {
        "off".to_string()
    };
    info!(
        "{}: domain {domain}, mode {}, rate {} Hz, model {}, sim time {}, phase lock {phase}",
        start.fqn,
        p.mode(),
        p.rate_hz,
        p.model_spec,
        p.use_sim_time
    );
}

/// Step 2: the node, its parameters declared from the store, and the parameter services.
fn build_node(
    ctx: &Context,
    start: &NodeStart<ControllerParams>,
) -> Result<(
    Node,
    NodeParams<ControllerParams>,
    crate::ros::param_services::ParameterServices,
)> {
    let store = controller_store(start.map.clone(), &start.fqn)?;
    node_params::build_node(ctx, &start.ns, &start.name, store)
}

/// What the I/O side reads and the diagnostics it writes.
struct Topics {
    /// Shared with the I/O loop's streams (which must outlive a borrow of the node's state),
    /// or held weakly by the event loop's data listener ([`intake::listen`]).
    states: Arc<Subscription<JointState>>,
    trajectories: Rc<Subscription<JointTrajectory>>,
    diagnostics: ros2_client::Publisher<DiagnosticArray>,
    /// Kept alive: `robot_description` (transient local) when `publish_tf`.
    _description: Option<ros2_client::Publisher<StringMsg>>,
}

/// Step 3: every topic, with the QoS each needs; the publisher thread's share.
fn create_topics(node: &mut Node, start: &NodeStart<ControllerParams>) -> Result<(Topics, Publishers)> {
    let (p, name) = (&start.params, &start.name);
    let resolve = |t: &str| start.args.resolve_topic(t, &start.ns);
    // best-effort in simulated time too: a lost state or command in lockstep is recovered by
    // the sim's 50 ms resend (a reliable reader's repair waits for the 100 ms heartbeat), and
    // the ACKNACK per sample cost 13–42 % of the lockstep rate (README Speed)
    let state_qos = qos_stream_subscription(10);
    let out = qos_publisher(10);
    let (tf, description) = if p.publish_tf {
        let (tf, d) = create_tf(node, start)?;
        (Some(tf), Some(d))
    } else {
        (None, None)
    };
    let cmd = resolve("joint_commands");
    let pubs = Publishers {
        command: match p.command_interface {
            CommandInterface::JointState => CommandPublisher::JointState(publisher(node, &cmd, &out)?),
            CommandInterface::Float64MultiArray => {
                CommandPublisher::Array(publisher(node, &cmd, &out)?, p.command_order)
            }
        },
        state: publisher(node, &resolve(&format!("{name}/controller_state")), &out)?,
        fuzzy: publisher(node, &resolve(&format!("{name}/fuzzy_state")), &out)?,
        adaptive: publisher(node, &resolve(&format!("{name}/adaptive_state")), &out)?,
        tf,
    };
    let topics = Topics {
        states: Arc::new(subscription::<JointState>(node, &resolve("joint_states"), &state_qos)?),
        trajectories: Rc::new(subscription::<JointTrajectory>(
            node,
            &resolve(&format!("{name}/joint_trajectory")),
            &qos_reliable_subscription(10),
        )?),
        diagnostics: publisher::<DiagnosticArray>(node, &resolve("/diagnostics"), &out)?,
        _description: description,
    };
    let direct = p.realtime_direct_send && !p.use_sim_time;
    pubs.command.set_direct_send(direct);
    pubs.state.set_direct_send(direct);
    pubs.fuzzy.set_direct_send(direct);
    pubs.adaptive.set_direct_send(direct);
    Ok((topics, pubs))
}

/// `/tf` and `robot_description` (transient local: a late RViz still gets the URDF).
type TfPublisher = (ros2_client::Publisher<TfMessage>, f64, i64);

fn create_tf(
    node: &mut Node,
    start: &NodeStart<ControllerParams>,
) -> Result<(TfPublisher, ros2_client::Publisher<StringMsg>)> {
    let m = &start.params.model;
    let topic = start.args.resolve_topic("robot_description", &start.ns);
    let (tf, description) = super::create_tf_and_description(node, &topic, m)?;
    let period_ns = (np::SIM_TF_PERIOD_S * 1e9) as i64;
    Ok(((tf, m.base_height_m, period_ns), description))
}

/// The loop and publisher threads (wall clock), or the loop the I/O thread steps (simulated
/// time), and what the I/O side shares with them.
struct Threads {
    /// Wall clock: the loop thread and the publisher thread.
    control: Option<(std::thread::JoinHandle<()>, std::thread::JoinHandle<()>)>,
    /// Simulated time: the loop, stepped by the I/O thread per state (taken by `Io`).
    inline: Option<RtLoop>,
    /// The mode the state topics name (changed by the I/O side).
    mode: Arc<Mutex<String>>,
    /// What applying `realtime.*` could not do (logged by the I/O side).
    rt_warnings: Arc<Mutex<Vec<String>>>,
}

/// How the loop is clocked, from the parameters (`tf_period_ns`: `/tf`'s period with
/// `publish_tf`).
fn loop_timing(p: &ControllerParams, tf_period_ns: Option<i64>) -> LoopTiming {
    LoopTiming {
        rate_hz: p.rate_hz,
        sim_time: p.use_sim_time,
        every: p.state_publish_every,
        phase: p.phase_lock.then(|| {
            PhaseLock::new(
                (1e9 / p.rate_hz).round() as i64,
                (p.phase_lock_offset_s * 1e9).round() as i64,
            )
        }),
        grace_ns: (p.state_grace_s * 1e9).round() as i64,
        // a spin only pays under SCHED_FIFO; at the default scheduler it takes CPU from others
        spin_ns: if p.realtime_priority > 0 {
            (p.realtime_spin_s * 1e9).round() as i64
        } else {
            0
        },
        tf_period_ns,
    }
}

/// Step 4, wall clock: the real-time loop (SCHED_FIFO `realtime.priority`) and the publisher
/// thread one priority below it (it sleeps between items, so it cannot starve ordinary
/// threads); with `realtime.publish_on_loop` (the default) the loop sends each command
/// itself after its cycle and the publisher thread the state topics and `/tf`, without it
/// the publisher thread everything. Simulated time: no threads; the I/O thread steps the loop
/// as each state comes in and publishes the command itself (lockstep has no deadline; each
/// thread hop is a wake-up in every round trip), so `realtime.*` do not apply there.
fn start_threads(shared: &Arc<Shared>, p: &ControllerParams, pubs: Publishers) -> Result<Threads> {
    let core = LoopCore::new(Controller::new(p.controller)?, p.state_timeout_s, p.use_sim_time);
    let mode = Arc::new(Mutex::new(p.mode().to_string()));
    let rt_warnings = Arc::new(Mutex::new(Vec::<String>::new()));
    let timing = loop_timing(p, pubs.tf.as_ref().map(|t| t.2));
    let initial_theta: Vec<f64> = crate::control::regressor::theta_of(&p.controller.model)
        .iter()
        .copied()
        .collect();
    // lockstep is a race of round trips: skipping the unread state topics saves CPU but
    // lets this thread and the event loop go idle between states, and waking them again
    // cost more than the serialization: 3.9-4.4x real time against 4.8-4.9x (docs/speed.md)
    let publishing = Publishing::new(
        shared.clone(),
        pubs,
        p.joint_names.clone(),
        mode.clone(),
        initial_theta,
        p.use_sim_time,
    );
    let mut threads = Threads {
        control: None,
        inline: None,
        mode,
        rt_warnings,
    };
    if p.use_sim_time {
        threads.inline = Some(RtLoop::new(
            shared.clone(),
            core,
            timing,
            OnLoop::Everything(Box::new(publishing)),
        ));
        return Ok(threads);
    }
    let (on_loop, work) = if p.realtime_publish_on_loop {
        let readers = publishing.state_readers();
        (
            OnLoop::Commands(Box::new(publishing.commands), readers.clone()),
            PublisherWork::States(Box::new(publishing.states), readers),
        )
    } else {
        (OnLoop::Nothing, PublisherWork::All(Box::new(publishing)))
    };
    let mut rt_loop = RtLoop::new(shared.clone(), core, timing, on_loop);
    let rtw = threads.rt_warnings.clone();
    let (prio, cpu, lock) = (p.realtime_priority, p.realtime_cpu, p.realtime_mlockall);
    let control = std::thread::Builder::new()
        .name("rpp_control_loop".into())
        .spawn(move || {
            set_min_timer_slack();
            let w = realtime::apply(prio, cpu, lock);
            if w.iter().any(|m| m.starts_with("realtime.priority")) {
                rt_loop.stop_spinning(); // SCHED_FIFO refused: no spin either
            }
            if let Ok(mut g) = rtw.lock() {
                *g = w;
            }
            rt_loop.run()
        })?;
    let publisher = spawn_publisher(p, work, shared.clone())?;
    threads.control = Some((control, publisher));
    Ok(threads)
}

fn spawn_publisher(
    p: &ControllerParams,
    work: PublisherWork,
    shared: Arc<Shared>,
) -> Result<std::thread::JoinHandle<()>> {
    // a refusal of the priority was already reported for the loop
    let pub_priority = p.realtime_priority - 1;
    Ok(std::thread::Builder::new()
        .name("rpp_publisher".into())
        .spawn(move || {
            // 0: the default scheduler, also when the I/O thread's priority was inherited
            let _ = realtime::apply(pub_priority.max(0), -1, false);
            publisher::run_publisher(work, shared)
        })?)
}

/// Stop the threads and print the loop's figures (cleanup, shutdown).
fn shut_down(shared: &Shared, threads: Threads, fqn: &str, rate_hz: f64) {
    shared.shutdown.store(true, std::sync::atomic::Ordering::Relaxed);
    if let Some((control, publisher)) = threads.control {
        let _ = control.join();
        let _ = publisher.join();
    }
    let line = shared.stats.snapshot().summary_line(rate_hz);
    info!("{fqn}: {line}");
    println!("{fqn}: {line}");
}

/// Run the daemon with the process arguments (`--ros-args …` as ros2 run/launch pass them).
/// A managed node: it starts unconfigured and, with `lifecycle.autostart` (the default),
/// configures and activates itself; `configure` creates the topics and threads
/// ([`io::Io`]'s [`Managed`](crate::node::shell::Managed) steps).
pub fn main(argv: Vec<String>) -> Result<()> {
    let start = parse(argv)?;
    super::shell::apply_io_priority(start.params.realtime_io_priority, start.params.use_sim_time);
    super::shell::apply_cpu_affinity(&start.params.realtime_cpu_affinity);
    let (ctx, domain) = make_context(&start.args)?;
    log_start(&start, domain);
    let (mut node, params, services) = build_node(&ctx, &start)?;
    let action = crate::ros::action_server::ActionServer::new(&mut node)?;
    let mut io = io::Io::new(start, params, Some(action));
    super::shell::run(&mut io, node, services)
}
