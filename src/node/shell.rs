//! What every node's imperative shell shares: the tokio runtime and the ros2-client
//! spinner, the signals, and the managed-node (lifecycle) driver around a node's own
//! configure / activate / deactivate / cleanup / shutdown steps ([`Managed`]).
//!
//! A node keeps its own select loop over its own inputs, and hands the shell's pieces the
//! rest: `runtime()` once, `spin()` inside it, [`Signals`] in the select, and a
//! [`Lifecycle`] polled with the parameter services on the service tick.

use ros2_client::{MessageInfo, Node, Subscription};
use tracing::warn;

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

/// The next message of `sub`, or never when there is no subscription (the node is not
/// configured). Cancel-safe: a message is taken only when it is returned.
pub async fn next_message<M: 'static + serde::de::DeserializeOwned>(
    sub: Option<&Subscription<M>>,
) -> ros2_client::ReadResult<(M, MessageInfo)> {
    match sub {
        Some(s) => s.async_take().await,
        None => std::future::pending().await,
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

    /// Answer the pending lifecycle requests, running the steps they ask for.
    pub fn poll(&mut self, m: &mut dyn Managed, node: &mut Node) {
        let fqn = &self.fqn;
        self.services
            .poll(&mut self.machine, &mut |step, from| run_step(m, node, from, step, fqn));
    }
}
