//! Parameter services in both request mappings (`src/ros/param_services.rs`).
//!
//! A node with a few parameters runs in a thread and serves its parameter services with
//! `ParameterServices`; then
//! 1. a Python `cyclonedds` client (rmw_cyclonedds_cpp's Cyclone mapping, vendor 01.10)
//!    lists, gets, sets, describes,
//! 2. a `ros2-client` `Client` in Enhanced mapping (vendor RustDDS 01.12) does the same,
//! 3. malformed Cyclone-vendor `set_parameters` requests are dropped: no change, no reply.
//!
//! Every test has its own DDS domain (60–69) and stays on loopback: RustDDS via
//! `with_only_networks([127.0.0.1])`, Cyclone via `tests/py/cyclonedds_lo.xml`.
//! Needs `python3` with the `cyclonedds` package (`pip install cyclonedds`).

use std::io::{Read, Write};
use std::net::Ipv4Addr;
use std::process::{Child, Command, Stdio};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{mpsc, Arc, Mutex, OnceLock};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use crate::common::dds_shared;
use ros2_client::dds::rustdds::{DomainParticipant, DomainParticipantBuilder};
use ros2_client::parameters::raw;
use ros2_client::qos::{Durability, History, WhenFull};
use ros2_client::rcl_interfaces::*;
use ros2_client::service::Client;
use ros2_client::{
    Context, Message, Name, Node, NodeName, NodeOptions, ParameterValue, QosProfile, ServiceMapping, ServiceTypeName,
};
use rpp_control::ros::param_services::{
    list_parameters_result, mapping_for_vendor, node_validator, ParameterCheck, ParameterServices, RequestMapping,
    VENDOR_ECLIPSE_CYCLONE_DDS, VENDOR_EPROSIMA_FAST_DDS, VENDOR_RUSTDDS,
};
use serde_json::{json, Value};

const NS: &str = "/rpp_test";
const WAIT: Duration = Duration::from_secs(10);
const PYTHON_TIMEOUT: Duration = Duration::from_secs(90);

// ---------------------------------------------------------------------------------------
// Captured tracing output (one global subscriber for the whole test binary, which the other
// modules' tests share: their events are captured too, and the checks below pick this
// module's nodes by name)
// ---------------------------------------------------------------------------------------

fn log_buffer() -> &'static Mutex<Vec<u8>> {
    static BUF: OnceLock<Mutex<Vec<u8>>> = OnceLock::new();
    BUF.get_or_init(|| Mutex::new(Vec::new()))
}

struct Capture;

impl Write for Capture {
    fn write(&mut self, buf: &[u8]) -> std::io::Result<usize> {
        log_buffer().lock().unwrap().extend_from_slice(buf);
        Ok(buf.len())
    }
    fn flush(&mut self) -> std::io::Result<()> {
        Ok(())
    }
}

fn init_tracing() {
    static INIT: OnceLock<()> = OnceLock::new();
    INIT.get_or_init(|| {
        // PARAM_SERVICES_LOG=debug for the per-request log (printed at the end of a test).
        let level = match std::env::var("PARAM_SERVICES_LOG").as_deref() {
            Ok("debug") => tracing::Level::DEBUG,
            _ => tracing::Level::INFO,
        };
        let subscriber = tracing_subscriber::fmt()
            .with_max_level(level)
            .with_ansi(false)
            .with_writer(|| Capture)
            .finish();
        let _ = tracing::subscriber::set_global_default(subscriber);
    });
}

fn captured_log() -> String {
    String::from_utf8_lossy(&log_buffer().lock().unwrap()).into_owned()
}

// ---------------------------------------------------------------------------------------
// The node under test
// ---------------------------------------------------------------------------------------

fn participant(domain: u16) -> DomainParticipant {
    DomainParticipantBuilder::new(domain)
        .with_only_networks([Ipv4Addr::LOCALHOST])
        .build()
        .expect("loopback DomainParticipant")
}

enum Cmd {
    Get(String, mpsc::Sender<Option<ParameterValue>>),
    Stats(mpsc::Sender<(u64, u64)>),
}

/// A node with parameters `kp` (double, refused when negative), `frame_id` (string),
/// `limits.max_position` (double array) and `limits.soft.margin` (double), serving its
/// parameter services from a thread. Stopped and joined on drop.
struct TestNode {
    fqn: String,
    cmd: mpsc::Sender<Cmd>,
    stop: Arc<AtomicBool>,
    thread: Option<JoinHandle<()>>,
    /// Every (name, value) the node's parameter_set_action saw.
    set_log: Arc<Mutex<Vec<(String, ParameterValue)>>>,
}

impl TestNode {
    fn start(domain: u16, name: &str) -> TestNode {
        init_tracing();
        let (cmd, cmd_rx) = mpsc::channel::<Cmd>();
        let (ready_tx, ready_rx) = mpsc::channel::<()>();
        let stop = Arc::new(AtomicBool::new(false));
        let set_log = Arc::new(Mutex::new(Vec::new()));
        let (stop2, log2, name2) = (Arc::clone(&stop), Arc::clone(&set_log), name.to_string());
        let thread = std::thread::spawn(move || {
            node_thread(domain, &name2, cmd_rx, ready_tx, stop2, log2);
        });
        ready_rx.recv_timeout(WAIT).expect("the test node did not start");
        TestNode {
            fqn: format!("{NS}/{name}"),
            cmd,
            stop,
            thread: Some(thread),
            set_log,
        }
    }

    fn get(&self, name: &str) -> Option<ParameterValue> {
        let (tx, rx) = mpsc::channel();
        self.cmd.send(Cmd::Get(name.into(), tx)).expect("node thread gone");
        rx.recv_timeout(WAIT).expect("node thread did not answer")
    }

    /// (answered, dropped)
    fn stats(&self) -> (u64, u64) {
        let (tx, rx) = mpsc::channel();
        self.cmd.send(Cmd::Stats(tx)).expect("node thread gone");
        rx.recv_timeout(WAIT).expect("node thread did not answer")
    }

    fn set_actions(&self) -> Vec<(String, ParameterValue)> {
        self.set_log.lock().unwrap().clone()
    }
}

impl Drop for TestNode {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::SeqCst);
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
        if std::env::var_os("PARAM_SERVICES_LOG").is_some() {
            let log = captured_log();
            let mine: Vec<&str> = log.lines().filter(|l| l.contains(&self.fqn)).collect();
            eprintln!("--- log of {} ---\n{}", self.fqn, mine.join("\n"));
        }
    }
}

fn kp_check() -> ParameterCheck {
    Arc::new(|name: &str, value: &ParameterValue| match (name, value) {
        ("kp", ParameterValue::Double(v)) if *v < 0.0 => Err("kp must be >= 0".to_string()),
        ("kp", ParameterValue::Double(_)) => Ok(()),
        ("kp", _) => Err("kp must be a double".to_string()),
        _ => Ok(()),
    })
}

fn node_thread(
    domain: u16,
    name: &str,
    cmd_rx: mpsc::Receiver<Cmd>,
    ready: mpsc::Sender<()>,
    stop: Arc<AtomicBool>,
    set_log: Arc<Mutex<Vec<(String, ParameterValue)>>>,
) {
    let ctx = Context::from_domain_participant(participant(domain)).expect("context");
    let check = kp_check();
    let options = NodeOptions::new()
        .enable_rosout(false)
        .start_parameter_services(false)
        .declare_parameter("kp", ParameterValue::Double(2.0))
        .declare_parameter("frame_id", ParameterValue::String("base_link".into()))
        .declare_parameter("limits.max_position", ParameterValue::DoubleArray(vec![1.0, 0.5, 0.25]))
        .declare_parameter("limits.soft.margin", ParameterValue::Double(0.1))
        .parameter_validator(node_validator(&check))
        .parameter_set_action(Box::new(move |n, v| {
            set_log.lock().unwrap().push((n.to_string(), v.clone()));
            Ok(())
        }));
    let mut node = ctx
        .new_node(NodeName::new(NS, name).expect("node name"), options)
        .expect("node");
    let services = ParameterServices::new(&mut node)
        .expect("parameter services")
        .with_validator(check);
    let spinner = node.spinner().expect("spinner");
    let rt = tokio::runtime::Builder::new_current_thread()
        .enable_time()
        .build()
        .expect("tokio runtime");
    let _ = ready.send(());
    rt.block_on(async {
        let spin = spinner.spin();
        tokio::pin!(spin);
        let mut tick = tokio::time::interval(Duration::from_millis(10));
        loop {
            tokio::select! {
                _ = &mut spin => break,
                _ = tick.tick() => {
                    services.poll(&node);
                    while let Ok(cmd) = cmd_rx.try_recv() {
                        match cmd {
                            Cmd::Get(name, tx) => { let _ = tx.send(node.get_parameter(&name)); }
                            Cmd::Stats(tx) => {
                                let _ = tx.send((services.answered(), services.dropped()));
                            }
                        }
                    }
                    if stop.load(Ordering::SeqCst) {
                        break;
                    }
                }
            }
        }
    });
}

// ---------------------------------------------------------------------------------------
// The Python cyclonedds client
// ---------------------------------------------------------------------------------------

/// Kills the child process if the test ends before it exits.
struct ChildGuard(Option<Child>);

impl Drop for ChildGuard {
    fn drop(&mut self) {
        if let Some(child) = self.0.as_mut() {
            let _ = child.kill();
            let _ = child.wait();
        }
    }
}

/// Run `tests/py/param_client.py --node <fqn> <scenario>` on `domain`, return its
/// `RESULT` JSON.
fn run_python(domain: u16, fqn: &str, scenario: &str) -> Value {
    let root = env!("CARGO_MANIFEST_DIR");
    let child = Command::new("python3")
        .arg(format!("{root}/tests/py/param_client.py"))
        .args(["--node", fqn, scenario])
        .env("ROS_DOMAIN_ID", domain.to_string())
        .env("CYCLONEDDS_URI", format!("file://{root}/tests/py/cyclonedds_lo.xml"))
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("cannot run python3 (needed, with `pip install cyclonedds`)");
    let mut guard = ChildGuard(Some(child));
    let child = guard.0.as_mut().unwrap();
    let mut out = child.stdout.take().unwrap();
    let mut err = child.stderr.take().unwrap();
    let out_thread = std::thread::spawn(move || {
        let mut s = String::new();
        let _ = out.read_to_string(&mut s);
        s
    });
    let err_thread = std::thread::spawn(move || {
        let mut s = String::new();
        let _ = err.read_to_string(&mut s);
        s
    });
    let deadline = Instant::now() + PYTHON_TIMEOUT;
    let status = loop {
        if let Some(status) = child.try_wait().expect("waiting for python3") {
            break status;
        }
        if Instant::now() > deadline {
            drop(guard); // kills it
            panic!("param_client.py {scenario} did not finish within {PYTHON_TIMEOUT:?}");
        }
        std::thread::sleep(Duration::from_millis(50));
    };
    guard.0 = None;
    let stdout = out_thread.join().unwrap_or_default();
    let stderr = err_thread.join().unwrap_or_default();
    assert_ne!(
        status.code(),
        Some(3),
        "python3 lacks the cyclonedds package (pip install cyclonedds): {stderr}"
    );
    let line = stdout
        .lines()
        .find_map(|l| l.strip_prefix("RESULT "))
        .unwrap_or_else(|| panic!("no RESULT from param_client.py ({status}):\n{stdout}\n{stderr}"));
    let value: Value = serde_json::from_str(line).expect("RESULT is JSON");
    assert!(
        status.success() && value.get("error").is_none(),
        "param_client.py {scenario} failed ({status}): {value}\n{stderr}\n--- log ---\n{}",
        captured_log()
    );
    value
}

// ---------------------------------------------------------------------------------------
// Tests
// ---------------------------------------------------------------------------------------

#[test]
fn vendor_ids_choose_the_mapping() {
    assert_eq!(mapping_for_vendor(VENDOR_ECLIPSE_CYCLONE_DDS), RequestMapping::Cyclone);
    assert_eq!(mapping_for_vendor(VENDOR_EPROSIMA_FAST_DDS), RequestMapping::Enhanced);
    assert_eq!(mapping_for_vendor(VENDOR_RUSTDDS), RequestMapping::Enhanced);
    assert_eq!(mapping_for_vendor([0x01, 0x01]), RequestMapping::Enhanced);
}

#[test]
fn list_follows_rclcpp_prefix_and_depth_rules() {
    let names: Vec<String> = ["b", "a.x", "a.y.z", "a.y.w", "ab", "c.d.e.f"]
        .iter()
        .map(|s| s.to_string())
        .collect();
    let s = |v: &[&str]| v.iter().map(|x| x.to_string()).collect::<Vec<_>>();
    let all = list_parameters_result(&names, &[], 0);
    assert_eq!(all.names, s(&["a.x", "a.y.w", "a.y.z", "ab", "b", "c.d.e.f"]));
    assert_eq!(all.prefixes, s(&["a", "a.y", "c.d.e"]));
    let top = list_parameters_result(&names, &[], 1);
    assert_eq!(top.names, s(&["ab", "b"]));
    assert!(top.prefixes.is_empty());
    let two = list_parameters_result(&names, &[], 2);
    assert_eq!(two.names, s(&["a.x", "ab", "b"]));
    let a = list_parameters_result(&names, &s(&["a"]), 0);
    assert_eq!(a.names, s(&["a.x", "a.y.w", "a.y.z"]), "'ab' is not under 'a.'");
    assert_eq!(a.prefixes, s(&["a", "a.y"]));
    let a1 = list_parameters_result(&names, &s(&["a"]), 1);
    assert_eq!(a1.names, s(&["a.x"]));
    let exact = list_parameters_result(&names, &s(&["b", "a.y"]), 1);
    assert_eq!(exact.names, s(&["a.y.w", "a.y.z", "b"]));
    assert!(list_parameters_result(&names, &s(&["zz"]), 0).names.is_empty());
}

fn strings(v: &Value) -> Vec<String> {
    v.as_array()
        .expect("array")
        .iter()
        .map(|x| x.as_str().expect("string").to_string())
        .collect()
}

#[test]
fn cyclone_mapping_python_client() {
    let _dds = dds_shared();
    let domain = 61;
    let node = TestNode::start(domain, "cyclone_node");
    let r = run_python(domain, &node.fqn, "full");
    let log = captured_log();

    // The Python peer is Eclipse Cyclone DDS: its GUID prefix starts with 01.10.
    let guid = r["participant_guid"].as_str().expect("participant_guid");
    assert!(guid.starts_with("0110"), "Cyclone GUID prefix: {guid}");

    let all = &r["list_all"];
    assert_eq!(
        strings(&all["names"]),
        [
            "frame_id",
            "kp",
            "limits.max_position",
            "limits.soft.margin",
            "use_sim_time"
        ]
    );
    assert_eq!(strings(&all["prefixes"]), ["limits", "limits.soft"]);
    assert_eq!(strings(&r["list_depth1"]["names"]), ["frame_id", "kp", "use_sim_time"]);
    assert_eq!(
        strings(&r["list_limits"]["names"]),
        ["limits.max_position", "limits.soft.margin"]
    );
    assert_eq!(strings(&r["list_limits_depth1"]["names"]), ["limits.max_position"]);

    assert_eq!(r["get_before"], json!([2.0, "base_link", [1.0, 0.5, 0.25], null]));
    assert_eq!(r["set_ok"], json!([{"successful": true, "reason": ""}]));
    assert_eq!(
        r["set_negative"],
        json!([{"successful": false, "reason": "kp must be >= 0"}])
    );
    assert_eq!(r["set_undeclared"][0]["successful"], json!(false));
    assert!(r["set_undeclared"][0]["reason"]
        .as_str()
        .unwrap()
        .contains("undeclared"));
    assert_eq!(r["get_after"], json!([12.5]));

    // All or nothing: kp=-3 refused, so frame_id is not changed either.
    assert_eq!(
        r["atomic_refused"],
        json!({"successful": false, "reason": "kp must be >= 0"})
    );
    assert_eq!(r["get_after_atomic_refused"], json!([12.5, "base_link"]));
    assert_eq!(r["atomic_ok"], json!({"successful": true, "reason": ""}));
    assert_eq!(r["get_after_atomic_ok"], json!(["tool0", 0.2]));

    let d = r["describe"].as_array().unwrap();
    let names_types: Vec<(String, u64)> = d
        .iter()
        .map(|x| (x["name"].as_str().unwrap().to_string(), x["type"].as_u64().unwrap()))
        .collect();
    assert_eq!(
        names_types,
        [
            ("kp".to_string(), 3),
            ("frame_id".to_string(), 4),
            ("limits.max_position".to_string(), 8),
            ("nope".to_string(), 0)
        ]
    );
    assert_eq!(r["types"], json!([3, 4, 8, 0]));

    // The node's own values changed, through its validator and set action.
    assert_eq!(node.get("kp"), Some(ParameterValue::Double(12.5)));
    assert_eq!(node.get("frame_id"), Some(ParameterValue::String("tool0".into())));
    let actions = node.set_actions();
    assert!(actions.contains(&("kp".into(), ParameterValue::Double(12.5))));
    assert!(
        !actions
            .iter()
            .any(|(n, v)| n == "kp" && matches!(v, ParameterValue::Double(x) if *x < 0.0)),
        "a refused value reached the set action: {actions:?}"
    );
    let (answered, dropped) = node.stats();
    assert!(answered >= 15, "answered {answered}");
    assert_eq!(dropped, 0, "log:\n{log}");
}

fn service_qos() -> QosProfile {
    QosProfile::publisher_default()
        .reliability_reliable(WhenFull::DEFAULT)
        .durability(Durability::Volatile)
        .history(History::KeepLast { depth: 10 })
}

fn client<Req, Resp>(node: &mut Node, server: &str, srv: &str, ty: &str) -> Client<Req, Resp>
where
    Req: Message + Clone + 'static,
    Resp: Message + 'static,
{
    node.create_client::<Req, Resp>(
        ServiceMapping::Enhanced,
        &Name::new(server, srv).expect("service name"),
        &ServiceTypeName::new("rcl_interfaces", ty),
        service_qos(),
        service_qos(),
    )
    .expect("client")
}

async fn call<Req, Resp>(node: &Node, client: &Client<Req, Resp>, request: Req) -> Resp
where
    Req: Message + Clone + 'static,
    Resp: Message + 'static,
{
    tokio::time::timeout(WAIT, client.wait_for_service(node))
        .await
        .expect("service not available");
    tokio::time::timeout(WAIT, client.async_call_service(request))
        .await
        .expect("no reply")
        .expect("service call failed")
}

fn param(name: &str, value: ParameterValue) -> raw::Parameter {
    raw::Parameter {
        name: name.into(),
        value: value.into(),
    }
}

fn result(ok: bool, reason: &str) -> (bool, String) {
    (ok, reason.to_string())
}

fn results(r: &[raw::SetParametersResult]) -> Vec<(bool, String)> {
    r.iter().map(|x| (x.successful, x.reason.clone())).collect()
}

#[test]
fn enhanced_mapping_ros2_client() {
    let _dds = dds_shared();
    let domain = 62;
    let node = TestNode::start(domain, "enhanced_node");
    let server = node.fqn.clone();

    let ctx = Context::from_domain_participant(participant(domain)).expect("context");
    let mut cnode = ctx
        .new_node(
            NodeName::new(NS, "enhanced_client").unwrap(),
            NodeOptions::new().enable_rosout(false).start_parameter_services(false),
        )
        .expect("client node");
    let list = client::<ListParametersRequest, ListParametersResponse>(
        &mut cnode,
        &server,
        "list_parameters",
        "ListParameters",
    );
    let get =
        client::<GetParametersRequest, GetParametersResponse>(&mut cnode, &server, "get_parameters", "GetParameters");
    let set =
        client::<SetParametersRequest, SetParametersResponse>(&mut cnode, &server, "set_parameters", "SetParameters");
    let atomic = client::<SetParametersRequest, SetParametersAtomicallyResponse>(
        &mut cnode,
        &server,
        "set_parameters_atomically",
        "SetParametersAtomically",
    );
    let describe = client::<DescribeParametersRequest, DescribeParametersResponse>(
        &mut cnode,
        &server,
        "describe_parameters",
        "DescribeParameters",
    );
    let types = client::<GetParameterTypesRequest, GetParameterTypesResponse>(
        &mut cnode,
        &server,
        "get_parameter_types",
        "GetParameterTypes",
    );
    let spinner = cnode.spinner().expect("spinner");
    let rt = tokio::runtime::Builder::new_current_thread()
        .enable_time()
        .build()
        .unwrap();
    rt.block_on(async {
        let spin = spinner.spin();
        tokio::pin!(spin);
        let cnode = &cnode;
        let test = async {
            let names = |v: &[&str]| v.iter().map(|s| s.to_string()).collect::<Vec<_>>();
            let all = call(
                cnode,
                &list,
                ListParametersRequest {
                    prefixes: vec![],
                    depth: 0,
                },
            )
            .await;
            assert_eq!(
                all.result.names,
                names(&[
                    "frame_id",
                    "kp",
                    "limits.max_position",
                    "limits.soft.margin",
                    "use_sim_time"
                ])
            );
            assert_eq!(all.result.prefixes, names(&["limits", "limits.soft"]));
            let soft = call(
                cnode,
                &list,
                ListParametersRequest {
                    prefixes: names(&["limits.soft"]),
                    depth: 1,
                },
            )
            .await;
            assert_eq!(soft.result.names, names(&["limits.soft.margin"]));

            let values = |r: GetParametersResponse| r.values.into_iter().map(ParameterValue::from).collect::<Vec<_>>();
            let before = call(
                cnode,
                &get,
                GetParametersRequest {
                    names: names(&["kp", "nope"]),
                },
            )
            .await;
            assert_eq!(values(before), [ParameterValue::Double(2.0), ParameterValue::NotSet]);

            let r = call(
                cnode,
                &set,
                SetParametersRequest {
                    parameter: vec![
                        param("kp", ParameterValue::Double(12.5)),
                        param("frame_id", ParameterValue::Integer(3)),
                    ],
                },
            )
            .await;
            let r = results(&r.results);
            assert_eq!(r[0], result(true, ""));
            assert!(!r[1].0 && r[1].1.contains("type"), "{r:?}");
            let r = call(
                cnode,
                &set,
                SetParametersRequest {
                    parameter: vec![param("kp", ParameterValue::Double(-1.0))],
                },
            )
            .await;
            assert_eq!(results(&r.results), [result(false, "kp must be >= 0")]);
            let after = call(cnode, &get, GetParametersRequest { names: names(&["kp"]) }).await;
            assert_eq!(values(after), [ParameterValue::Double(12.5)]);

            let r = call(
                cnode,
                &atomic,
                SetParametersRequest {
                    parameter: vec![
                        param("limits.soft.margin", ParameterValue::Double(0.3)),
                        param("kp", ParameterValue::Double(-2.0)),
                    ],
                },
            )
            .await;
            assert_eq!(
                (r.result.successful, r.result.reason.as_str()),
                (false, "kp must be >= 0")
            );
            let r = call(
                cnode,
                &get,
                GetParametersRequest {
                    names: names(&["limits.soft.margin"]),
                },
            )
            .await;
            assert_eq!(values(r), [ParameterValue::Double(0.1)], "atomic set was not atomic");

            let d = call(
                cnode,
                &describe,
                DescribeParametersRequest {
                    names: names(&["kp", "limits.max_position", "nope"]),
                },
            )
            .await;
            let d: Vec<(String, u8)> = d.values.into_iter().map(|x| (x.name, x.r#type)).collect();
            assert_eq!(
                d,
                [
                    ("kp".to_string(), 3),
                    ("limits.max_position".to_string(), 8),
                    ("nope".to_string(), 0)
                ]
            );
            let t = call(
                cnode,
                &types,
                GetParameterTypesRequest {
                    names: names(&["frame_id", "kp", "nope"]),
                },
            )
            .await;
            assert_eq!(t.values, [4, 3, 0]);
        };
        tokio::select! {
            _ = &mut spin => panic!("client spinner ended"),
            () = test => {}
        }
    });

    assert_eq!(node.get("kp"), Some(ParameterValue::Double(12.5)));
    assert_eq!(node.get("limits.soft.margin"), Some(ParameterValue::Double(0.1)));
    let (answered, dropped) = node.stats();
    assert!(answered >= 9, "answered {answered}");
    assert_eq!(dropped, 0, "log:\n{}", captured_log());
}

#[test]
fn malformed_cyclone_requests_are_dropped() {
    let _dds = dds_shared();
    let domain = 63;
    let node = TestNode::start(domain, "garbage_node");
    let before = node.set_actions().len();
    let r = run_python(domain, &node.fqn, "garbage");
    for case in ["truncated", "bad_count", "trailing", "no_header"] {
        assert_eq!(r[case]["matched"], json!(true), "{case} never matched: {r}");
        assert_eq!(r[case]["replies"], json!(0), "{case} was answered: {r}");
    }
    // The node still answers well-formed requests, and kp never changed.
    assert_eq!(r["get_after"], json!([2.0]));
    assert_eq!(node.get("kp"), Some(ParameterValue::Double(2.0)));
    let actions = node.set_actions();
    assert_eq!(
        actions.len(),
        before,
        "a malformed request reached the set action: {actions:?}"
    );
    let (answered, dropped) = node.stats();
    assert_eq!(dropped, 4, "dropped");
    assert_eq!(answered, 1, "answered");
    let log = captured_log();
    let warnings: Vec<&str> = log
        .lines()
        .filter(|l| l.contains("WARN") && l.contains("/rpp_test/garbage_node/set_parameters"))
        .collect();
    assert_eq!(warnings.len(), 4, "warnings:\n{log}");
    assert!(warnings.iter().all(|w| w.contains("dropping")), "{warnings:?}");
}

/// The services can be created in one thread and moved into the node's loop thread.
#[test]
fn parameter_services_is_send() {
    fn is_send<T: Send>() {}
    is_send::<ParameterServices>();
}
