//! The parameter protocol of a node, without DDS: the validated set of values and its typed
//! view, a proposed change validated as a whole ([`ParamStore::propose`]), applied
//! ([`ParamStore::commit`]) into a fresh view for the loop, and the values it brought
//! besides the one set (a gain file's) to mirror back into the node's declared parameters.
//!
//! ros2-client runs a node's validator, then its set action, for every value that is
//! declared or set — also for the node's own declarations at start-up and its own
//! write-backs. The store tells those apart without flags: the values it hands out to be
//! written ([`ParamStore::declarations`], [`Applied::mirror`]) are *expected* writes, taken
//! as they are, once each.

use crate::gains::{ParamMap, ParamValue};
use crate::params::{ParamSpec, Schema};
use crate::ros::node_params::NodeParamError;

/// The node's typed, validated view of a whole parameter set.
pub type Build<P> = fn(&ParamMap) -> Result<P, NodeParamError>;

/// What setting a parameter does to the rest of the set before it is validated (the
/// controller's `gains_file` writes the file's gains into it): `(map, name, value, fqn)`.
pub type Expand = fn(&mut ParamMap, &str, &ParamValue, &str) -> Result<(), String>;

/// A change that was applied.
#[derive(Clone, Debug, PartialEq)]
pub struct Applied<P> {
    /// The set before.
    pub previous: ParamMap,
    /// The set now.
    pub map: ParamMap,
    /// Its typed view: what the loop runs with from now on.
    pub view: P,
    /// Values that changed besides the one set (a gain file's), to be written back so that
    /// `ros2 param get` shows them; the store expects these writes.
    pub mirror: Vec<(String, ParamValue)>,
}

/// A node's parameters and the rules for changing them.
#[derive(Debug)]
pub struct ParamStore<P> {
    schema: &'static Schema,
    fqn: String,
    map: ParamMap,
    view: P,
    build: Build<P>,
    expand: Option<Expand>,
    /// The last change `propose` accepted, waiting for `commit`.
    pending: Option<(String, ParamMap, P)>,
    /// Writes the node makes itself (declarations, mirrors), accepted once each.
    expected: Vec<(String, ParamValue)>,
}

impl<P: Clone> ParamStore<P> {
    /// A store holding `map`, which must validate (`build`).
    pub fn new(
        schema: &'static Schema,
        fqn: &str,
        map: ParamMap,
        build: Build<P>,
        expand: Option<Expand>,
    ) -> Result<Self, NodeParamError> {
        let view = build(&map)?;
        Ok(Self {
            schema,
            fqn: fqn.to_string(),
            map,
            view,
            build,
            expand,
            pending: None,
            expected: Vec::new(),
        })
    }

    /// The values to declare the node with (expected once each as the node declares them).
    pub fn declarations(&mut self) -> Vec<(String, ParamValue)> {
        let d: Vec<_> = self.map.iter().map(|(k, v)| (k.clone(), v.clone())).collect();
        self.expected.extend(d.iter().cloned());
        d
    }

    /// The current set.
    pub fn map(&self) -> &ParamMap {
        &self.map
    }

    /// Its typed view.
    pub fn view(&self) -> &P {
        &self.view
    }

    /// The node's schema.
    pub fn schema(&self) -> &'static Schema {
        self.schema
    }

    /// The schema's entry of `name` (for `describe_parameters`).
    pub fn describe(&self, name: &str) -> Option<&'static ParamSpec> {
        self.schema.get(name)
    }

    /// The set and view that setting `name` to `value` would give, validated as a whole;
    /// the error is the reason `set_parameters` gives, naming the parameter. Changes nothing.
    pub fn validate(&self, name: &str, value: &ParamValue) -> Result<(ParamMap, P), String> {
        self.schema.check_change(name, value)?;
        let mut map = self.map.clone();
        map.insert(name.to_string(), value.clone());
        if let Some(expand) = self.expand {
            expand(&mut map, name, value, &self.fqn)?;
        }
        let view = (self.build)(&map).map_err(|e| e.to_string())?;
        Ok((map, view))
    }

    /// The view the current set gives when read again — with the file `name` names (a
    /// gain file) expanded afresh and every file the set names (model) loaded again —,
    /// validated as a whole (a lifecycle `configure`). Changes nothing.
    pub fn revalidate(&self, name: &str) -> Result<P, String> {
        let mut map = self.map.clone();
        if let (Some(expand), Some(value)) = (self.expand, self.map.get(name).cloned()) {
            expand(&mut map, name, &value, &self.fqn)?;
        }
        (self.build)(&map).map_err(|e| e.to_string())
    }

    /// The validator's half: an expected write is taken as it is; anything else is
    /// validated and, if good, held for [`ParamStore::commit`].
    pub fn propose(&mut self, name: &str, value: &ParamValue) -> Result<(), String> {
        if self.expected.iter().any(|(k, v)| k == name && v == value) {
            return Ok(());
        }
        let (map, view) = self.validate(name, value)?;
        self.pending = Some((name.to_string(), map, view));
        Ok(())
    }

    /// The set action's half: applies what `propose` held for `name` (`None` for an
    /// expected write, which it consumes).
    pub fn commit(&mut self, name: &str, value: &ParamValue) -> Option<Applied<P>> {
        if let Some(i) = self.expected.iter().position(|(k, v)| k == name && v == value) {
            self.expected.swap_remove(i);
            return None;
        }
        let (set_name, map, view) = self.pending.take().filter(|(n, _, _)| n == name)?;
        let mirror: Vec<(String, ParamValue)> = map
            .iter()
            .filter(|(k, v)| **k != set_name && self.map.get(*k) != Some(*v))
            .map(|(k, v)| (k.clone(), v.clone()))
            .collect();
        self.expected.extend(mirror.iter().cloned());
        let previous = std::mem::replace(&mut self.map, map.clone());
        self.view = view.clone();
        Some(Applied {
            previous,
            map,
            view,
            mirror,
        })
    }

    /// Drop the expected write of `name` (the node could not make it).
    pub fn forget_expected(&mut self, name: &str) {
        self.expected.retain(|(k, _)| k != name);
    }
}
