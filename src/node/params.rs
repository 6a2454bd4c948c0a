//! The parameter protocol's ROS side, for both nodes: a [`ParamStore`] behind ros2-client's
//! validator and set action, the describer of the parameter services from the node's
//! schema, and the listener that hands the I/O loop each applied change (a fresh validated
//! view) or refusal, and writes back the values a change brought with it.

use std::sync::mpsc::{channel, Receiver, Sender};
use std::sync::{Arc, Mutex};

use ros2_client::{Node, NodeOptions};
use tracing::warn;

use crate::params::Schema;
use crate::ros::node_params as np;
use crate::ros::param_services::{ParameterInfo, ParameterServices};
use crate::ros::param_store::{Applied, ParamStore};

/// What the listener hands the I/O loop.
pub enum ParamEvent<P> {
    /// A change was validated and applied: run with `Applied::view` from now on.
    Applied(Applied<P>),
    /// A change was refused (the reason `set_parameters` gave).
    Refused(String),
}

/// A node's parameters on the bus.
pub struct NodeParams<P> {
    store: Arc<Mutex<ParamStore<P>>>,
    events: Receiver<ParamEvent<P>>,
}

/// Declare the store's values on `opts` and route every set through the store.
pub fn attach<P: Clone + Send + 'static>(
    mut opts: NodeOptions,
    mut store: ParamStore<P>,
) -> (NodeOptions, NodeParams<P>) {
    for (k, v) in store.declarations() {
        opts = opts.declare_parameter(&k, np::to_ros(&v));
    }
    let store = Arc::new(Mutex::new(store));
    let (tx, events) = channel::<ParamEvent<P>>();
    let (s_v, tx_v) = (store.clone(), tx.clone());
    opts = opts.parameter_validator(Box::new(move |name, value| {
        let Some(v) = np::from_ros(value) else {
            return Err(format!("`{name}`: unsupported value type"));
        };
        let r = s_v
            .lock()
            .map_err(|_| "internal error: parameter store poisoned".to_string())?
            .propose(name, &v);
        if let Err(e) = &r {
            let _ = tx_v.send(ParamEvent::Refused(format!("parameter {name}: {e}")));
        }
        r
    }));
    let s_a = store.clone();
    opts = opts.parameter_set_action(Box::new(move |name, value| {
        if let (Some(v), Ok(mut g)) = (np::from_ros(value), s_a.lock()) {
            if let Some(applied) = g.commit(name, &v) {
                send(&tx, applied);
            }
        }
        Ok(())
    }));
    (opts, NodeParams { store, events })
}

fn send<P>(tx: &Sender<ParamEvent<P>>, applied: Applied<P>) {
    let _ = tx.send(ParamEvent::Applied(applied));
}

/// The parameter services of `node`, describing its parameters from `schema`.
pub fn services(
    node: &mut Node,
    schema: &'static Schema,
) -> Result<ParameterServices, crate::ros::param_services::ParamServiceError> {
    Ok(ParameterServices::new(node)?.with_describer(Arc::new(move |n: &str| {
        schema.get(n).map(|p| ParameterInfo {
            description: p.description,
            constraints: p.constraints(),
            read_only: p.read_only,
            range: p.range(),
        })
    })))
}

/// Start-up step 2 of both nodes: the node (with `/rosout`), its parameters declared from
/// `store`, the parameter services described from `store`'s schema.
pub fn build_node<P: Clone + Send + 'static>(
    ctx: &ros2_client::Context,
    ns: &str,
    name: &str,
    store: ParamStore<P>,
) -> anyhow::Result<(Node, NodeParams<P>, ParameterServices)> {
    let schema = store.schema();
    let opts = NodeOptions::new().enable_rosout(true).start_parameter_services(false);
    let (opts, params) = attach(opts, store);
    let mut node = ctx.new_node(ros2_client::NodeName::new(ns, name)?, opts)?;
    let services = services(&mut node, schema)?;
    Ok((node, params, services))
}

impl<P: Clone> NodeParams<P> {
    /// The next change or refusal, if any (never blocks). An applied change's other values
    /// (a gain file's) are written back first, so `ros2 param get` shows them.
    pub fn next(&self, node: &Node) -> Option<ParamEvent<P>> {
        let event = self.events.try_recv().ok()?;
        if let ParamEvent::Applied(a) = &event {
            self.mirror(node, a);
        }
        Some(event)
    }

    fn mirror(&self, node: &Node, a: &Applied<P>) {
        for (k, v) in &a.mirror {
            let shown = node.get_parameter(k).and_then(|x| np::from_ros(&x));
            let result = if shown.as_ref() == Some(v) {
                Ok(())
            } else {
                node.set_parameter(k, np::to_ros(v))
            };
            if shown.as_ref() == Some(v) || result.is_err() {
                if let Ok(mut g) = self.store.lock() {
                    g.forget_expected(k);
                }
            }
            if let Err(e) = result {
                warn!("could not mirror parameter {k}: {e}");
            }
        }
    }

    /// The current set read again, its files included ([`ParamStore::revalidate`]).
    pub fn revalidate(&self, name: &str) -> Result<P, String> {
        self.store
            .lock()
            .map_err(|_| "internal error: parameter store poisoned".to_string())?
            .revalidate(name)
    }

    /// A value of the current set.
    pub fn get(&self, name: &str) -> Option<crate::gains::ParamValue> {
        self.store.lock().ok().and_then(|g| g.map().get(name).cloned())
    }
}
