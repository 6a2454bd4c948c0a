//! What every node's imperative shell shares: the tokio runtime and the ros2-client
//! spinner, the signals, the managed-node (lifecycle) driver around a node's own
//! configure / activate / deactivate / cleanup / shutdown steps ([`Managed`]), and the I/O
//! loop itself ([`run`]): signals, the node's inputs, the parameter and lifecycle services
//! with the parameter events (refusals counted by the node), the diagnostics tick, and the
//! shutdown from whatever state the node is in.
//!
//! A managed node ([`ManagedNode`]) supplies its topics (as the inputs of a configuration),
//! its steps and its diagnostics; `rpp_record` and `rpp_view`, plain nodes, use the
//! runtime, the spinner and [`Signals`].

use std::sync::Arc;
use std::time::Duration;

use futures::stream::LocalBoxStream;
use ros2_client::dds::rustdds::DataListener;
use ros2_client::Node;
use tracing::warn;

use crate::node::params::{NodeParams, ParamEvent};
use crate::ros::param_services::ParameterServices;

use crate::ros::lifecycle::{self as lc, Machine, Outcome, State, Step};
use crate::ros::lifecycle_services::LifecycleServices;

pub use crate::ros::bus::{runtime, spin};

/// A signal the node reacts to.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Signal {
    /// SIGINT or SIGTERM: shut down from any state.
    Stop,
    /// SIGHUP: reload (the controller's gain file).
    Hangup,
}

/// SIGINT, SIGTERM and SIGHUP as one stream.
pub struct Signals {
    int: tokio::signal::unix::Signal,
    term: tokio::signal::unix::Signal,
    hup: tokio::signal::unix::Signal,
}

impl Signals {
    /// Install the handlers (inside the runtime).
    pub fn new() -> std::io::Result<Self> {
        use tokio::signal::unix::{signal, SignalKind};
        Ok(Self {
            int: signal(SignalKind::interrupt())?,
            term: signal(SignalKind::terminate())?,
            hup: signal(SignalKind::hangup())?,
        })
    }

    /// The next signal (cancel-safe).
    pub async fn next(&mut self) -> Signal {
        tokio::select! {
            _ = self.int.recv() => Signal::Stop,
            _ = self.term.recv() => Signal::Stop,
            _ = self.hup.recv() => Signal::Hangup,
        }
    }
}

/// The next item of `stream`, or never when there is none (the node is not configured).
pub async fn next_of<S: futures::Stream + Unpin>(stream: Option<&mut S>) -> Option<S::Item> {
    use futures::StreamExt;
    match stream {
        Some(s) => s.next().await,
        None => std::future::pending().await,
    }
}

/// The next tick of `timer`, or never when there is none.
async fn tick_of(timer: Option<&mut tokio::time::Interval>) {
    match timer {
        Some(t) => {
            t.tick().await;
        }
        None => std::future::pending().await,
    }
}

/// A managed node's steps, as `rclcpp_lifecycle`'s `on_configure` & co.: each returns
/// `Err(reason)` to refuse (the node stays where it was; configure: unconfigured).
pub trait Managed {
    /// Load and validate the whole parameter set (gain file, model file), create the
    /// topics, start the threads.
    fn configure(&mut self, node: &mut Node) -> Result<(), String>;
    /// Start acting (the controller commands, the sim applies commands).
    fn activate(&mut self) -> Result<(), String>;
    /// Stop acting from the next cycle.
    fn deactivate(&mut self) -> Result<(), String>;
    /// Stop the threads, drop the topics (back to unconfigured).
    fn cleanup(&mut self) -> Result<(), String>;
}

/// Run `step` on `node`: a refusal is logged with its reason and is a failure.
fn run_step(m: &mut dyn Managed, node: &mut Node, state: State, step: Step, fqn: &str) -> Outcome {
    let r = match step {
        Step::Configure => m.configure(node),
        Step::Activate => m.activate(),
        Step::Deactivate => m.deactivate(),
        Step::Cleanup => m.cleanup(),
        // shutdown from any primary state: undo what that state holds
        Step::Shutdown => {
            let r = if state == State::Active { m.deactivate() } else { Ok(()) };
            r.and_then(|_| {
                if state == State::Unconfigured {
                    Ok(())
                } else {
                    m.cleanup()
                }
            })
        }
    };
    match r {
        Ok(()) => Outcome::Success,
        Err(reason) => {
            warn!("{fqn}: {step:?} failed: {reason}");
            Outcome::Failure
        }
    }
}

/// How long a finalized node keeps answering before it exits ([`Lifecycle::linger`]).
pub const FINALIZED_LINGER: std::time::Duration = std::time::Duration::from_millis(500);

/// A node's lifecycle: its state machine and its lifecycle services.
pub struct Lifecycle {
    machine: Machine,
    services: LifecycleServices,
    fqn: String,
}

impl Lifecycle {
    /// The lifecycle services of `node`, which starts unconfigured.
    pub fn new(node: &mut Node) -> anyhow::Result<Self> {
        Ok(Self {
            machine: Machine::new(),
            services: LifecycleServices::new(node)?,
            fqn: node.fully_qualified_name(),
        })
    }

    pub fn state(&self) -> State {
        self.machine.state()
    }

    /// `lifecycle.autostart`: configure, then activate, as a lifecycle manager would (the
    /// same transitions, events and checks as `ros2 lifecycle set`).
    pub fn autostart(&mut self, m: &mut dyn Managed, node: &mut Node) -> bool {
        self.request(m, node, lc::id::CONFIGURE) && self.request(m, node, lc::id::ACTIVATE)
    }

    /// Request transition `id` locally (e.g. shutdown on a signal).
    pub fn request(&mut self, m: &mut dyn Managed, node: &mut Node, id: u8) -> bool {
        let fqn = &self.fqn;
        self.services.request(&mut self.machine, id, "", &mut |step, from| {
            run_step(m, node, from, step, fqn)
        })
    }

    /// The shutdown transition from the current primary state (none when finalized).
    pub fn shutdown(&mut self, m: &mut dyn Managed, node: &mut Node) {
        let id = match self.machine.state() {
            State::Unconfigured => lc::id::UNCONFIGURED_SHUTDOWN,
            State::Inactive => lc::id::INACTIVE_SHUTDOWN,
            State::Active => lc::id::ACTIVE_SHUTDOWN,
            _ => return,
        };
        self.request(m, node, id);
    }

    /// Finalized: keep answering lifecycle requests for [`FINALIZED_LINGER`] (`get_state`
    /// says `finalized`), so the reply to the `shutdown` request reaches its client before
    /// the process and its DDS participant are gone (seen lost under Cyclone otherwise).
    pub async fn linger(&mut self, m: &mut dyn Managed, node: &mut Node) {
        let end = tokio::time::Instant::now() + FINALIZED_LINGER;
        while tokio::time::Instant::now() < end {
            tokio::time::sleep(std::time::Duration::from_millis(5)).await;
            self.poll(m, node);
        }
    }

    /// The service tick's lifecycle part: answer the pending requests; once finalized,
    /// [`linger`](Self::linger) and return true (the node's loop ends).
    pub async fn tick(&mut self, m: &mut dyn Managed, node: &mut Node) -> bool {
        self.poll(m, node);
        if self.state() != State::Finalized {
            return false;
        }
        self.linger(m, node).await;
        true
    }

    /// Call `wake` when a lifecycle request arrives.
    pub fn set_wake(&self, wake: &DataListener) {
        self.services.set_wake(wake);
    }

    /// Lifecycle requests kept back or deferred (poll again soon).
    pub fn busy(&self) -> bool {
        self.services.busy()
    }

    /// Answer the pending lifecycle requests, running the steps they ask for.
    pub fn poll(&mut self, m: &mut dyn Managed, node: &mut Node) {
        let fqn = &self.fqn;
        self.services
            .poll(&mut self.machine, &mut |step, from| run_step(m, node, from, step, fqn));
    }
}

/// Step 0, before the DDS participant exists: this thread (the I/O thread) at
/// `realtime.io_priority`, which the threads it creates inherit — RustDDS's event loop and
/// discovery threads, and the loop threads until they set their own. Wall clock only; one
/// warning when the system refuses it.
pub fn apply_io_priority(io_priority: i32, use_sim_time: bool) {
    if use_sim_time {
        return;
    }
    if let Some(w) = crate::rt::realtime::apply_io(io_priority) {
        warn!("{w}");
    }
}

/// Step 0 too: this thread's CPU cores (`realtime.cpu_affinity`; empty: as started), which
/// every thread it creates inherits, in both clock modes; one warning naming the cores the
/// machine does not offer.
pub fn apply_cpu_affinity(cpus: &[usize]) {
    if let Some(w) = crate::rt::realtime::apply_affinity(cpus) {
        warn!("{w}");
    }
}

/// The service tick's period while work is left that no arrival announces (a request
/// kept back for its requester's reply reader, a deferred reply, an executing action
/// goal's feedback and verdict): s.
pub const SERVICE_PERIOD: Duration = Duration::from_millis(5);

/// The service tick's period otherwise (s): requests wake the tick when they arrive (a
/// listener on every service's request reader), so this only bounds how late the node's
/// own polled work runs (the loop's warnings logged, its setpoint activations taken into
/// the IAE monitor — whose history covers 1 024 states — and old action results expired).
pub const IDLE_SERVICE_PERIOD: Duration = Duration::from_millis(50);

/// A managed node, as the shell's [`run`] drives it: its steps ([`Managed`]), its inputs
/// (one stream per configuration, over the subscriptions `configure` created), its
/// parameter events and its diagnostics.
pub trait ManagedNode: Managed {
    /// The node's validated parameter view.
    type Params: Clone;
    /// Handles on the subscriptions of a configuration (cheap clones: `Rc`s).
    type Subscriptions: 'static;
    /// One input of the node (a decoded message, a refusal, a timer).
    type Input;
    /// The fully qualified node name (for messages).
    fn fqn(&self) -> &str;
    /// `lifecycle.autostart`.
    fn autostart(&self) -> bool;
    /// The `/diagnostics` period.
    fn diagnostics_period(&self) -> Duration;
    /// Changes whenever the subscriptions do (configure, cleanup): the loop then takes the
    /// new ones.
    fn generation(&self) -> u64;
    /// The subscriptions of the current configuration (none while unconfigured).
    fn subscriptions(&self) -> Option<Self::Subscriptions>;
    /// The inputs over `subs`, merged into one stream that lives as long as the
    /// configuration (a persistent stream, not a new take per message).
    fn inputs(subs: &Self::Subscriptions) -> LocalBoxStream<'_, Self::Input>;
    /// Handle one input.
    fn on_input(&mut self, node: &Node, input: Self::Input);
    /// A timer of the current configuration, if it needs one (the sim's lockstep resend):
    /// its period (default: none).
    fn timer_period(&self) -> Option<Duration> {
        None
    }
    /// The timer fired.
    fn on_timer(&mut self, _node: &Node) {}
    /// The node's parameters on the bus.
    fn node_params(&self) -> &NodeParams<Self::Params>;
    /// A parameter change applied or refused (a refusal counts as a refused input).
    fn on_param_event(&mut self, node: &Node, event: ParamEvent<Self::Params>);
    /// Work of the service tick before the services are answered (default: none).
    fn on_service_tick(&mut self, _node: &Node) {}
    /// Call `wake` when a request arrives for services of the node's own (the action's;
    /// default: none).
    fn set_service_wake(&mut self, _wake: &DataListener) {}
    /// Whether the node's tick work needs the short [`SERVICE_PERIOD`] now (default: no).
    fn service_busy(&self) -> bool {
        false
    }
    /// SIGHUP (default: ignored).
    fn on_hangup(&mut self, _node: &Node) {}
    /// Publish `/diagnostics` (configured only).
    fn publish_diagnostics(&self);
}

/// The service tick: the node's own tick work, the parameter services and their events.
fn service_tick<N: ManagedNode>(io: &mut N, node: &Node, services: &ParameterServices) {
    io.on_service_tick(node);
    services.poll(node);
    while let Some(event) = io.node_params().next(node) {
        io.on_param_event(node, event);
    }
}

/// The service tick is due: its period ran out, or a request arrived.
async fn service_due(period: std::pin::Pin<&mut tokio::time::Sleep>, wake: &tokio::sync::Notify) {
    tokio::select! {
        _ = period => {}
        _ = wake.notified() => {}
    }
}

/// The service tick's next period: short while anything has work left that no request
/// announces, else idle.
fn service_period<N: ManagedNode>(io: &N, services: &ParameterServices, lifecycle: &Lifecycle) -> Duration {
    if io.service_busy() || services.busy() || lifecycle.busy() {
        SERVICE_PERIOD
    } else {
        IDLE_SERVICE_PERIOD
    }
}

/// Run a managed node until SIGINT or SIGTERM or a lifecycle shutdown: the runtime and the
/// spinner, the lifecycle services (with `lifecycle.autostart` it configures and
/// activates first), then one select over signals, the node's inputs, the service tick and
/// the diagnostics tick; on the way out the last diagnostics and the shutdown transition
/// from whatever state it is in. The service tick runs when a request arrives (the
/// services' readers wake it from RustDDS's event loop) and otherwise every
/// [`SERVICE_PERIOD`] while there is work left, every [`IDLE_SERVICE_PERIOD`] when not: a
/// node at rest is not woken 200 times a second to find nothing.
pub fn run<N: ManagedNode>(io: &mut N, mut node: Node, services: ParameterServices) -> anyhow::Result<()> {
    let (rt, local) = runtime()?;
    local.block_on(&rt, async {
        spin(&mut node)?;
        let mut lifecycle = Lifecycle::new(&mut node)?;
        if io.autostart() && !lifecycle.autostart(io, &mut node) {
            warn!(
                "{}: autostart did not reach active; waiting for lifecycle requests",
                io.fqn()
            );
        }
        let wake = Arc::new(tokio::sync::Notify::new());
        let listener: DataListener = {
            let wake = wake.clone();
            Arc::new(move || wake.notify_one())
        };
        services.set_wake(&listener);
        lifecycle.set_wake(&listener);
        io.set_service_wake(&listener);
        let mut diag_tick = tokio::time::interval(io.diagnostics_period());
        // due at once: requests that came before the listeners were set are answered now
        let svc_tick = tokio::time::sleep(Duration::ZERO);
        tokio::pin!(svc_tick);
        let mut signals = Signals::new()?;
        'configuration: loop {
            let generation = io.generation();
            let subs = io.subscriptions();
            let mut inputs = subs.as_ref().map(N::inputs);
            let mut timer = io.timer_period().map(tokio::time::interval);
            tracing::debug!("I/O inputs for configuration {generation}: {}", subs.is_some());
            loop {
                tokio::select! {
                    s = signals.next() => match s {
                        Signal::Stop => break 'configuration,
                        // a reload's parameter events are taken at once
                        Signal::Hangup => {
                            io.on_hangup(&node);
                            svc_tick.as_mut().reset(tokio::time::Instant::now());
                        }
                    },
                    Some(input) = next_of(inputs.as_mut()) => io.on_input(&node, input),
                    _ = tick_of(timer.as_mut()) => io.on_timer(&node),
                    _ = service_due(svc_tick.as_mut(), &wake) => {
                        service_tick(io, &node, &services);
                        if lifecycle.tick(io, &mut node).await {
                            break 'configuration;
                        }
                        let next = tokio::time::Instant::now() + service_period(io, &services, &lifecycle);
                        svc_tick.as_mut().reset(next);
                        if io.generation() != generation {
                            break;
                        }
                    }
                    _ = diag_tick.tick() => io.publish_diagnostics(),
                }
            }
        }
        io.publish_diagnostics();
        lifecycle.shutdown(io, &mut node);
        Ok(())
    })
}
