//! The ROS 2 parameter services, served in both request/reply mappings of the Jazzy RMWs
//! (the raw endpoints and the mapping rules: [`super::services`]).
//!
//! `ros2-client` serves a node's parameter services only in Fast DDS's request mapping
//! (`ServiceMapping::Enhanced`, hard-coded in `Node::spinner`), so `ros2 param` hangs
//! under `rmw_cyclonedds_cpp`. [`ParameterServices`] serves the six services
//! (`get_parameters`, `get_parameter_types`, `set_parameters`,
//! `set_parameters_atomically`, `list_parameters`, `describe_parameters`) of a node
//! created with `NodeOptions::start_parameter_services(false)`, each request answered in
//! the mapping it came in.
//!
//! Parameter reads and writes go through the node's own parameter API
//! (`Node::get_parameter`, `Node::set_parameter` — which runs
//! `NodeOptions::parameter_validator` and `parameter_set_action` and publishes
//! `/parameter_events` —, `Node::list_parameters`, `Node::has_parameter`), so validation
//! lives in one place. `set_parameters_atomically` validates every parameter before it
//! sets any; since `ros2-client` does not expose the node's validator, hand the same
//! function to [`ParameterServices::with_validator`] (see [`ParameterCheck`]) for that
//! pre-check, otherwise a refusal during the apply phase is rolled back.
//!
//! Limitation: these endpoints are created on the node's DDS participant, not through
//! `ros2-client`'s node bookkeeping; they are listed in the node's `ros_discovery_info`,
//! so `ros2 param`, `ros2 service list/call` and the graph find them.

use std::collections::BTreeSet;
use std::sync::Arc;

use ros2_client::parameters::{raw, NumericRange, ParameterDescriptor};
use ros2_client::rcl_interfaces::{
    DescribeParametersRequest, DescribeParametersResponse, GetParameterTypesRequest, GetParameterTypesResponse,
    GetParametersRequest, GetParametersResponse, ListParametersRequest, ListParametersResponse, ListParametersResult,
    SetParametersAtomicallyResponse, SetParametersRequest, SetParametersResponse,
};
use ros2_client::{Node, ParameterValue};

use super::services::{decode_exact, encode, DualServices, Request, ServiceSpec};
pub use super::services::{
    mapping_for_vendor, vendor_of, RequestMapping, REPLY_READER_WAIT, VENDOR_ECLIPSE_CYCLONE_DDS,
    VENDOR_EPROSIMA_FAST_DDS, VENDOR_RUSTDDS,
};

/// Errors creating the parameter services.
pub type ParamServiceError = super::services::ServiceError;

/// A parameter check: `Ok(())` accepts `value` for parameter `name`, `Err(reason)`
/// refuses it. The same shape as `NodeOptions::parameter_validator`.
///
/// To have `set_parameters_atomically` validate all parameters before setting any, build
/// the node's validator from the same function and give it to
/// [`ParameterServices::with_validator`]:
///
/// ```ignore
/// let check: ParameterCheck = Arc::new(|name, value| my_rules(name, value));
/// let options = NodeOptions::new()
///     .start_parameter_services(false)
///     .parameter_validator(node_validator(&check));
/// // ... create the node ...
/// let services = ParameterServices::new(&mut node)?.with_validator(check);
/// ```
pub type ParameterCheck = Arc<dyn Fn(&str, &ParameterValue) -> Result<(), String> + Send + Sync>;

/// What `describe_parameters` says about a declared parameter.
#[derive(Clone, Debug, PartialEq)]
pub struct ParameterInfo {
    pub description: &'static str,
    /// `additional_constraints`: the accepted values in words.
    pub constraints: String,
    pub read_only: bool,
    /// `integer_range` / `floating_point_range`.
    pub range: Option<crate::params::NumericRange>,
}

/// The description of a parameter by name (`None`: ros2-client's default descriptor).
pub type ParameterDescriber = Arc<dyn Fn(&str) -> Option<ParameterInfo> + Send + Sync>;

/// What `NodeOptions::parameter_validator` takes.
pub type NodeValidator = Box<dyn Fn(&str, &ParameterValue) -> Result<(), String> + Send + Sync>;

/// A boxed validator for `NodeOptions::parameter_validator` that runs `check`.
pub fn node_validator(check: &ParameterCheck) -> NodeValidator {
    let check = Arc::clone(check);
    Box::new(move |name, value| check(name, value))
}

/// `ListParameters` with rclcpp's semantics (`NodeParameters::list_parameters`).
///
/// Names are split into levels on `.`. With no `prefixes`, lists the names with fewer
/// than `depth` separators; otherwise the names equal to a prefix or below `prefix.`
/// with fewer than `depth` further separators. `depth` 0 (`DEPTH_RECURSIVE`) means
/// unlimited. The returned `prefixes` are the distinct namespaces (up to the last `.`)
/// of the listed names, in order of first appearance; names are listed sorted.
pub fn list_parameters_result(names: &[String], prefixes: &[String], depth: u64) -> ListParametersResult {
    let within_depth = |s: &str| depth == 0 || (s.matches('.').count() as u64) < depth;
    let sorted: BTreeSet<&String> = names.iter().collect();
    let mut result = ListParametersResult {
        names: Vec::new(),
        prefixes: Vec::new(),
    };
    for name in sorted {
        let listed = if prefixes.is_empty() {
            within_depth(name)
        } else {
            prefixes.iter().any(|prefix| {
                name == prefix
                    || name
                        .strip_prefix(prefix.as_str())
                        .and_then(|rest| rest.strip_prefix('.'))
                        .is_some_and(within_depth)
            })
        };
        if !listed {
            continue;
        }
        result.names.push(name.clone());
        if let Some((namespace, _)) = name.rsplit_once('.') {
            if !result.prefixes.iter().any(|p| p == namespace) {
                result.prefixes.push(namespace.to_string());
            }
        }
    }
    result
}

/// The six parameter services, in the order of [`SPECS`].
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Service {
    GetParameters,
    GetParameterTypes,
    SetParameters,
    SetParametersAtomically,
    ListParameters,
    DescribeParameters,
}

const fn spec(name: &'static str, ty: &'static str) -> ServiceSpec {
    ServiceSpec {
        name,
        pkg: "rcl_interfaces",
        namespace: "srv",
        ty,
    }
}

/// `~/<name>` and `rcl_interfaces/srv/<Type>` of each parameter service.
const SPECS: [ServiceSpec; 6] = [
    spec("get_parameters", "GetParameters"),
    spec("get_parameter_types", "GetParameterTypes"),
    spec("set_parameters", "SetParameters"),
    spec("set_parameters_atomically", "SetParametersAtomically"),
    spec("list_parameters", "ListParameters"),
    spec("describe_parameters", "DescribeParameters"),
];

const SERVICES: [Service; 6] = [
    Service::GetParameters,
    Service::GetParameterTypes,
    Service::SetParameters,
    Service::SetParametersAtomically,
    Service::ListParameters,
    Service::DescribeParameters,
];

/// The parameter services of one node, in both request mappings. See the module docs.
pub struct ParameterServices {
    core: DualServices,
    validator: Option<ParameterCheck>,
    describer: Option<ParameterDescriber>,
}

impl ParameterServices {
    /// Create the request readers and reply writers of the six parameter services of
    /// `node` (`rq/<fqn>/<srv>Request`, `rr/<fqn>/<srv>Reply`, types
    /// `rcl_interfaces::srv::dds_::<Type>_Request_` / `_Response_`), each serving both the
    /// Cyclone and the Enhanced mapping. Create the node with
    /// `NodeOptions::start_parameter_services(false)`.
    pub fn new(node: &mut Node) -> Result<Self, ParamServiceError> {
        Ok(ParameterServices {
            core: DualServices::new(node, &SPECS)?,
            validator: None,
            describer: None,
        })
    }

    /// Also run `check` — the same function the node's `parameter_validator` runs (see
    /// [`node_validator`]) — on every parameter of a `set_parameters_atomically` request
    /// before any of them is set.
    pub fn with_validator(mut self, check: ParameterCheck) -> Self {
        self.validator = Some(check);
        self
    }

    /// Describe the node's parameters with `describe` in `describe_parameters` replies
    /// (description, additional constraints, read-only), instead of ros2-client's
    /// placeholder text.
    pub fn with_describer(mut self, describe: ParameterDescriber) -> Self {
        self.describer = Some(describe);
        self
    }

    /// Handle every pending request without blocking and return how many were answered.
    /// Call it from the node's loop, e.g. every 10 ms, with the node the services were
    /// created for.
    pub fn poll(&self, node: &Node) -> usize {
        self.core.poll(&mut |r| self.dispatch(node, r))
    }

    /// Call `wake` when a request arrives ([`DualServices::set_wake`]).
    pub fn set_wake(&self, wake: &ros2_client::dds::rustdds::DataListener) {
        self.core.set_wake(wake);
    }

    /// Work left that no arrival announces ([`DualServices::busy`]).
    pub fn busy(&self) -> bool {
        self.core.busy()
    }

    /// Requests dropped so far (undecodable, wrong mapping, unreadable, overflow).
    pub fn dropped(&self) -> u64 {
        self.core.dropped()
    }

    /// Requests answered so far.
    pub fn answered(&self) -> u64 {
        self.core.answered()
    }

    /// Decode a request of its service's type, act on it, encode the reply.
    fn dispatch(&self, node: &Node, r: Request<'_>) -> Result<Vec<u8>, String> {
        let (body, enc) = (r.body, r.encoding);
        match SERVICES[r.index] {
            Service::GetParameters => {
                decode_exact::<GetParametersRequest>(body, enc).and_then(|q| encode(&self.get_parameters(node, q)))
            }
            Service::GetParameterTypes => decode_exact::<GetParameterTypesRequest>(body, enc)
                .and_then(|q| encode(&self.get_parameter_types(node, q))),
            Service::SetParameters => {
                decode_exact::<SetParametersRequest>(body, enc).and_then(|q| encode(&self.set_parameters(node, q)))
            }
            Service::SetParametersAtomically => decode_exact::<SetParametersRequest>(body, enc)
                .and_then(|q| encode(&self.set_parameters_atomically(node, q))),
            Service::ListParameters => {
                decode_exact::<ListParametersRequest>(body, enc).and_then(|q| encode(&self.list_parameters(node, q)))
            }
            Service::DescribeParameters => decode_exact::<DescribeParametersRequest>(body, enc)
                .and_then(|q| encode(&self.describe_parameters(node, q))),
        }
    }

    fn get_parameters(&self, node: &Node, request: GetParametersRequest) -> GetParametersResponse {
        GetParametersResponse {
            values: request
                .names
                .iter()
                .map(|name| node.get_parameter(name).unwrap_or(ParameterValue::NotSet).into())
                .collect(),
        }
    }

    fn get_parameter_types(&self, node: &Node, request: GetParameterTypesRequest) -> GetParameterTypesResponse {
        GetParameterTypesResponse {
            values: request
                .names
                .iter()
                .map(|name| {
                    let value = node.get_parameter(name).unwrap_or(ParameterValue::NotSet);
                    ParameterValue::to_parameter_type_raw(&value)
                })
                .collect(),
        }
    }

    fn list_parameters(&self, node: &Node, request: ListParametersRequest) -> ListParametersResponse {
        ListParametersResponse {
            result: list_parameters_result(&node.list_parameters(), &request.prefixes, request.depth),
        }
    }

    fn describe_parameters(&self, node: &Node, request: DescribeParametersRequest) -> DescribeParametersResponse {
        DescribeParametersResponse {
            values: request
                .names
                .iter()
                .map(|name| {
                    match node.get_parameter(name) {
                        Some(value) => {
                            let mut d = ParameterDescriptor::from_value(name, &value);
                            if let Some(info) = self.describer.as_ref().and_then(|f| f(name)) {
                                d.description = info.description.to_string();
                                d.additional_constraints = info.constraints;
                                d.read_only = info.read_only;
                                d.range = numeric_range(info.range);
                            }
                            d
                        }
                        None => ParameterDescriptor::unknown(name),
                    }
                    .into()
                })
                .collect(),
        }
    }

    fn set_parameters(&self, node: &Node, request: SetParametersRequest) -> SetParametersResponse {
        SetParametersResponse {
            results: request
                .parameter
                .into_iter()
                .map(|p| {
                    let result = wire_value(&p.name, p.value)
                        .and_then(|value| {
                            refuse_undeclare(node, &p.name, &value)?;
                            Ok(value)
                        })
                        .and_then(|value| node.set_parameter(&p.name, value));
                    if let Err(reason) = &result {
                        tracing::info!(parameter = %p.name, "set_parameters refused: {reason}");
                    }
                    raw::SetParametersResult::from(result)
                })
                .collect(),
        }
    }

    fn set_parameters_atomically(&self, node: &Node, request: SetParametersRequest) -> SetParametersAtomicallyResponse {
        let result = self.set_all_or_nothing(node, request.parameter);
        if let Err(reason) = &result {
            tracing::info!("set_parameters_atomically refused: {reason}");
        }
        SetParametersAtomicallyResponse { result: result.into() }
    }

    /// Validate every parameter, then set them all; on a refusal while setting, restore
    /// the ones already set.
    fn set_all_or_nothing(&self, node: &Node, params: Vec<raw::Parameter>) -> Result<(), String> {
        let mut values = Vec::with_capacity(params.len());
        for p in params {
            let value = wire_value(&p.name, p.value)?;
            self.precheck(node, &p.name, &value)?;
            values.push((p.name, value));
        }
        let mut applied: Vec<(String, ParameterValue)> = Vec::new();
        for (name, value) in values {
            let previous = node.get_parameter(&name).unwrap_or(ParameterValue::NotSet);
            if let Err(reason) = node.set_parameter(&name, value) {
                for (name, old) in applied.into_iter().rev() {
                    if let Err(e) = node.set_parameter(&name, old) {
                        tracing::warn!(parameter = %name, "rollback of atomic set failed: {e}");
                    }
                }
                return Err(reason);
            }
            applied.push((name, previous));
        }
        Ok(())
    }

    /// The checks `Node::set_parameter` will make, made up front.
    fn precheck(&self, node: &Node, name: &str, value: &ParameterValue) -> Result<(), String> {
        refuse_undeclare(node, name, value)?;
        let existing = node.get_parameter(name);
        let strict = !node.allow_undeclared_parameters();
        if existing.is_none() && strict {
            return Err(format!("Setting undeclared parameter '{name}' is not allowed."));
        }
        if let Some(existing) = &existing {
            if strict
                && !matches!(value, ParameterValue::NotSet)
                && !matches!(existing, ParameterValue::NotSet)
                && std::mem::discriminant(existing) != std::mem::discriminant(value)
            {
                return Err(format!(
                    "Cannot change type of parameter '{name}' from {:?} to {:?}.",
                    existing.to_parameter_type(),
                    value.to_parameter_type()
                ));
            }
        }
        if name == "use_sim_time" {
            return match value {
                ParameterValue::Boolean(_) => Ok(()),
                _ => Err(format!("Parameter '{name}' must be Boolean.")),
            };
        }
        match &self.validator {
            Some(check) => check(name, value),
            None => Ok(()),
        }
    }
}

/// The value of a wire `ParameterValue`; an unknown type code is refused (ros2-client
/// would read it as `NotSet`, which deletes the parameter).
fn wire_value(name: &str, value: raw::ParameterValue) -> Result<ParameterValue, String> {
    if value.ptype > raw::ParameterType::STRING_ARRAY {
        return Err(format!(
            "Parameter '{name}': unknown parameter type code {}.",
            value.ptype
        ));
    }
    Ok(value.into())
}

/// Remote deletion (a `NotSet` value) of a parameter is refused unless the node allows
/// undeclared parameters: the descriptors say `dynamic_typing: false`, and rclcpp
/// refuses to undeclare statically typed parameters too.
fn refuse_undeclare(node: &Node, name: &str, value: &ParameterValue) -> Result<(), String> {
    if matches!(value, ParameterValue::NotSet) && node.has_parameter(name) && !node.allow_undeclared_parameters() {
        return Err(format!("Cannot undeclare statically typed parameter '{name}'."));
    }
    Ok(())
}

/// The schema's range as ros2-client's (step 0: any value in the range).
fn numeric_range(r: Option<crate::params::NumericRange>) -> NumericRange {
    use crate::params::NumericRange as R;
    match r {
        None => NumericRange::NotSpecified,
        Some(R::Integer { from, to }) => NumericRange::IntegerRange {
            from_value: from,
            to_value: to,
            step: 0,
        },
        Some(R::FloatingPoint { from, to }) => NumericRange::FloatingPointRange {
            from_value: from,
            to_value: to,
            step: 0.0,
        },
    }
}
