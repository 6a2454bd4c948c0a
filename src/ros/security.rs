//! SROS2's contract as rcl reads it (rcl/src/rcl/security.c, rmw_dds_common's security
//! files), for every node's participant ([`super::bus::make_context`]):
//!
//! * `ROS_SECURITY_ENABLE` — security is on only when it is exactly `true`;
//! * `ROS_SECURITY_STRATEGY` — `Enforce` (exactly): missing or invalid security files are an
//!   error and the node never runs unsecured; anything else is permissive: warn and run
//!   unsecured;
//! * `ROS_SECURITY_KEYSTORE` — the keystore; the enclave's directory is
//!   `<keystore>/enclaves/<enclave>` (the enclave is an absolute name, `/` by default);
//! * the enclave: `ROS_SECURITY_ENCLAVE_OVERRIDE` if set, else the `--enclave` / `-e` ROS
//!   argument, else `/`;
//! * the enclave's files: `identity_ca.cert.pem`, `cert.pem`, `key.pem`,
//!   `permissions_ca.cert.pem`, `governance.p7s`, `permissions.p7s` (`crl.pem` optional).
//!
//! Pure: the environment comes in as a lookup function and the file check as a predicate,
//! so every rule is tested without touching the process.

use std::path::{Path, PathBuf};

/// The files an enclave must hold (rmw_dds_common::get_security_files).
pub const ENCLAVE_FILES: [&str; 6] = [
    "identity_ca.cert.pem",
    "cert.pem",
    "key.pem",
    "permissions_ca.cert.pem",
    "governance.p7s",
    "permissions.p7s",
];

/// What the environment asks for.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum Plan {
    /// Security off (`ROS_SECURITY_ENABLE` is not `true`).
    Off,
    /// Permissive and the files are missing: run unsecured, with this warning.
    Unsecured { warning: String },
    /// Secure with the enclave's files in `dir` (`enforce`: the strategy is Enforce).
    Secured {
        enclave: String,
        dir: PathBuf,
        enforce: bool,
    },
}

/// Why a node must not start (exit 2).
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum SecurityError {
    #[error("SROS2 (ROS_SECURITY_ENABLE=true, ROS_SECURITY_STRATEGY=Enforce): {0}; refusing to run unsecured")]
    Enforced(String),
    #[error("SROS2: enclave `{0}` is not an absolute name (e.g. /rpp_controller)")]
    BadEnclave(String),
    /// The files are there but DDS Security refused them (a certificate, key or signed
    /// document that does not parse or verify): as with rcl, no strategy runs on.
    #[error("SROS2: enclave `{enclave}` at {dir}: DDS Security refused its files: {why}")]
    Invalid { enclave: String, dir: String, why: String },
}

/// The enclave in use: the override, else the ROS argument, else `/`.
pub fn enclave_name(env: &dyn Fn(&str) -> Option<String>, arg: Option<&str>) -> String {
    env("ROS_SECURITY_ENCLAVE_OVERRIDE")
        .filter(|s| !s.is_empty())
        .or_else(|| arg.map(str::to_string))
        .unwrap_or_else(|| "/".to_string())
}

/// The plan for this environment and `--enclave` argument; `is_file` checks a path.
pub fn plan(
    env: &dyn Fn(&str) -> Option<String>,
    arg: Option<&str>,
    is_file: &dyn Fn(&Path) -> bool,
) -> Result<Plan, SecurityError> {
    if env("ROS_SECURITY_ENABLE").as_deref() != Some("true") {
        return Ok(Plan::Off);
    }
    let enforce = env("ROS_SECURITY_STRATEGY").as_deref() == Some("Enforce");
    let enclave = enclave_name(env, arg);
    if !enclave.starts_with('/') {
        return Err(SecurityError::BadEnclave(enclave));
    }
    let problem = |why: String| -> Result<Plan, SecurityError> {
        if enforce {
            Err(SecurityError::Enforced(why))
        } else {
            Ok(Plan::Unsecured {
                warning: format!("SROS2 permissive: {why}; running WITHOUT security"),
            })
        }
    };
    let Some(keystore) = env("ROS_SECURITY_KEYSTORE").filter(|s| !s.is_empty()) else {
        return problem("ROS_SECURITY_KEYSTORE is not set".into());
    };
    let dir = Path::new(&keystore)
        .join("enclaves")
        .join(enclave.trim_start_matches('/'));
    let missing: Vec<&str> = ENCLAVE_FILES
        .iter()
        .copied()
        .filter(|f| !is_file(&dir.join(f)))
        .collect();
    if !missing.is_empty() {
        return problem(format!(
            "enclave `{enclave}`: {} missing in {} (make it with `ros2 security create_enclave {keystore} {enclave}`)",
            missing.join(", "),
            dir.display()
        ));
    }
    Ok(Plan::Secured { enclave, dir, enforce })
}

/// The exit status for a node's start-up error: 2 for SROS2's refusals (as for bad
/// arguments), 1 otherwise.
pub fn exit_code(e: &anyhow::Error) -> i32 {
    if e.downcast_ref::<SecurityError>().is_some() {
        2
    } else {
        1
    }
}

/// [`plan`] on the process environment and file system.
pub fn plan_for_process(arg: Option<&str>) -> Result<Plan, SecurityError> {
    plan(&|k| std::env::var(k).ok(), arg, &|p| p.is_file())
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::collections::HashMap;

    fn env(pairs: &[(&str, &str)]) -> impl Fn(&str) -> Option<String> {
        let m: HashMap<String, String> = pairs.iter().map(|(k, v)| (k.to_string(), v.to_string())).collect();
        move |k| m.get(k).cloned()
    }

    fn all_files(_: &Path) -> bool {
        true
    }

    fn no_files(_: &Path) -> bool {
        false
    }

    #[test]
    fn off_unless_exactly_true() {
        for v in ["", "1", "True", "yes"] {
            assert_eq!(
                plan(&env(&[("ROS_SECURITY_ENABLE", v)]), None, &no_files),
                Ok(Plan::Off)
            );
        }
        assert_eq!(plan(&env(&[]), Some("/x"), &no_files), Ok(Plan::Off));
    }

    #[test]
    fn enforce_refuses_what_is_missing_with_the_path_permissive_warns() {
        let e = env(&[
            ("ROS_SECURITY_ENABLE", "true"),
            ("ROS_SECURITY_STRATEGY", "Enforce"),
            ("ROS_SECURITY_KEYSTORE", "/ks"),
        ]);
        let err = plan(&e, Some("/rpp_controller"), &no_files).unwrap_err().to_string();
        assert!(
            err.contains("/ks/enclaves/rpp_controller")
                && err.contains("cert.pem")
                && err.contains("refusing to run unsecured"),
            "{err}"
        );
        // only key.pem missing: named alone
        let only_key = |p: &Path| !p.ends_with("key.pem");
        let err = plan(&e, Some("/rpp_controller"), &only_key).unwrap_err().to_string();
        assert!(err.contains("key.pem missing") && !err.contains("governance"), "{err}");
        // no keystore at all
        let e2 = env(&[("ROS_SECURITY_ENABLE", "true"), ("ROS_SECURITY_STRATEGY", "Enforce")]);
        assert!(plan(&e2, None, &all_files)
            .unwrap_err()
            .to_string()
            .contains("ROS_SECURITY_KEYSTORE is not set"));
        // permissive (any other strategy): a warning, unsecured
        let p = env(&[
            ("ROS_SECURITY_ENABLE", "true"),
            ("ROS_SECURITY_STRATEGY", "enforce"),
            ("ROS_SECURITY_KEYSTORE", "/ks"),
        ]);
        match plan(&p, Some("/a"), &no_files).unwrap() {
            Plan::Unsecured { warning } => {
                assert!(warning.contains("WITHOUT security") && warning.contains("/ks/enclaves/a"))
            }
            other => panic!("{other:?}"),
        }
    }

    #[test]
    fn a_secured_plan_yields_the_enclave_directory_whatever_the_strategy() {
        for (strategy, enforce) in [("Enforce", true), ("Permissive", false)] {
            let e = env(&[
                ("ROS_SECURITY_ENABLE", "true"),
                ("ROS_SECURITY_STRATEGY", strategy),
                ("ROS_SECURITY_KEYSTORE", "/ks"),
            ]);
            assert_eq!(
                plan(&e, Some("/rpp_sim"), &all_files),
                Ok(Plan::Secured {
                    enclave: "/rpp_sim".into(),
                    dir: PathBuf::from("/ks/enclaves/rpp_sim"),
                    enforce
                })
            );
        }
    }

    #[test]
    fn the_override_wins_over_the_argument_and_the_root_enclave_is_the_default() {
        let e = env(&[
            ("ROS_SECURITY_ENABLE", "true"),
            ("ROS_SECURITY_KEYSTORE", "/ks"),
            ("ROS_SECURITY_ENCLAVE_OVERRIDE", "/observer"),
        ]);
        assert_eq!(
            plan(&e, Some("/rpp_sim"), &all_files),
            Ok(Plan::Secured {
                enclave: "/observer".into(),
                dir: "/ks/enclaves/observer".into(),
                enforce: false
            })
        );
        let e = env(&[("ROS_SECURITY_ENABLE", "true"), ("ROS_SECURITY_KEYSTORE", "/ks")]);
        assert_eq!(
            plan(&e, None, &all_files),
            Ok(Plan::Secured {
                enclave: "/".into(),
                dir: "/ks/enclaves/".into(),
                enforce: false
            })
        );
        assert_eq!(
            plan(&e, Some("relative"), &all_files),
            Err(SecurityError::BadEnclave("relative".into()))
        );
    }
}
