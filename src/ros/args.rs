//! ROS 2 command-line arguments, parsed the way `rcl` does, so `ros2 run` and
//! `ros2 launch` can start these executables like any ROS 2 node.
//!
//! ```text
//! EXE [user args] --ros-args [rules] [-- [user args] [--ros-args [rules] ...]]
//! ```
//!
//! Inside a `--ros-args` section (ended by `--` or by the end of the arguments; several
//! sections are allowed):
//!
//! | argument | effect |
//! |---|---|
//! | `-p` / `--param [node:]NAME:=VALUE` | parameter override; VALUE typed by `rcl`'s YAML rules ([`ParamValue::parse`]) |
//! | `--params-file FILE` | a parameters YAML file (repeatable, order kept; not read here) |
//! | `-r` / `--remap [node:]FROM:=TO` | `__ns:=/ns`, `__node:=name` (or `__name:=`), or a topic/service remap |
//! | `--log-level LEVEL` / `--log-level LOGGER:=LEVEL` | default / per-logger level |
//! | `-e` / `--enclave ENCLAVE`, `--log-config-file FILE`, `--log-file-name NAME` | recorded |
//! | `--enable-` / `--disable-` `rosout-logs`, `stdout-logs`, `external-lib-logs` | recorded |
//!
//! Precedence follows `rcl`: among `__node`, `__ns` and topic remaps the **first**
//! matching rule wins (`-r __ns:=/a -r __ns:=/b` gives `/a`); among `-p` overrides and
//! log levels the **last** wins. An unknown argument inside `--ros-args` is an error (as
//! in rclcpp, which refuses unknown ROS arguments). Rules prefixed `node:` apply only to
//! the node of that name; they take effect in [`RosArgs::parse_for_node`] /
//! [`RosArgs::apply_node`], which know the node's default name.
//!
//! Pure: no file, environment or clock is read (except by
//! [`domain_id_from_process_env`], which says so).

use std::path::PathBuf;

use crate::params::ParamValue;

/// Why the arguments were refused. Every message names the offending argument.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum RosArgsError {
    #[error("ROS argument `{flag}` is the last argument but needs {expected} after it")]
    MissingValue { flag: String, expected: &'static str },
    #[error("ROS argument `{flag} {rule}`: expected {expected} (no `:=` in `{rule}`)")]
    MissingSeparator {
        flag: String,
        rule: String,
        expected: &'static str,
    },
    #[error("ROS argument `{flag} {rule}`: empty {what}")]
    EmptyName {
        flag: String,
        rule: String,
        what: &'static str,
    },
    #[error("ROS argument `{flag} {rule}`: invalid parameter name `{name}`: {reason}")]
    InvalidParamName {
        flag: String,
        rule: String,
        name: String,
        reason: String,
    },
    #[error("ROS argument `{flag} {rule}`: invalid value: {reason}")]
    InvalidParamValue { flag: String, rule: String, reason: String },
    #[error("ROS argument `{flag} {rule}`: invalid namespace `{namespace}`: {reason}")]
    InvalidNamespace {
        flag: String,
        rule: String,
        namespace: String,
        reason: String,
    },
    #[error("ROS argument `{flag} {rule}`: invalid node name `{name}`: {reason}")]
    InvalidNodeName {
        flag: String,
        rule: String,
        name: String,
        reason: String,
    },
    #[error("ROS argument `{flag} {rule}`: invalid remap rule: {reason}")]
    InvalidRemap { flag: String, rule: String, reason: String },
    #[error("ROS argument `{flag} {value}`: {reason}")]
    InvalidLogLevel {
        flag: String,
        value: String,
        reason: String,
    },
    #[error(
        "unknown ROS argument `{arg}` inside --ros-args (end the ROS arguments with `--` \
         to pass it to the program)"
    )]
    UnknownRosArg { arg: String },
    #[error("invalid topic or service name `{name}`: {reason}")]
    InvalidName { name: String, reason: String },
    #[error("ROS_DOMAIN_ID=`{value}` is invalid: {reason}")]
    InvalidDomainId { value: String, reason: String },
}

// ---------------------------------------------------------------------------------------
// Names
// ---------------------------------------------------------------------------------------

/// A node name must match `[A-Za-z_][A-Za-z0-9_]*` (at most 255 characters).
pub fn validate_node_name(name: &str) -> Result<(), String> {
    if name.is_empty() {
        return Err("node name is empty".into());
    }
    if name.len() > 255 {
        return Err("node name is longer than 255 characters".into());
    }
    if let Some(c) = name.chars().find(|c| !(c.is_ascii_alphanumeric() || *c == '_')) {
        return Err(format!("character `{c}` is not allowed (only A-Z, a-z, 0-9 and _)"));
    }
    if name.starts_with(|c: char| c.is_ascii_digit()) {
        return Err("node name must not start with a digit".into());
    }
    Ok(())
}

/// Normalise a namespace to its absolute form: `arm` → `/arm`, `/arm/` → `/arm`,
/// `` / `/` → `/`. Refuses characters outside `[A-Za-z0-9_/]`, `//`, and tokens that
/// start with a digit.
pub fn normalize_namespace(ns: &str) -> Result<String, String> {
    if let Some(c) = ns
        .chars()
        .find(|c| !(c.is_ascii_alphanumeric() || *c == '_' || *c == '/'))
    {
        return Err(format!("character `{c}` is not allowed (only A-Z, a-z, 0-9, _ and /)"));
    }
    if ns.contains("//") {
        return Err("repeated `/`".into());
    }
    let trimmed = ns.trim_start_matches('/').trim_end_matches('/');
    if trimmed.is_empty() {
        return Ok("/".into());
    }
    if trimmed.split('/').any(|t| t.starts_with(|c: char| c.is_ascii_digit())) {
        return Err("a namespace token must not start with a digit".into());
    }
    let out = format!("/{trimmed}");
    if out.len() > 245 {
        return Err("namespace is longer than 245 characters".into());
    }
    Ok(out)
}

fn fully_qualified(node_name: &str, namespace: &str) -> String {
    if namespace == "/" || namespace.is_empty() {
        format!("/{node_name}")
    } else {
        format!("{}/{node_name}", namespace.trim_end_matches('/'))
    }
}

/// Expand `{node}`, `{ns}` / `{namespace}`, `~` and relative names to a fully qualified
/// name, as `rcl_expand_topic_name` does: `joint_states` in `/arm` → `/arm/joint_states`,
/// `~/x` for node `c` in `/arm` → `/arm/c/x`, `/abs` unchanged. Not validated.
fn expand_unchecked(name: &str, node_name: &str, namespace: &str) -> Result<String, String> {
    let ns = if namespace.starts_with('/') {
        namespace.to_string()
    } else {
        format!("/{namespace}")
    };
    let mut s = String::with_capacity(name.len() + ns.len() + node_name.len());
    let mut rest = name;
    while let Some(open) = rest.find('{') {
        s.push_str(&rest[..open]);
        let close = rest[open..].find('}').ok_or_else(|| "unmatched `{`".to_string())?;
        match &rest[open + 1..open + close] {
            "node" => s.push_str(node_name),
            "ns" | "namespace" => s.push_str(&ns),
            other => return Err(format!("unknown substitution {{{other}}}")),
        }
        rest = &rest[open + close + 1..];
    }
    s.push_str(rest);
    if s.is_empty() {
        return Err("name is empty".into());
    }
    if s.starts_with('/') {
        return Ok(s);
    }
    if s == "~" {
        return Ok(fully_qualified(node_name, &ns));
    }
    if let Some(tail) = s.strip_prefix("~/") {
        return Ok(format!("{}/{tail}", fully_qualified(node_name, &ns)));
    }
    if s.starts_with('~') {
        return Err("`~` must be followed by `/`".into());
    }
    if ns == "/" {
        Ok(format!("/{s}"))
    } else {
        Ok(format!("{}/{s}", ns.trim_end_matches('/')))
    }
}

fn validate_fully_qualified(name: &str) -> Result<(), String> {
    if !name.starts_with('/') || name.len() < 2 {
        return Err("not a fully qualified name".into());
    }
    if let Some(c) = name
        .chars()
        .find(|c| !(c.is_ascii_alphanumeric() || *c == '_' || *c == '/'))
    {
        return Err(format!("character `{c}` is not allowed"));
    }
    if name.contains("//") {
        return Err("repeated `/`".into());
    }
    if name.ends_with('/') {
        return Err("must not end with `/`".into());
    }
    if name[1..]
        .split('/')
        .any(|t| t.starts_with(|c: char| c.is_ascii_digit()))
    {
        return Err("a name token must not start with a digit".into());
    }
    Ok(())
}

/// Expand and validate a topic or service name (see `resolve_topic` for the rules).
pub fn expand_topic_name(name: &str, node_name: &str, namespace: &str) -> Result<String, String> {
    let full = expand_unchecked(name, node_name, namespace)?;
    validate_fully_qualified(&full)?;
    Ok(full)
}

/// Check the text of a topic/service name in a remap rule (before expansion).
fn check_name_text(name: &str) -> Result<(), String> {
    if name.is_empty() {
        return Err("empty name".into());
    }
    if name.contains('*') {
        return Err("wildcards (`*`, `**`) are not supported in remap rules".into());
    }
    if let Some(c) = name
        .chars()
        .find(|c| !(c.is_ascii_alphanumeric() || "_/~{}".contains(*c)))
    {
        return Err(format!("character `{c}` is not allowed in `{name}`"));
    }
    if name.contains("//") {
        return Err(format!("repeated `/` in `{name}`"));
    }
    if name.len() > 1 && name.ends_with('/') {
        return Err(format!("`{name}` ends with `/`"));
    }
    if name.find('~').is_some_and(|i| i > 0) || (name.starts_with('~') && name != "~" && !name.starts_with("~/")) {
        return Err(format!("`~` is only allowed as `~` or a leading `~/` in `{name}`"));
    }
    Ok(())
}

// ---------------------------------------------------------------------------------------
// Rules
// ---------------------------------------------------------------------------------------

/// What a remap rule applies to (`rostopic://` / `rosservice://` prefixes).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum RemapKind {
    Both,
    Topic,
    Service,
}

/// A rule prefixed with a node name (`node:…`), not applied to this node (yet).
#[derive(Debug, Clone, PartialEq)]
pub enum TargetedRule {
    NodeName {
        target: String,
        name: String,
    },
    Namespace {
        target: String,
        namespace: String,
    },
    Remap {
        target: String,
        from: String,
        to: String,
    },
    Param {
        target: String,
        name: String,
        value: ParamValue,
    },
}

impl TargetedRule {
    pub fn target(&self) -> &str {
        match self {
            TargetedRule::NodeName { target, .. }
            | TargetedRule::Namespace { target, .. }
            | TargetedRule::Remap { target, .. }
            | TargetedRule::Param { target, .. } => target,
        }
    }
}

#[derive(Debug, Clone, PartialEq)]
enum Rule {
    NodeName {
        target: Option<String>,
        name: String,
    },
    Namespace {
        target: Option<String>,
        namespace: String,
    },
    Remap {
        target: Option<String>,
        from: String,
        to: String,
    },
    Param {
        target: Option<String>,
        name: String,
        value: ParamValue,
    },
}

/// The parsed command line.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct RosArgs {
    /// `argv[0]`, when parsed with [`RosArgs::parse`].
    pub program: Option<String>,
    /// Arguments outside `--ros-args … --`, in order, without the program name.
    pub user_args: Vec<String>,
    /// True if a `--ros-args` section was present.
    pub has_ros_args: bool,
    /// From `-r __node:=NAME` (first matching rule).
    pub node_name: Option<String>,
    /// From `-r __ns:=NS` (first matching rule), normalised to absolute form.
    pub namespace: Option<String>,
    /// `-p` overrides in argument order (later ones win; see [`RosArgs::param`]).
    pub params: Vec<(String, ParamValue)>,
    /// `--params-file` paths in argument order.
    pub params_files: Vec<PathBuf>,
    /// Topic/service remaps `(from, to)` in order (first match wins). `from` keeps a
    /// `rostopic://` / `rosservice://` prefix if one was given.
    pub remaps: Vec<(String, String)>,
    /// `--log-level LEVEL`, lower case (`debug`, `info`, `warn`, `error`, `fatal`,
    /// `unset`); the last one wins.
    pub log_level: Option<String>,
    /// `--log-level LOGGER:=LEVEL`, in order (the last per logger wins).
    pub logger_levels: Vec<(String, String)>,
    /// `-e` / `--enclave`.
    pub enclave: Option<String>,
    /// `--log-config-file`.
    pub log_config_file: Option<PathBuf>,
    /// `--log-file-name`.
    pub log_file_name: Option<String>,
    /// `Some(false)` after `--disable-rosout-logs`, `Some(true)` after `--enable-…`.
    pub rosout_logs: Option<bool>,
    /// `--enable-/--disable-stdout-logs`.
    pub stdout_logs: Option<bool>,
    /// `--enable-/--disable-external-lib-logs`.
    pub external_lib_logs: Option<bool>,
    /// Node-prefixed rules not applied: all of them after [`RosArgs::parse`], those for
    /// other nodes after [`RosArgs::apply_node`].
    pub targeted: Vec<TargetedRule>,
    /// The node's own default name, once given to [`RosArgs::apply_node`].
    pub default_node_name: Option<String>,
    rules: Vec<Rule>,
}

const PARAM_FLAGS: &[&str] = &["-p", "--param"];
const REMAP_FLAGS: &[&str] = &["-r", "--remap"];
const ENCLAVE_FLAGS: &[&str] = &["-e", "--enclave"];
const LOG_LEVELS: &[&str] = &["unset", "debug", "info", "warn", "error", "fatal"];

/// Split an optional `node:` prefix off a rule's left-hand side.
fn split_node_prefix(lhs: &str) -> (Option<&str>, &str) {
    if lhs.starts_with("rostopic://") || lhs.starts_with("rosservice://") {
        return (None, lhs);
    }
    match lhs.split_once(':') {
        Some((node, rest)) => (Some(node), rest),
        None => (None, lhs),
    }
}

fn validate_param_name(name: &str) -> Result<(), String> {
    if let Some(c) = name
        .chars()
        .find(|c| !(c.is_ascii_alphanumeric() || *c == '_' || *c == '.' || *c == '/'))
    {
        return Err(format!("character `{c}` is not allowed"));
    }
    if name.split('.').any(str::is_empty) {
        return Err("empty component between `.`".into());
    }
    Ok(())
}

impl RosArgs {
    /// Parse a full `argv` (`argv[0]` is the program, as from `std::env::args()`).
    pub fn parse<I, S>(argv: I) -> Result<Self, RosArgsError>
    where
        I: IntoIterator<Item = S>,
        S: Into<String>,
    {
        let mut it = argv.into_iter().map(Into::into);
        let program = it.next();
        let mut out = Self::parse_args(it)?;
        out.program = program;
        Ok(out)
    }

    /// Parse arguments without a program name.
    pub fn parse_args<I, S>(args: I) -> Result<Self, RosArgsError>
    where
        I: IntoIterator<Item = S>,
        S: Into<String>,
    {
        let args: Vec<String> = args.into_iter().map(Into::into).collect();
        let mut out = RosArgs::default();
        let mut in_ros = false;
        let mut i = 0;
        while i < args.len() {
            let arg = args[i].as_str();
            if !in_ros {
                if arg == "--ros-args" {
                    in_ros = true;
                    out.has_ros_args = true;
                } else {
                    out.user_args.push(arg.to_string());
                }
                i += 1;
                continue;
            }
            match arg {
                "--ros-args" => {}
                "--" => in_ros = false,
                a if PARAM_FLAGS.contains(&a) => {
                    let rule = Self::value_of(&args, i, "a parameter rule NAME:=VALUE")?;
                    out.rules.push(Self::parse_param_rule(a, rule)?);
                    i += 1;
                }
                a if REMAP_FLAGS.contains(&a) => {
                    let rule = Self::value_of(&args, i, "a remap rule FROM:=TO")?;
                    out.rules.push(Self::parse_remap_rule(a, rule)?);
                    i += 1;
                }
                "--params-file" => {
                    let file = Self::value_of(&args, i, "a parameters file path")?;
                    if file.is_empty() {
                        return Err(RosArgsError::EmptyName {
                            flag: arg.into(),
                            rule: file.into(),
                            what: "file path",
                        });
                    }
                    out.params_files.push(PathBuf::from(file));
                    i += 1;
                }
                "--log-level" => {
                    let value = Self::value_of(&args, i, "a log level or LOGGER:=LEVEL")?;
                    out.parse_log_level(arg, value)?;
                    i += 1;
                }
                a if ENCLAVE_FLAGS.contains(&a) => {
                    let value = Self::value_of(&args, i, "an enclave name")?;
                    out.enclave = Some(value.to_string());
                    i += 1;
                }
                "--log-config-file" => {
                    let value = Self::value_of(&args, i, "a logging configuration file")?;
                    out.log_config_file = Some(PathBuf::from(value));
                    i += 1;
                }
                "--log-file-name" => {
                    let value = Self::value_of(&args, i, "a log file name")?;
                    out.log_file_name = Some(value.to_string());
                    i += 1;
                }
                "--enable-rosout-logs" => out.rosout_logs = Some(true),
                "--disable-rosout-logs" => out.rosout_logs = Some(false),
                "--enable-stdout-logs" => out.stdout_logs = Some(true),
                "--disable-stdout-logs" => out.stdout_logs = Some(false),
                "--enable-external-lib-logs" => out.external_lib_logs = Some(true),
                "--disable-external-lib-logs" => out.external_lib_logs = Some(false),
                other => return Err(RosArgsError::UnknownRosArg { arg: other.to_string() }),
            }
            i += 1;
        }
        out.recompute(None)?;
        Ok(out)
    }

    /// Parse a full `argv` for a node whose name in code is `default_node_name`, applying
    /// the rules prefixed with this node's name.
    pub fn parse_for_node<I, S>(argv: I, default_node_name: &str) -> Result<Self, RosArgsError>
    where
        I: IntoIterator<Item = S>,
        S: Into<String>,
    {
        let mut out = Self::parse(argv)?;
        out.apply_node(default_node_name)?;
        Ok(out)
    }

    /// Apply the node-prefixed rules for a node whose name in code is `default_node_name`:
    /// `x:__node:=y` applies if `x` is that name; `x:__ns:=…`, `x:from:=to` and
    /// `-p x:name:=v` apply if `x` is the node's final name (after `__node`). Calling it
    /// again with another name recomputes everything from the original arguments.
    pub fn apply_node(&mut self, default_node_name: &str) -> Result<(), RosArgsError> {
        validate_node_name(default_node_name).map_err(|reason| RosArgsError::InvalidNodeName {
            flag: "(default node name)".into(),
            rule: default_node_name.into(),
            name: default_node_name.into(),
            reason,
        })?;
        self.recompute(Some(default_node_name))?;
        self.default_node_name = Some(default_node_name.to_string());
        Ok(())
    }

    fn recompute(&mut self, default_node_name: Option<&str>) -> Result<(), RosArgsError> {
        // Node name: the first rule that is untargeted or targets the code's name.
        self.node_name = self.rules.iter().find_map(|r| match r {
            Rule::NodeName { target, name } if target.is_none() || target.as_deref() == default_node_name => {
                Some(name.clone())
            }
            _ => None,
        });
        let final_name: Option<String> = self.node_name.clone().or(default_node_name.map(str::to_string));
        let applies = |target: &Option<String>| match target {
            None => true,
            Some(t) => default_node_name.is_some() && final_name.as_deref() == Some(t.as_str()),
        };
        self.namespace = self.rules.iter().find_map(|r| match r {
            Rule::Namespace { target, namespace } if applies(target) => Some(namespace.clone()),
            _ => None,
        });
        self.remaps.clear();
        self.params.clear();
        self.targeted.clear();
        for r in &self.rules {
            match r {
                Rule::Remap { target, from, to } if applies(target) => self.remaps.push((from.clone(), to.clone())),
                Rule::Param { target, name, value } if applies(target) => {
                    self.params.push((name.clone(), value.clone()))
                }
                Rule::NodeName { target: Some(t), name } if default_node_name != Some(t.as_str()) => {
                    self.targeted.push(TargetedRule::NodeName {
                        target: t.clone(),
                        name: name.clone(),
                    })
                }
                Rule::Namespace {
                    target: Some(t),
                    namespace,
                } if !applies(&Some(t.clone())) => self.targeted.push(TargetedRule::Namespace {
                    target: t.clone(),
                    namespace: namespace.clone(),
                }),
                Rule::Remap {
                    target: Some(t),
                    from,
                    to,
                } => self.targeted.push(TargetedRule::Remap {
                    target: t.clone(),
                    from: from.clone(),
                    to: to.clone(),
                }),
                Rule::Param {
                    target: Some(t),
                    name,
                    value,
                } => self.targeted.push(TargetedRule::Param {
                    target: t.clone(),
                    name: name.clone(),
                    value: value.clone(),
                }),
                _ => {}
            }
        }
        Ok(())
    }

    fn value_of<'a>(args: &'a [String], i: usize, expected: &'static str) -> Result<&'a str, RosArgsError> {
        args.get(i + 1)
            .map(String::as_str)
            .ok_or_else(|| RosArgsError::MissingValue {
                flag: args[i].clone(),
                expected,
            })
    }

    fn parse_param_rule(flag: &str, rule: &str) -> Result<Rule, RosArgsError> {
        let (lhs, value) = rule.split_once(":=").ok_or_else(|| RosArgsError::MissingSeparator {
            flag: flag.into(),
            rule: rule.into(),
            expected: "NAME:=VALUE",
        })?;
        let (target, name) = split_node_prefix(lhs);
        let target = Self::checked_target(flag, rule, target)?;
        if name.is_empty() {
            return Err(RosArgsError::EmptyName {
                flag: flag.into(),
                rule: rule.into(),
                what: "parameter name",
            });
        }
        validate_param_name(name).map_err(|reason| RosArgsError::InvalidParamName {
            flag: flag.into(),
            rule: rule.into(),
            name: name.into(),
            reason,
        })?;
        let value = ParamValue::parse(value).map_err(|reason| RosArgsError::InvalidParamValue {
            flag: flag.into(),
            rule: rule.into(),
            reason,
        })?;
        Ok(Rule::Param {
            target,
            name: name.to_string(),
            value,
        })
    }

    /// The rule after `-r` / `--remap` (`flag`): `[node:]FROM:=TO`, where FROM is
    /// `__node` / `__name`, `__ns` or a topic/service name.
    fn parse_remap_rule(flag: &str, rule: &str) -> Result<Rule, RosArgsError> {
        let (lhs, rhs) = rule.split_once(":=").ok_or_else(|| RosArgsError::MissingSeparator {
            flag: flag.into(),
            rule: rule.into(),
            expected: "FROM:=TO",
        })?;
        let (target, from) = split_node_prefix(lhs);
        let target = Self::checked_target(flag, rule, target)?;
        match from {
            "__node" | "__name" => Self::node_name_rule(flag, rule, target, rhs),
            "__ns" => Self::namespace_rule(flag, rule, target, rhs),
            _ => Self::name_remap_rule(flag, rule, target, from, rhs),
        }
    }

    /// The `node:` prefix of a `-p` or `-r` rule, owned, once it is checked to be a valid
    /// node name (`None`: the rule applies to every node).
    fn checked_target(flag: &str, rule: &str, target: Option<&str>) -> Result<Option<String>, RosArgsError> {
        if let Some(t) = target {
            if t.is_empty() {
                return Err(RosArgsError::EmptyName {
                    flag: flag.into(),
                    rule: rule.into(),
                    what: "node name before `:`",
                });
            }
            validate_node_name(t).map_err(|reason| RosArgsError::InvalidNodeName {
                flag: flag.into(),
                rule: rule.into(),
                name: t.into(),
                reason,
            })?;
        }
        Ok(target.map(str::to_string))
    }

    /// `-r [node:]__node:=NAME` (or `__name`): rename the node to `rhs`.
    fn node_name_rule(flag: &str, rule: &str, target: Option<String>, rhs: &str) -> Result<Rule, RosArgsError> {
        validate_node_name(rhs).map_err(|reason| RosArgsError::InvalidNodeName {
            flag: flag.into(),
            rule: rule.into(),
            name: rhs.into(),
            reason,
        })?;
        Ok(Rule::NodeName {
            target,
            name: rhs.to_string(),
        })
    }

    /// `-r [node:]__ns:=NS`: move the node to namespace `rhs` (normalised to absolute form).
    fn namespace_rule(flag: &str, rule: &str, target: Option<String>, rhs: &str) -> Result<Rule, RosArgsError> {
        if rhs.is_empty() {
            return Err(RosArgsError::InvalidNamespace {
                flag: flag.into(),
                rule: rule.into(),
                namespace: rhs.into(),
                reason: "namespace is empty (use `/` for the root)".into(),
            });
        }
        let namespace = normalize_namespace(rhs).map_err(|reason| RosArgsError::InvalidNamespace {
            flag: flag.into(),
            rule: rule.into(),
            namespace: rhs.into(),
            reason,
        })?;
        Ok(Rule::Namespace { target, namespace })
    }

    /// `-r [node:]FROM:=TO`: remap the topic/service name `from` (which may carry a
    /// `rostopic://` / `rosservice://` prefix, kept in the rule) to `rhs`.
    fn name_remap_rule(
        flag: &str,
        rule: &str,
        target: Option<String>,
        from: &str,
        rhs: &str,
    ) -> Result<Rule, RosArgsError> {
        if from.is_empty() {
            return Err(RosArgsError::EmptyName {
                flag: flag.into(),
                rule: rule.into(),
                what: "name to remap (before `:=`)",
            });
        }
        if rhs.is_empty() {
            return Err(RosArgsError::EmptyName {
                flag: flag.into(),
                rule: rule.into(),
                what: "replacement name (after `:=`)",
            });
        }
        let bare_from = from
            .strip_prefix("rostopic://")
            .or_else(|| from.strip_prefix("rosservice://"))
            .unwrap_or(from);
        if bare_from.starts_with("__") {
            return Err(RosArgsError::InvalidRemap {
                flag: flag.into(),
                rule: rule.into(),
                reason: format!("unknown special name `{bare_from}` (only __node, __name, __ns)"),
            });
        }
        for n in [bare_from, rhs] {
            check_name_text(n).map_err(|reason| RosArgsError::InvalidRemap {
                flag: flag.into(),
                rule: rule.into(),
                reason,
            })?;
        }
        Ok(Rule::Remap {
            target,
            from: from.to_string(),
            to: rhs.to_string(),
        })
    }

    fn parse_log_level(&mut self, flag: &str, value: &str) -> Result<(), RosArgsError> {
        let level_of = |s: &str| -> Result<String, RosArgsError> {
            let lower = s.to_ascii_lowercase();
            let lower = if lower == "warning" { "warn".to_string() } else { lower };
            if LOG_LEVELS.contains(&lower.as_str()) {
                Ok(lower)
            } else {
                Err(RosArgsError::InvalidLogLevel {
                    flag: flag.into(),
                    value: value.into(),
                    reason: format!("`{s}` is not a log level (debug, info, warn, error, fatal, unset)"),
                })
            }
        };
        match value.split_once(":=") {
            Some((logger, level)) => {
                if logger.is_empty() {
                    return Err(RosArgsError::EmptyName {
                        flag: flag.into(),
                        rule: value.into(),
                        what: "logger name",
                    });
                }
                let level = level_of(level)?;
                self.logger_levels.push((logger.to_string(), level));
            }
            None => self.log_level = Some(level_of(value)?),
        }
        Ok(())
    }

    /// The node name: `__node` if given, else `default`.
    pub fn node_name_or<'a>(&'a self, default: &'a str) -> &'a str {
        self.node_name.as_deref().unwrap_or(default)
    }

    /// The namespace: `__ns` if given, else `/`.
    pub fn namespace_or_root(&self) -> &str {
        self.namespace.as_deref().unwrap_or("/")
    }

    /// `/ns/name` for a node whose name in code is `default_node_name`.
    pub fn fully_qualified_node_name(&self, default_node_name: &str) -> String {
        fully_qualified(self.node_name_or(default_node_name), self.namespace_or_root())
    }

    /// The `-p` value of `name` (the last one given), if any.
    pub fn param(&self, name: &str) -> Option<&ParamValue> {
        self.params.iter().rev().find(|(n, _)| n == name).map(|(_, v)| v)
    }

    /// The effective per-logger levels (the last per logger), in first-seen order.
    pub fn effective_logger_levels(&self) -> Vec<(String, String)> {
        let mut out: Vec<(String, String)> = Vec::new();
        for (logger, level) in &self.logger_levels {
            match out.iter_mut().find(|(l, _)| l == logger) {
                Some(e) => e.1 = level.clone(),
                None => out.push((logger.clone(), level.clone())),
            }
        }
        out
    }

    fn node_for_tilde(&self) -> &str {
        self.node_name
            .as_deref()
            .or(self.default_node_name.as_deref())
            .unwrap_or("")
    }

    /// Resolve a topic name to its fully qualified, remapped form: relative names go under
    /// `namespace` (`joint_states` in `/arm` → `/arm/joint_states`), `~/x` under the node
    /// (`/arm/rpp_controller/x`), absolute names stay; then the first matching remap (its
    /// `from` expanded the same way) replaces it. `~` uses the `__node` name, else the
    /// name given to [`RosArgs::apply_node`]. Never fails: an invalid name comes back
    /// expanded as far as possible — use [`RosArgs::try_resolve_topic`] to validate.
    pub fn resolve_topic(&self, name: &str, namespace: &str) -> String {
        let node = self.node_for_tilde();
        match self.resolve(name, node, namespace, RemapKind::Topic) {
            Ok(s) => s,
            Err(_) => expand_unchecked(name, node, namespace).unwrap_or_else(|_| name.to_string()),
        }
    }

    /// [`RosArgs::resolve_topic`] with an explicit node name, validating the input and
    /// the result.
    pub fn try_resolve_topic(&self, name: &str, node_name: &str, namespace: &str) -> Result<String, RosArgsError> {
        self.resolve(name, node_name, namespace, RemapKind::Topic)
    }

    /// As [`RosArgs::try_resolve_topic`], for service names (`rosservice://` rules).
    pub fn try_resolve_service(&self, name: &str, node_name: &str, namespace: &str) -> Result<String, RosArgsError> {
        self.resolve(name, node_name, namespace, RemapKind::Service)
    }

    fn resolve(&self, name: &str, node_name: &str, namespace: &str, kind: RemapKind) -> Result<String, RosArgsError> {
        let invalid = |n: &str, reason: String| RosArgsError::InvalidName {
            name: n.to_string(),
            reason,
        };
        let full = expand_topic_name(name, node_name, namespace).map_err(|r| invalid(name, r))?;
        for (from, to) in &self.remaps {
            let (rule_kind, bare) = if let Some(b) = from.strip_prefix("rostopic://") {
                (RemapKind::Topic, b)
            } else if let Some(b) = from.strip_prefix("rosservice://") {
                (RemapKind::Service, b)
            } else {
                (RemapKind::Both, from.as_str())
            };
            if rule_kind != RemapKind::Both && rule_kind != kind {
                continue;
            }
            let Ok(matched) = expand_unchecked(bare, node_name, namespace) else {
                continue;
            };
            if matched == full {
                return expand_topic_name(to, node_name, namespace).map_err(|r| invalid(to, r));
            }
        }
        Ok(full)
    }
}

// ---------------------------------------------------------------------------------------
// ROS_DOMAIN_ID
// ---------------------------------------------------------------------------------------

/// The largest domain ID whose DDS ports (7400 + 250·id + …) stay below 65536.
pub const MAX_DOMAIN_ID: u16 = 232;

/// The DDS domain from the value of `ROS_DOMAIN_ID`: unset or empty (or only spaces) → 0;
/// otherwise a decimal integer in `0..=232` (IDs above 101 may collide with the
/// operating system's ephemeral ports on Linux; that is allowed, as ROS 2 allows it).
pub fn domain_id_from_env(value: Option<&str>) -> Result<u16, RosArgsError> {
    let Some(raw) = value else {
        return Ok(0);
    };
    let v = raw.trim();
    if v.is_empty() {
        return Ok(0);
    }
    let err = |reason: String| RosArgsError::InvalidDomainId {
        value: raw.to_string(),
        reason,
    };
    if !v.bytes().all(|c| c.is_ascii_digit()) {
        return Err(err(format!(
            "not a non-negative decimal integer (valid: 0..={MAX_DOMAIN_ID})"
        )));
    }
    match v.parse::<u64>() {
        Ok(n) if n <= MAX_DOMAIN_ID as u64 => Ok(n as u16),
        _ => Err(err(format!(
            "out of range: DDS port mapping allows 0..={MAX_DOMAIN_ID}"
        ))),
    }
}

/// [`domain_id_from_env`] on this process's `ROS_DOMAIN_ID` (reads the environment).
pub fn domain_id_from_process_env() -> Result<u16, RosArgsError> {
    match std::env::var("ROS_DOMAIN_ID") {
        Ok(v) => domain_id_from_env(Some(&v)),
        Err(std::env::VarError::NotPresent) => Ok(0),
        Err(std::env::VarError::NotUnicode(v)) => Err(RosArgsError::InvalidDomainId {
            value: v.to_string_lossy().into_owned(),
            reason: "not valid UTF-8".into(),
        }),
    }
}
