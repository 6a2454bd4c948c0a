//! The `rpp_sim` node: the core's plant (same model, same RK4, same end stops as the
//! offline episode) on the bus. Wall-clock mode integrates in real time at `rate_hz`;
//! simulated-time mode publishes `/clock` and, in lockstep, advances only when the
//! command answering its last state has arrived, so a closed loop over the bus
//! reproduces the offline episode sample for sample.

use std::sync::atomic::{AtomicBool, AtomicU64, Ordering::Relaxed};
use std::sync::{Arc, Mutex};
use std::time::Duration;

use anyhow::Result;
use futures::stream::{LocalBoxStream, StreamExt};
use nalgebra::Vector3;
use ros2_client::{Context, Node, Subscription};
use tracing::{info, warn};

use super::kv;
use super::log_throttle::LogThrottle;
use super::params::{self as node_params, NodeParams, ParamEvent};
use super::shell::{self, Managed, ManagedNode};
use crate::model::JointState as PlantState;
use crate::node::NodeStart;
use crate::params::SIM;
use crate::ros::bus::{make_context, publisher, qos_publisher, qos_stream_subscription, subscription};
use crate::ros::msgs::{
    self as m, Clock, DiagnosticArray, DiagnosticStatus, Float64MultiArray, JointState, StringMsg, TfMessage,
};
use crate::ros::node_params::{self as np, CommandInterface, SimParams};
use crate::ros::param_services::ParameterServices;
use crate::ros::param_store::ParamStore;
use crate::rt::clock::{now_ns, set_min_timer_slack, sleep_until_ns, wall_time};
use crate::rt::handoff::Slot;
use crate::sim::episode::Noise;

pub use super::plant_core::{command_from_array, command_from_msg, disturbance_at, timeout_force, CommandSample};
use super::plant_core::{CommandEvent, PlantRules};

struct Shared {
    command: Slot<CommandSample>,
    shutdown: AtomicBool,
    /// Lifecycle: commands are applied only while active; inactive, the plant feels its
    /// `timeout_action` (and in simulated time its clock stops).
    active: AtomicBool,
    /// Commands that arrived while inactive (ignored).
    ignored_inactive: AtomicU64,
    timed_out: AtomicBool,
    timeouts: AtomicU64,
    steps: AtomicU64,
    clamped: AtomicU64,
    lockstep_retries: AtomicU64,
    rejected: AtomicU64,
    last_rejection: Mutex<String>,
}

impl Shared {
    fn new() -> Self {
        Self {
            command: Slot::new(),
            shutdown: AtomicBool::new(false),
            active: AtomicBool::new(false),
            ignored_inactive: AtomicU64::new(0),
            timed_out: AtomicBool::new(true),
            timeouts: AtomicU64::new(0),
            steps: AtomicU64::new(0),
            clamped: AtomicU64::new(0),
            lockstep_retries: AtomicU64::new(0),
            rejected: AtomicU64::new(0),
            last_rejection: Mutex::new(String::new()),
        }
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

/// The plant loop's fixed inputs.
struct PlantLoop {
    shared: Arc<Shared>,
    p: SimParams,
    rules: PlantRules,
    pubs: SimPubs,
    names: Vec<String>,
    period_ns: i64,
    noise: Option<Noise>,
    /// Wall clock (and simulated time without lockstep): the command subscription, taken
    /// by this thread at each period ([`PlantLoop::take_commands`]), with its refusals'
    /// log throttle. `None` in lockstep, where the I/O loop takes each command.
    commands: Option<(CommandSubscription, LogThrottle)>,
}

/// The most commands one period takes from the reader (a burst beyond it waits a period).
const COMMANDS_PER_PERIOD: usize = 64;

impl PlantLoop {
    fn new(shared: Arc<Shared>, p: SimParams, pubs: SimPubs) -> Self {
        let noise = (p.noise_position_std.norm() > 0.0 || p.noise_velocity_std.norm() > 0.0)
            .then(|| Noise::new(p.noise_seed, p.noise_position_std, p.noise_velocity_std));
        Self {
            names: p.joint_names.to_vec(),
            period_ns: (1e9 / p.rate_hz).round() as i64,
            noise,
            shared,
            rules: PlantRules::new(&p),
            p,
            pubs,
            commands: None,
        }
    }

    /// Every command waiting in the reader, each decoded and admitted as the I/O loop
    /// would ([`decode_command`], [`admit_command`]); the valid ones into `shared.command`
    /// (the newest wins). No thread is woken for a command: the reader's data-available
    /// notification has no poller, and the plant reads at its own period anyway (a command
    /// that arrives just after a period's read is applied from the next one, as before,
    /// when the I/O thread stored it between the plant's reads). Its receive time is the
    /// read (≤ one period late: the command timeout is 0.25 s by default).
    fn take_commands(&mut self) {
        let Some((sub, throttle)) = self.commands.as_mut() else {
            return;
        };
        for _ in 0..COMMANDS_PER_PERIOD {
            let input = match sub {
                CommandSubscription::JointState(s) => match s.take() {
                    Ok(None) => break,
                    Ok(Some(m)) => Input::JointState(Ok(m)),
                    Err(e) => Input::JointState(Err(e)),
                },
                CommandSubscription::Array(s) => match s.take() {
                    Ok(None) => break,
                    Ok(Some(m)) => Input::Array(Ok(m)),
                    Err(e) => Input::Array(Err(e)),
                },
            };
            if let Some(c) = admit_command(&self.shared, throttle, decode_command(input, &self.p)) {
                self.shared.command.write(c);
            }
        }
    }

    /// The measurement of `x` (seeded noise when configured).
    fn measure(&mut self, x: &PlantState) -> PlantState {
        match self.noise.as_mut() {
            Some(n) => n.measure(x),
            None => *x,
        }
    }

    /// The actuators' limits on `u` (counted when they bite).
    fn clamp(&self, u: Vector3<f64>) -> Vector3<f64> {
        let (c, clamped) = self.rules.clamp(u);
        if clamped {
            self.shared.clamped.fetch_add(1, Relaxed);
        }
        c
    }

    /// One step with `force` applied over period `k` ([`PlantRules::step`]), counted.
    fn step(&self, x: &PlantState, force: &Vector3<f64>, k: i64) -> PlantState {
        self.shared.steps.fetch_add(1, Relaxed);
        self.rules.step(x, force, k)
    }

    fn publish(&self, x: &PlantState, effort: &Vector3<f64>, stamp: m::Time) {
        publish_state(&self.pubs, &self.names, x, effort, stamp);
    }

    /// Wall clock (or simulated time without lockstep: free-running, stamps = plant time).
    fn run_free(mut self) {
        let mut x = PlantState::new(self.p.initial_position, Vector3::zeros());
        let mut next = now_ns() + self.period_ns;
        let (mut k, mut seen) = (0i64, 0u64);
        let mut last: Option<CommandSample> = None;
        while !self.shared.shutdown.load(Relaxed) {
            sleep_until_ns(next);
            self.take_commands();
            let now = now_ns();
            // after a stall, do not replay the missed periods back to back with old commands
            let late = now - next;
            if late > self.period_ns {
                next += (late / self.period_ns) * self.period_ns;
            }
            next += self.period_ns;
            if let Some((s, c)) = self.shared.command.try_read_newer(seen) {
                seen = s;
                last = Some(c);
            }
            let active = self.shared.active.load(Relaxed);
            let force = if active {
                self.force(now, last, &x)
            } else {
                self.rules.timeout_force(&x)
            };
            // inactive in simulated time: the plant's clock stops (the state is repeated)
            if active || !self.p.use_sim_time {
                x = self.step(&x, &force, k);
                k += 1;
            }
            let stamp = if self.p.use_sim_time {
                m::Time::from_nanos(k * self.period_ns)
            } else {
                let (sec, nanosec) = wall_time();
                m::Time { sec, nanosec }
            };
            let measured = self.measure(&x);
            self.publish(&measured, &force, stamp);
        }
    }

    /// The force of this period ([`PlantRules::command_force`]): the fresh command,
    /// clamped, else `timeout_action`; the timeout's start and end counted and logged.
    fn force(&self, now: i64, last: Option<CommandSample>, x: &PlantState) -> Vector3<f64> {
        let (wsec, wnsec) = wall_time();
        let wall_ns = wsec as i64 * 1_000_000_000 + wnsec as i64;
        let shared = &self.shared;
        let r = self
            .rules
            .command_force(last, now, wall_ns, x, shared.timed_out.load(Relaxed));
        shared.timed_out.store(r.timed_out, Relaxed);
        if r.clamped {
            shared.clamped.fetch_add(1, Relaxed);
        }
        match r.event {
            CommandEvent::Resumed => info!("commands resumed"),
            CommandEvent::TimedOut => {
                shared.timeouts.fetch_add(1, Relaxed);
                warn!(
                    "no command for {:.3} s: {:?}",
                    self.p.command_timeout_s, self.p.timeout_action
                );
            }
            CommandEvent::None => {}
        }
        r.force
    }
}

/// The sim's `/diagnostics` status; the command's age is also judged here (read time and
/// the wall stamp of the state it answers), so a status sent right after a stall is right.
/// Simulated time, lockstep: state k (stamp k·dt) out, wait for its command, step. Stepped
/// by the I/O thread as each command comes in ([`Lockstep::on_command`]), no plant thread:
/// lockstep speed is one round trip per step, and each thread hop is a wake-up in it.
struct Lockstep {
    pl: PlantLoop,
    x: PlantState,
    k: i64,
    applied: Vector3<f64>,
    /// The measurement of state k, kept so a repeat sends exactly the same sample.
    measured: PlantState,
    /// `k` at the last [`Lockstep::on_tick`].
    k_at_tick: i64,
}

impl Lockstep {
    /// State 0 out.
    fn start(mut pl: PlantLoop) -> Self {
        let x = PlantState::new(pl.p.initial_position, Vector3::zeros());
        let measured = pl.measure(&x);
        let applied = Vector3::zeros();
        pl.publish(&measured, &applied, m::Time::from_nanos(0));
        Self {
            pl,
            x,
            k: 0,
            applied,
            measured,
            k_at_tick: 0,
        }
    }

    /// A validated command: when it answers state k, step and send state k + 1 (a command
    /// for another state is ignored).
    fn on_command(&mut self, c: CommandSample) {
        let pl = &mut self.pl;
        if c.stamp_ns != self.k * pl.period_ns {
            return;
        }
        self.applied = pl.clamp(c.effort);
        self.x = pl.step(&self.x, &self.applied, self.k);
        self.k += 1;
        self.measured = pl.measure(&self.x);
        pl.publish(
            &self.measured,
            &self.applied,
            m::Time::from_nanos(self.k * pl.period_ns),
        );
    }

    /// Every [`LOCKSTEP_RETRY`]: when no step was taken since the last tick, nobody answered
    /// (discovery not done, or the controller is down): say state k again.
    fn on_tick(&mut self) {
        if self.k == self.k_at_tick {
            self.pl.shared.lockstep_retries.fetch_add(1, Relaxed);
            let stamp = m::Time::from_nanos(self.k * self.pl.period_ns);
            self.pl.publish(&self.measured, &self.applied, stamp);
        }
        self.k_at_tick = self.k;
    }
}

/// How long lockstep waits for an answer before it sends the state again.
const LOCKSTEP_RETRY: Duration = Duration::from_millis(50);

fn diagnostics(shared: &Shared, p: &SimParams, fqn: &str, elapsed_s: f64) -> DiagnosticArray {
    let lockstep = p.use_sim_time && p.lockstep;
    let steps = shared.steps.load(Relaxed);
    let (wsec, wnsec) = wall_time();
    let wall_ns = wsec as i64 * 1_000_000_000 + wnsec as i64;
    let timeout_ns = (p.command_timeout_s * 1e9) as i64;
    let old_cmd = match shared.command.read() {
        Some((_, c)) => now_ns() - c.recv_ns > timeout_ns || (!p.use_sim_time && wall_ns - c.stamp_ns > timeout_ns),
        None => true,
    };
    let timed_out = shared.timed_out.load(Relaxed) || (old_cmd && !lockstep);
    let plant_s = steps as f64 / p.rate_hz;
    let mode = if lockstep {
        "lockstep"
    } else if p.use_sim_time {
        "sim_time"
    } else {
        "wall_clock"
    };
    let watchdog = if timed_out {
        format!("command timeout: {}", p.timeout_action.name())
    } else {
        "ok".into()
    };
    let active = shared.active.load(Relaxed);
    let mut values = vec![
        kv("lifecycle", if active { "active" } else { "inactive" }),
        kv("commands_ignored_inactive", shared.ignored_inactive.load(Relaxed)),
        kv("rate_hz", p.rate_hz),
        kv("mode", mode),
        kv("steps", steps),
        kv("sim_time_s", format!("{plant_s:.3}")),
        kv("real_time_factor", format!("{:.3}", plant_s / elapsed_s.max(1e-9))),
        kv("watchdog", watchdog),
        kv("command_timeouts", shared.timeouts.load(Relaxed)),
        kv("effort_clamped", shared.clamped.load(Relaxed)),
        kv("lockstep_retries", shared.lockstep_retries.load(Relaxed)),
        kv("rejected_inputs", shared.rejected.load(Relaxed)),
        kv("disturbance_effort", format!("{:?}", p.disturbance_effort.as_slice())),
        kv("disturbance_start_s", p.disturbance_start_s),
        kv(
            "disturbance_active",
            plant_s >= p.disturbance_start_s && p.disturbance_effort != Vector3::zeros(),
        ),
    ];
    if let Ok(g) = shared.last_rejection.lock() {
        if !g.is_empty() {
            values.push(kv("last_rejection", g.clone()));
        }
    }
    let (level, message) = if !active {
        (
            DiagnosticStatus::OK,
            format!("inactive: commands ignored, {}", p.timeout_action.name()),
        )
    } else if timed_out {
        (DiagnosticStatus::WARN, "no fresh command: braking".to_string())
    } else {
        (DiagnosticStatus::OK, "running".to_string())
    };
    super::diagnostic_array(DiagnosticStatus {
        level,
        name: format!("{fqn}: plant"),
        message,
        hardware_id: "rpp_arm_sim".into(),
        values,
    })
}

/// Step 1: the node's name and its start-up parameters.
fn parse(argv: Vec<String>) -> Result<NodeStart<SimParams>> {
    let start = NodeStart::from_argv(argv, "rpp_sim", np::sim_defaults(), SimParams::from_map)?;
    start.warn_unknown(&SIM);
    Ok(start)
}

fn log_start(start: &NodeStart<SimParams>, domain: u16) {
    let p = &start.params;
    let clock = if p.use_sim_time && p.lockstep {
        "lockstep simulated time"
    } else if p.use_sim_time {
        "simulated time"
    } else {
        "wall clock"
    };
    info!(
        "{}: domain {domain}, model {}, rate {} Hz, {clock}",
        start.fqn, p.model_spec, p.rate_hz
    );
}

/// Step 2: the node, its (read-only) parameters declared from the store, the services.
fn build_node(ctx: &Context, start: &NodeStart<SimParams>) -> Result<(Node, NodeParams<SimParams>, ParameterServices)> {
    let store = ParamStore::new(&SIM, &start.fqn, start.map.clone(), SimParams::from_map, None)?;
    node_params::build_node(ctx, &start.ns, &start.name, store)
}

/// The sim's subscriptions and diagnostics (the loop thread's publishers are [`SimPubs`]).
struct Topics {
    /// `joint_commands` as `sensor_msgs/JointState` or `std_msgs/Float64MultiArray`: the I/O
    /// loop's in lockstep; taken by the plant thread otherwise ([`start_thread`]).
    commands: Option<CommandSubscription>,
    diagnostics: ros2_client::Publisher<DiagnosticArray>,
    /// Kept alive: `robot_description` (transient local) when `publish_tf`.
    _description: Option<ros2_client::Publisher<StringMsg>>,
}

/// The command subscription, of the type `command_interface` names (shared with the I/O
/// loop's input stream).
#[derive(Clone)]
enum CommandSubscription {
    JointState(Arc<Subscription<JointState>>),
    Array(Arc<Subscription<Float64MultiArray>>),
}

impl CommandSubscription {
    /// The plant thread reads at its own period, so nobody needs telling that a command came:
    /// an empty data listener (RustDDS patch 24) keeps the event loop from writing a
    /// notification byte per command and the plant's take from reading it (two syscalls per
    /// command).
    fn without_notifications(&self) {
        let quiet: Arc<dyn Fn() + Send + Sync> = Arc::new(|| {});
        match self {
            Self::JointState(s) => s.set_data_listener(Some(quiet)),
            Self::Array(s) => s.set_data_listener(Some(quiet)),
        }
    }
}

/// Step 3: every topic, with the QoS each needs.
fn create_topics(node: &mut Node, start: &NodeStart<SimParams>) -> Result<(Topics, SimPubs)> {
    let p = &start.params;
    let resolve = |t: &str| start.args.resolve_topic(t, &start.ns);
    let out = qos_publisher(10);
    // best-effort in lockstep too: an unanswered state is resent every 50 ms (`LOCKSTEP_RETRY`)
    let cmd_qos = qos_stream_subscription(10);
    let cmd = resolve("joint_commands");
    let commands = match p.command_interface {
        CommandInterface::JointState => CommandSubscription::JointState(Arc::new(subscription(node, &cmd, &cmd_qos)?)),
        CommandInterface::Float64MultiArray => {
            CommandSubscription::Array(Arc::new(subscription(node, &cmd, &cmd_qos)?))
        }
    };
    let clock = if p.use_sim_time {
        Some(publisher::<Clock>(node, "/clock", &qos_publisher(1))?)
    } else {
        None
    };
    let (tf, description) = if p.publish_tf {
        let (tf, d) = create_tf(node, start)?;
        (Some(tf), Some(d))
    } else {
        (None, None)
    };
    let pubs = SimPubs {
        states: publisher(node, &resolve("joint_states"), &out)?,
        clock,
        tf,
    };
    pubs.states.set_direct_send(p.realtime_direct_send && !p.use_sim_time);
    let topics = Topics {
        commands: Some(commands),
        diagnostics: publisher::<DiagnosticArray>(node, &resolve("/diagnostics"), &out)?,
        _description: description,
    };
    Ok((topics, pubs))
}

/// `/tf` and `robot_description` (transient local: a late RViz still gets the URDF).
fn create_tf(node: &mut Node, start: &NodeStart<SimParams>) -> Result<(TfPub, ros2_client::Publisher<StringMsg>)> {
    let m = &start.params.model;
    let topic = start.args.resolve_topic("robot_description", &start.ns);
    let (publisher, description) = super::create_tf_and_description(node, &topic, m)?;
    let tf = TfPub {
        publisher,
        base_height_m: m.base_height_m,
        period_ns: (np::SIM_TF_PERIOD_S * 1e9) as i64,
        next_ns: std::cell::Cell::new(0),
    };
    Ok((tf, description))
}

/// Step 4: the plant loop's thread (wall clock, or simulated time without lockstep), or in
/// lockstep the plant the I/O thread steps per command.
fn start_thread(
    shared: &Arc<Shared>,
    p: &SimParams,
    pubs: SimPubs,
    commands: &mut Option<CommandSubscription>,
) -> Result<PlantRun> {
    let mut pl = PlantLoop::new(shared.clone(), p.clone(), pubs);
    if p.use_sim_time && p.lockstep {
        return Ok(PlantRun::Lockstep(Box::new(Lockstep::start(pl))));
    }
    // the plant thread takes its own commands: one wake-up fewer per command
    pl.commands = commands.take().map(|c| {
        c.without_notifications();
        (c, LogThrottle::new(1.0))
    });
    // wall clock: the plant loop at `realtime.priority` (0: the default scheduler, also when
    // the I/O thread's was inherited); in simulated time the default scheduler
    let priority = if p.use_sim_time { 0 } else { p.realtime_priority };
    let handle = std::thread::Builder::new().name("rpp_sim_loop".into()).spawn(move || {
        set_min_timer_slack();
        for w in crate::rt::realtime::apply(priority, -1, false) {
            warn!("{w}");
        }
        pl.run_free()
    })?;
    Ok(PlantRun::Thread(handle))
}

/// What step 4 started: the plant thread, or the plant the I/O thread steps (lockstep).
enum PlantRun {
    Thread(std::thread::JoinHandle<()>),
    Lockstep(Box<Lockstep>),
}

/// One input of the sim's I/O loop.
enum Input {
    JointState(ros2_client::ReadResult<(JointState, ros2_client::MessageInfo)>),
    Array(ros2_client::ReadResult<(Float64MultiArray, ros2_client::MessageInfo)>),
}

/// The subscriptions of a configuration.
type Subscriptions = CommandSubscription;

/// What `configure` created: the topics and the plant thread (none in lockstep).
struct Running {
    topics: Topics,
    thread: Option<std::thread::JoinHandle<()>>,
}

/// The sim's I/O side.
struct Io {
    start: NodeStart<SimParams>,
    shared: Arc<Shared>,
    running: Option<Running>,
    /// Lockstep: the plant, stepped here.
    lockstep: Option<Box<Lockstep>>,
    log_throttle: LogThrottle,
    node_params: NodeParams<SimParams>,
    t0: i64,
    /// Counts configure and cleanup: the I/O loop takes the new subscriptions.
    generation: u64,
}

/// One taken `joint_commands` message as a command for the configured joints, or why not
/// (an undecodable message is refused like an invalid one). Received now.
fn decode_command(input: Input, p: &SimParams) -> Result<CommandSample, String> {
    let undecodable = |e| Err(format!("joint_commands: undecodable message: {e:?}"));
    match input {
        Input::JointState(Ok((msg, _))) => command_from_msg(&msg, &p.joint_names, now_ns()),
        Input::Array(Ok((msg, _))) => {
            let (sec, nsec) = wall_time();
            let wall_ns = sec as i64 * 1_000_000_000 + nsec as i64;
            command_from_array(&msg, &p.joint_names, &p.command_order, now_ns(), wall_ns)
        }
        Input::JointState(Err(e)) => undecodable(e),
        Input::Array(Err(e)) => undecodable(e),
    }
}

/// A decoded command for the plant, or `None`: ignored and counted while inactive; a
/// refusal counted (so `/diagnostics` shows it) and logged at most once a second.
fn admit_command(
    shared: &Shared,
    throttle: &mut LogThrottle,
    r: Result<CommandSample, String>,
) -> Option<CommandSample> {
    match r {
        Ok(_) if !shared.active.load(Relaxed) => {
            shared.ignored_inactive.fetch_add(1, Relaxed);
            None
        }
        Ok(c) => Some(c),
        Err(e) => {
            refuse(shared, throttle, e);
            None
        }
    }
}

/// A refused input (a command, a parameter change): logged at most once a second, counted,
/// kept as the last rejection.
fn refuse(shared: &Shared, throttle: &mut LogThrottle, e: String) {
    if let Some(skipped) = throttle.admit(&e, now_ns()) {
        warn!("refused: {}", LogThrottle::line(&e, skipped));
    }
    shared.rejected.fetch_add(1, Relaxed);
    if let Ok(mut g) = shared.last_rejection.lock() {
        *g = e;
    }
}

/// The I/O loop (the shell's, [`shell::run`]) over the commands and, in lockstep, the
/// resend timer.
impl ManagedNode for Io {
    type Params = SimParams;
    type Subscriptions = Subscriptions;
    type Input = Input;

    fn fqn(&self) -> &str {
        &self.start.fqn
    }

    fn autostart(&self) -> bool {
        self.start.params.autostart
    }

    fn diagnostics_period(&self) -> Duration {
        Duration::from_secs_f64(self.start.params.diagnostics_period_s)
    }

    fn generation(&self) -> u64 {
        self.generation
    }

    /// Lockstep only: in wall clock the plant thread takes the commands itself.
    fn subscriptions(&self) -> Option<Subscriptions> {
        self.running.as_ref().and_then(|r| r.topics.commands.clone())
    }

    /// One take per command (`async_take`), as the sim has always read them (a persistent
    /// stream here was tried: lockstep 7.4–8.3× against 8.1–9.3× with this, within noise
    /// in a second sitting, so the known path stays).
    fn inputs(commands: &Subscriptions) -> LocalBoxStream<'_, Input> {
        match commands {
            CommandSubscription::JointState(s) => {
                futures::stream::unfold(s, |s| async move { Some((Input::JointState(s.async_take().await), s)) })
                    .boxed_local()
            }
            CommandSubscription::Array(s) => {
                futures::stream::unfold(s, |s| async move { Some((Input::Array(s.async_take().await), s)) })
                    .boxed_local()
            }
        }
    }

    /// Lockstep: resend the last state if its command has not come.
    fn timer_period(&self) -> Option<Duration> {
        self.lockstep.is_some().then_some(LOCKSTEP_RETRY)
    }

    fn on_timer(&mut self, _node: &Node) {
        if let Some(l) = self.lockstep.as_mut() {
            l.on_tick();
        }
    }

    /// Lockstep: a command validated as it arrives steps the plant; a refusal (an
    /// undecodable message too) counted.
    fn on_input(&mut self, _node: &Node, input: Input) {
        let r = decode_command(input, &self.start.params);
        if let Some(c) = admit_command(&self.shared, &mut self.log_throttle, r) {
            if let Some(l) = self.lockstep.as_mut() {
                l.on_command(c);
            }
        }
    }

    fn node_params(&self) -> &NodeParams<SimParams> {
        &self.node_params
    }

    /// Every change is refused (read-only); the refusals count as refused inputs.
    fn on_param_event(&mut self, _node: &Node, event: ParamEvent<SimParams>) {
        if let ParamEvent::Refused(r) = event {
            refuse(&self.shared, &mut self.log_throttle, r);
        }
    }

    fn publish_diagnostics(&self) {
        if let Some(r) = &self.running {
            let elapsed = (now_ns() - self.t0) as f64 * 1e-9;
            let _ =
                r.topics
                    .diagnostics
                    .publish(diagnostics(&self.shared, &self.start.params, &self.start.fqn, elapsed));
        }
    }
}

impl Managed for Io {
    /// The parameters read again (the model file too), the topics, the plant (state 0 out
    /// in lockstep; the plant thread otherwise), inactive: commands ignored.
    fn configure(&mut self, node: &mut Node) -> std::result::Result<(), String> {
        self.start.params = self.node_params.revalidate("model")?;
        let (mut topics, pubs) = create_topics(node, &self.start).map_err(|e| format!("creating the topics: {e}"))?;
        self.shared.shutdown.store(false, Relaxed);
        self.shared.active.store(false, Relaxed);
        let thread = match start_thread(&self.shared, &self.start.params, pubs, &mut topics.commands)
            .map_err(|e| format!("starting the plant: {e}"))?
        {
            PlantRun::Thread(h) => Some(h),
            PlantRun::Lockstep(l) => {
                self.lockstep = Some(l);
                None
            }
        };
        self.running = Some(Running { topics, thread });
        self.generation += 1;
        Ok(())
    }

    fn activate(&mut self) -> std::result::Result<(), String> {
        self.shared.active.store(true, Relaxed);
        self.publish_diagnostics();
        Ok(())
    }

    fn deactivate(&mut self) -> std::result::Result<(), String> {
        self.shared.active.store(false, Relaxed);
        self.publish_diagnostics();
        Ok(())
    }

    /// Stop the plant, say how far it got, drop the topics.
    fn cleanup(&mut self) -> std::result::Result<(), String> {
        self.generation += 1;
        self.shared.shutdown.store(true, Relaxed);
        self.lockstep = None;
        if let Some(h) = self.running.take().and_then(|r| r.thread) {
            let _ = h.join();
        }
        let steps = self.shared.steps.load(Relaxed);
        println!(
            "{}: stopped after {steps} steps ({:.3} s of plant time)",
            self.start.fqn,
            steps as f64 / self.start.params.rate_hz
        );
        Ok(())
    }
}

/// Run the sim node with the process arguments. A managed node: it starts unconfigured
/// and, with `lifecycle.autostart` (the default), configures and activates itself.
pub fn main(argv: Vec<String>) -> Result<()> {
    let start = parse(argv)?;
    shell::apply_io_priority(start.params.realtime_io_priority, start.params.use_sim_time);
    shell::apply_cpu_affinity(&start.params.realtime_cpu_affinity);
    let (ctx, domain) = make_context(&start.args)?;
    log_start(&start, domain);
    let (node, node_params, services) = build_node(&ctx, &start)?;
    let mut io = Io {
        start,
        shared: Arc::new(Shared::new()),
        running: None,
        lockstep: None,
        log_throttle: LogThrottle::new(1.0),
        node_params,
        t0: now_ns(),
        generation: 0,
    };
    shell::run(&mut io, node, services)
}
