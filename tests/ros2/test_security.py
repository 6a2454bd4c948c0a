"""10. SROS2 (DDS Security): the keystore and policy ship, the nodes follow SROS2's environment,
and secured nodes talk to Jazzy's secured rclpy and CLI under both RMWs, in a network
namespace with default discovery, while those without the keys or the permissions get nothing
through.

* ``test_make_keystore_gives_each_enclave_exactly_its_permissions`` — launch_scripts/
  make_keystore.sh with the bundle's ``ros2 security`` (sros2 0.13.0): every enclave has its
  six files; the signed permissions grant the controller ``rt/joint_commands`` and the
  action, ``/observer`` nothing to publish but rosout and its own parameter events,
  ``/operator`` the setpoint topic and the action's requests, on this test's ``ROS_DOMAIN_ID``.
* ``test_make_keystore_refuses_a_domain_cyclone_cannot_parse`` — ``ROS_DOMAIN_ID`` 231, 232
  or not a number: exit 2 naming it, no keystore made (Cyclone DDS cannot parse a governance
  document naming a domain above 230).
* ``test_nodes_under_enforce_refuse_to_run_unsecured`` — the controller, the sim and the
  recorder under ``Enforce``: an enclave the keystore lacks → exit 2 naming its path (also
  through ``ROS_SECURITY_ENCLAVE_OVERRIDE``); files DDS Security refuses (a corrupt
  certificate) → exit 2 with the reason; permissive with a missing enclave → a warning, runs.
* ``test_secured_bus`` (netns, each RMW) — a keystore made for the run; secured ``rpp_sim``
  and ``rpp_controller``; a packet capture in the namespace throughout. Every case below runs
  ``REPEATS`` (10) times, each time with a fresh participant (new GUID, new handshakes with
  each node). Must work: a secured rclpy ``/observer`` reads ``joint_states`` and
  ``controller_state`` (one after another; in both handshake roles — the lower GUID
  initiates, and the enclaves' GUIDs put the tool below the sim and above the controller);
  ``/operator`` moves the arm to Table 4's target by the topic and then by a
  FollowJointTrajectory goal (SUCCEEDED), one after another; ``ros2 topic echo --no-daemon``
  and ``ros2 param get --no-daemon`` with ``ROS_SECURITY_ENCLAVE_OVERRIDE`` (five processes
  at a time); a secured ``rpp_record`` writes a bag ``ros2 bag info`` reads (two at a
  time; one with no joint_states in its 8 s is tried once more, counted). Must fail, arm unmoved and ``mode`` unchanged: an unsecured rclpy node
  (trajectory, goal, parameter set), a node certified by another CA, ``/observer``
  publishing a trajectory or setting ``mode`` (its permissions refuse the endpoints); the
  three attackers at once, each one after another. The
  capture holds no joint name in plaintext, and every RTPS message but SPDP and the
  authentication handshake is SRTPS-protected. Nothing crashed.
"""
from __future__ import annotations

import itertools
import json
import os
import re
import shutil
import time
from concurrent.futures import ThreadPoolExecutor
from datetime import datetime, timezone
from pathlib import Path

import pytest

import ros_util as ru

MAKE = ru.LAUNCH_SCRIPTS / "make_keystore.sh"
FILES = ("identity_ca.cert.pem", "cert.pem", "key.pem", "permissions_ca.cert.pem", "governance.p7s", "permissions.p7s")
CFG = ru.Config(ru.CYCLONE, "localhost")


@pytest.fixture(scope="module")
def keystore(ros_base_env, open_config, tmp_path_factory):
    tmp = tmp_path_factory.mktemp("sros2")
    with open_config(CFG, tmp) as ros:
        ks = tmp / "keystore"
        r = ros.run(["bash", MAKE, ks], timeout=240)      # the default: all six enclaves
        assert r.rc == 0, r.describe()
        yield ks, ros.env["ROS_DOMAIN_ID"]


def _permissions(ks: Path, enclave: str) -> str:
    return (ks / "enclaves" / enclave.strip("/") / "permissions.xml").read_text()


def _grant(xml: str, kind: str):
    """Topics of every ``<kind>`` block of the allow rules (publish / subscribe)."""
    out = []
    for block in re.findall(rf"<{kind}>(.*?)</{kind}>", xml, re.S):
        out += re.findall(r"<topic>([^<]+)</topic>", block)
    return set(out)


def test_make_keystore_gives_each_enclave_exactly_its_permissions(keystore):
    ks, domain = keystore
    for e in ("rpp_controller", "rpp_sim", "rpp_record", "rpp_view", "operator", "observer"):
        for f in FILES:
            assert (ks / "enclaves" / e / f).is_file(), (e, f)
        assert f"<id>{domain}</id>" in _permissions(ks, e), e
    ctl = _permissions(ks, "/rpp_controller")
    assert "rt/joint_commands" in _grant(ctl, "publish") and "rt/joint_states" in _grant(ctl, "subscribe")
    assert "rq/rpp_controller/follow_joint_trajectory/_action/send_goalRequest" in _grant(ctl, "subscribe")
    assert "rt/joint_commands" not in _grant(ctl, "subscribe")
    obs = _permissions(ks, "/observer")
    assert _grant(obs, "publish") <= {"rt/rosout", "rt/parameter_events", "ros_discovery_info",
                                      "rr/*/get_type_descriptionReply"}, _grant(obs, "publish")
    assert "rt/joint_states" in _grant(obs, "subscribe")
    op = _permissions(ks, "/operator")
    assert "rt/rpp_controller/joint_trajectory" in _grant(op, "publish")
    assert "rq/rpp_controller/follow_joint_trajectory/_action/send_goalRequest" in _grant(op, "publish")
    assert "rt/joint_commands" not in _grant(op, "publish")


def test_make_keystore_refuses_a_domain_cyclone_cannot_parse(open_config, tmp_path):
    """Cyclone DDS refuses a governance document naming a domain above 230 ("Can not parse
    governance file", code 137: no secured participant, rclpy "error creating node"; seen
    when tests/ros2 leased 231), so make_keystore.sh refuses such a ROS_DOMAIN_ID before
    making anything, naming it (the fixture above makes one for this suite's own domain,
    200..230)."""
    with open_config(CFG, tmp_path) as ros:
        for dom in ("231", "232", "x1"):
            r = ros.run(["bash", MAKE, tmp_path / f"ks{dom}"], env={"ROS_DOMAIN_ID": dom}, timeout=30)
            assert r.rc == 2 and f"ROS_DOMAIN_ID={dom}" in r.stderr and "0..230" in r.stderr, r.describe()
            assert not (tmp_path / f"ks{dom}").exists()


# (rpp_view makes its participant the same way, through ros::bus::make_context)
@pytest.mark.parametrize("node,enclave", [("rpp_controller", "/rpp_controller"), ("rpp_sim", "/rpp_sim"),
                                          ("rpp_record", "/rpp_record")])
def test_nodes_under_enforce_refuse_to_run_unsecured(node, enclave, keystore, bins, open_config, tmp_path):
    ks, _ = keystore
    with open_config(CFG, tmp_path) as ros:
        sec = {"ROS_SECURITY_ENABLE": "true", "ROS_SECURITY_STRATEGY": "Enforce", "ROS_SECURITY_KEYSTORE": str(ks)}
        extra = ["-o", str(tmp_path / "bag")] if node == "rpp_record" else []
        # an enclave the keystore does not have: exit 2 with the path it looked in
        r = ros.run([bins[node], *extra, "--ros-args", "--enclave", "/nobody"], timeout=20, env=sec)
        assert r.rc == 2, r.describe()
        assert str(ks / "enclaves" / "nobody") in r.stderr and "refusing to run unsecured" in r.stderr, r.describe()
        # files DDS Security refuses: exit 2 with the reason, never unsecured
        bad = tmp_path / "bad_ks"
        shutil.copytree(ks, bad)
        (bad / "enclaves" / enclave.strip("/") / "cert.pem").write_text("-----BEGIN CERTIFICATE-----\ngarbage\n")
        r = ros.run([bins[node], *extra, "--ros-args", "--enclave", enclave], timeout=20,
                    env={**sec, "ROS_SECURITY_KEYSTORE": str(bad)})
        assert r.rc == 2 and "DDS Security refused its files" in r.stderr, r.describe()
        # the override wins over the argument
        r = ros.run([bins[node], *extra, "--ros-args", "--enclave", enclave], timeout=20,
                    env={**sec, "ROS_SECURITY_ENCLAVE_OVERRIDE": "/ghost"})
        assert r.rc == 2 and str(ks / "enclaves" / "ghost") in r.stderr, r.describe()
        # permissive: a warning, and the node runs
        p = ros.spawn([bins[node], *extra, "--ros-args", "--enclave", "/nobody"],
                      env={**sec, "ROS_SECURITY_STRATEGY": "Permissive", "RUST_LOG": "warn,rustdds=off,ros2_client=off"})
        deadline = time.monotonic() + 15
        while time.monotonic() < deadline and "WITHOUT security" not in p.log():
            time.sleep(0.2)
        assert "WITHOUT security" in p.log() and p.poll() is None, p.log()
        p.stop()


PROBE = ru.REPO_ROOT / "tests" / "ros2" / "security_probe.py"
SNIFF = ru.REPO_ROOT / "tests" / "ros2" / "rtps_sniff.py"
START = [0.5235987755982988, 0.1, 0.5]           # Table 4's start and target
TARGET = [0.8726646259971648, 0.5, 1.0]
GOAL = [0.7, 0.3, 0.7]
NODE_ENCLAVES = ("/rpp_sim", "/rpp_controller")
# how many times each case of test_secured_bus runs (fresh participants each time)
REPEATS = 10
BAGS_AT_ONCE = 2
TOOL_ENCLAVES = ("/observer", "/operator")
# RTPS entities whose messages DDS Security leaves unprotected: SPDP and the stateless
# authentication handshake (writers and readers)
UNPROTECTED_OK = {"000100c2", "000100c7", "000201c3", "000201c4", ""}


def _guid_starts(ros, ks: Path, enclaves) -> dict:
    """The first 6 bytes of each enclave's secured participants' GUID prefix (DDS Security 1.1
    §9.3.3: top bit set, then 47 bits of SHA-256 of the certificate's subject name), computed
    with the bundle's ``cryptography`` (sros2's dependency)."""
    code = ("import hashlib, json, sys\nfrom cryptography import x509\nout = {}\n"
            "for e in sys.argv[2:]:\n"
            "    c = x509.load_pem_x509_certificate(open(f'{sys.argv[1]}/enclaves/{e.strip(\"/\")}/cert.pem', 'rb').read())\n"
            "    h = int.from_bytes(hashlib.sha256(c.subject.public_bytes()).digest()[:8], 'big')\n"
            "    out[e] = ((h >> 1) | (1 << 63)).to_bytes(8, 'big')[:6].hex()\n"
            "print(json.dumps(out))\n")
    r = ros.run(["python3", "-c", code, ks, *enclaves], timeout=30)
    assert r.rc == 0, r.describe()
    return json.loads(r.stdout)


_PROBE_RUNS = itertools.count()

_BRAKE = re.compile(r"^(\S+)\s+WARN\s+\S+: no command for", re.M)


def _brakes_by_phase(sim_log: str, phases: list[tuple[str, datetime]]) -> dict[str, int]:
    """The sim's command timeouts ("no command for …", tracing's UTC time stamps) counted by
    the test phase they fell in; ``phases`` are (name, start) in order, the last runs to the
    end of the log."""
    counts = {name: 0 for name, _ in phases}
    for m in _BRAKE.finditer(sim_log):
        at = datetime.fromisoformat(m.group(1).replace("Z", "+00:00"))
        phase = "start"
        for name, start in phases:
            if start <= at:
                phase = name
        counts[phase] = counts.get(phase, 0) + 1
    return counts


def _now() -> datetime:
    return datetime.now(timezone.utc)


def _probe(ros, tmp_path, *args, timeout: float, env: dict):
    """``security_probe.py`` with ``args``; (the run, its result). The result is read from the
    file the probe writes (``--result``), not its stdout: Fast DDS's security plugin logs to the
    same stdout, and in CI a line of its shared the result's line. ``{}`` when it wrote none."""
    out = tmp_path / f"probe_{next(_PROBE_RUNS)}.json"
    r = ros.run(["python3", PROBE, *args, "--result", out], timeout=timeout, env=env)
    return r, (json.loads(out.read_text()) if out.exists() else {})


@pytest.mark.parametrize("cfg", [c for c in ru.ALL_CONFIGS if c.discovery == "netns"], ids=lambda c: c.id)
def test_secured_bus(cfg, open_config, bins, tmp_path):
    with open_config(cfg, tmp_path) as ros:
        ks, other = tmp_path / "ks", tmp_path / "other_ca"
        r = ros.run(["bash", MAKE, ks], timeout=240)
        assert r.rc == 0, r.describe()
        for cmd in (["create_keystore", other], ["create_enclave", other, "/operator"]):
            r = ros.ros2("security", *cmd, timeout=60)
            assert r.rc == 0, r.describe()
        sec = {"ROS_SECURITY_ENABLE": "true", "ROS_SECURITY_STRATEGY": "Enforce", "ROS_SECURITY_KEYSTORE": str(ks)}
        as_tool = lambda e: {**sec, "ROS_SECURITY_ENCLAVE_OVERRIDE": e}  # noqa: E731
        cap_out = tmp_path / "capture.json"
        cap = ros.spawn(["python3", SNIFF, "--out", cap_out, "--needle", "theta1"],
                        name="rtps_sniff")
        # (RPP_DIAG_RUST_LOG: the nodes' log filter, e.g. "warn,rustdds=warn" to see RustDDS's
        # refused writes and failed encodings; the nodes' logs stay in the test's tmp_path)
        log = {"RUST_LOG": os.environ.get("RPP_DIAG_RUST_LOG", "warn,rustdds=off,ros2_client=error")}
        sim = ros.spawn([bins["rpp_sim"], "--ros-args", "--enclave", "/rpp_sim"], name="rpp_sim", env={**sec, **log})
        ctl = ros.spawn([bins["rpp_controller"], "--ros-args", "--enclave", "/rpp_controller"],
                        name="rpp_controller", env={**sec, **log})
        ctx = lambda: f"[{ros.describe()}]\n{sim.log()}\n{ctl.log()}"  # noqa: E731

        # both handshake roles: the tool's GUID is below the sim's (the tool initiates) and
        # above the controller's (the controller initiates)
        starts = _guid_starts(ros, ks, NODE_ENCLAVES + TOOL_ENCLAVES)
        assert starts["/observer"] < starts["/rpp_sim"] and starts["/observer"] > starts["/rpp_controller"], starts

        # /observer reads both nodes' topics, ten fresh participants in a row (a handshake
        # that loses a message is repeated after a back-off: seen once in 14 Fast DDS runs to
        # take 13 s, so each waits up to 20 s); a time whose participant got nothing from one
        # node is tried with a second fresh participant, counted and reported (as operate): seen
        # once in CI, a secured Fast DDS observer with 0 joint_states in 20 s from the sim
        phases = [("observe", _now())]
        seen, retried = [], []
        for i in range(REPEATS):
            r, res = _probe(ros, tmp_path, "observe", "--seconds", "0.3", "--timeout", "20", "--repeat", "1",
                            "--attempts", "2", timeout=120, env=as_tool("/observer"))
            got = res.get("runs", [])
            assert len(got) == 1, (i, r.describe(), ctx())
            o = got[0]
            retried += [(i, {k: f.get(k) for k in ("joint_states", "controller_state", "node")}) for f in o["failed"]]
            seen.append((o.get("joint_states", 0), o.get("controller_state", 0), o.get("first_state_after_s")))
            assert o.get("joint_states", 0) > 0 and o.get("controller_state", 0) > 0, (i, seen, retried, r.describe(), ctx())
            assert all(abs(a - b) < 1e-6 for a, b in zip(o["position"], START)), o
        ru.EXTRA_REPORT.append(f"{cfg.id}: secured observe x{REPEATS} (states, controller states, first after s): {seen}; "
                               f"retried: {json.dumps(retried)}")
        # must fail, each attacker REPEATS times (fresh participants one after another; the
        # three attackers at once): unsecured, another CA, /observer's permissions
        attackers = {"unsecured": {"ROS_SECURITY_ENABLE": None},
                     "other CA": {**sec, "ROS_SECURITY_KEYSTORE": str(other), "ROS_SECURITY_ENCLAVE_OVERRIDE": "/operator"},
                     "observer": as_tool("/observer")}

        def attack(env):
            return _probe(ros, tmp_path, "attack", "--target", *map(str, TARGET), "--seconds", "1",
                          "--repeat", str(REPEATS), timeout=300, env=env)
        phases.append(("attack", _now()))
        t0 = time.monotonic()
        with ThreadPoolExecutor(len(attackers)) as pool:
            got = dict(zip(attackers, pool.map(attack, attackers.values())))
        t_attack = time.monotonic() - t0
        for who, (r, res) in got.items():
            runs = res.get("runs", [])
            # (how it ended and the stderr's end first: CI's report folds long lines)
            assert len(runs) == REPEATS, (who, r.rc, r.stderr[-1500:])
            crashed = [(i, a["node"], a.get("stderr", "")[-1500:]) for i, a in enumerate(runs)
                       if str(a.get("node", "")).startswith("crashed")]
            assert not crashed, (who, crashed)
            for i, a in enumerate(runs):
                if who == "observer":       # its permissions refuse the endpoints when they are created
                    assert all(str(a.get(k)).startswith("refused") for k in ("topic", "goal", "param")), (who, i, a)
                else:                       # nothing of ours is visible to it
                    assert a.get("node") == "created", (who, i, a)
                    assert not a.get("topic_matched") and not a.get("server") and not a.get("param_service"), (who, i, a)
                    assert a.get("position") is None, (who, i, a)
        ru.EXTRA_REPORT.append(f"{cfg.id}: secured attackers x{REPEATS} each refused in {t_attack:.0f} s: {sorted(got)}")
        _, o = _probe(ros, tmp_path, "observe", "--seconds", "0.3", timeout=60, env=as_tool("/observer"))
        assert o and all(abs(a - b) < 1e-6 for a, b in zip(o["position"], START)), ("the arm moved", o, ctx())

        # the CLI from /operator and /observer, REPEATS fresh processes each, two at a time:
        # `ros2 param get` (mode unchanged by the attackers) and `ros2 topic echo`. Each spins a
        # fixed time, and secure discovery takes a few seconds more than the CLI's default 2 s:
        # a time whose first process found nothing is tried once more (a second fresh
        # participant; counted and reported)
        def until_ok(job, ok):
            def one(_i):
                first = job()
                return (first, False) if ok(first) else (job(), True)
            return one

        def param_get():
            return ros.ros2("param", "get", "--no-daemon", "--spin-time", "10", "/rpp_controller", "mode",
                            timeout=60, env=as_tool("/operator"))

        def echo():
            return ros.ros2("topic", "echo", "--no-daemon", "--once", "/rpp_controller/controller_state",
                            "control_msgs/msg/JointTrajectoryControllerState", timeout=60, env=as_tool("/observer"))
        for name, job, ok in (("param get", param_get, lambda r: r.rc == 0 and "fuzzy_pd" in r.stdout),
                              ("topic echo", echo, lambda r: r.rc == 0 and "theta1" in r.stdout)):
            phases.append((name, _now()))
            t0 = time.monotonic()
            with ThreadPoolExecutor(2) as pool:
                rs = list(pool.map(until_ok(job, ok), range(REPEATS)))
            bad = [r.describe() for r, _ in rs if not ok(r)]
            assert not bad, (f"{name}: {len(bad)} of {REPEATS} failed twice", bad[:2])
            ru.EXTRA_REPORT.append(f"{cfg.id}: secured {name} x{REPEATS} in {time.monotonic() - t0:.0f} s, "
                                   f"{sum(again for _, again in rs)} needed a second process")

        # must work: /operator's topic and goal, REPEATS fresh participants one after another
        # (each moves the arm from the goal of the one before to Table 4's target by the topic,
        # then to GOAL by a FollowJointTrajectory goal); a time that failed is tried with a
        # second fresh participant (counted and reported, with what the first one saw)
        phases.append(("operate", _now()))
        t0 = time.monotonic()
        runs = []
        for i in range(REPEATS):
            # one process per time (rclpy re-initialised in one process grew to 10 GB under
            # Cyclone DDS with security over a few times)
            r, res = _probe(ros, tmp_path, "operate", "--target", *map(str, TARGET), "--goal", *map(str, GOAL),
                            "--timeout", "20", "--repeat", "1", "--attempts", "2", timeout=150,
                            env=as_tool("/operator"))
            got = res.get("runs", [])
            assert len(got) == 1, (i, r.describe(), ctx())
            runs += got
        retried = [(i, f) for i, op in enumerate(runs) for f in op["failed"]]
        ru.EXTRA_REPORT.append(f"{cfg.id}: secured operate x{REPEATS} in {time.monotonic() - t0:.0f} s "
                               f"(s each: {[op['seconds'] for op in runs]}); retried: {json.dumps(retried)}")
        for i, op in enumerate(runs):
            assert op.get("topic_matched") and op.get("topic_reached"), (i, op, ctx())
            assert op.get("goal_accepted") and op.get("goal_status") == 4 and op.get("goal_reached"), (i, op, ctx())

        # a secured bag, REPEATS recorders (fresh participants), BAGS_AT_ONCE at a time
        phases.append(("bags", _now()))
        t0 = time.monotonic()
        def record_once(name):
            bag = tmp_path / name
            rec = ros.spawn([bins["rpp_record"], "-o", bag, "--ros-args", "--enclave", "/rpp_record"],
                            name=f"rpp_record_{name}", env={**sec, **log})
            # (five secured participants starting at once: one took over 5 s to authenticate;
            # five at once recording the 1 kHz topics also took enough of the 2 cores that the
            # plant braked: 33 times in a Fast DDS run, hence BAGS_AT_ONCE)
            time.sleep(8)
            rec.stop()
            r = ros.ros2("bag", "info", bag, timeout=30)
            m = re.search(r"Topic: /joint_states \| Type: sensor_msgs/msg/JointState \| Count: (\d+)", r.stdout)
            return (r.rc == 0 and m is not None and int(m.group(1)) > 100), int(m.group(1)) if m else None, \
                r.describe() + rec.log()

        def record(i):
            # a recorder that got no joint_states in its 8 s (its handshake with the sim not done:
            # 2 of 5 at once on a machine also building, 2026-12-24) is tried once more with a
            # fresh participant, counted and reported as the CLI's second processes are
            first = record_once(f"bag{i}")
            return (first, []) if first[0] else (record_once(f"bag{i}_again"), [first[1]])
        with ThreadPoolExecutor(BAGS_AT_ONCE) as pool:
            recs = list(pool.map(record, range(REPEATS)))
        assert all(ok for (ok, _, _), _ in recs), [d for (ok, _, d), _ in recs if not ok][:2]
        again = [(i, firsts[0]) for i, (_, firsts) in enumerate(recs) if firsts]
        ru.EXTRA_REPORT.append(f"{cfg.id}: secured bags x{REPEATS} in {time.monotonic() - t0:.0f} s "
                               f"(joint_states): {[n for (_, n, _), _ in recs]}; "
                               f"tried again (time, the first's count): {again}")

        assert sim.poll() is None and ctl.poll() is None, ctx()
        # the plant never went its 0.25 s command timeout (and braked) while the tools'
        # ~70 fresh secured participants joined and left (RustDDS patch 21: before it, 15-56
        # times per run). The recording phase is reported, not asserted: two secured
        # recorders of the 1 kHz topics starting together, next to the Python capture of
        # every datagram, still stall the bus for 1-3 s now and then (issue 21's note)
        brakes = _brakes_by_phase(sim.stderr(), phases)
        ru.EXTRA_REPORT.append(f"{cfg.id}: secured bus: the sim's command timeouts by phase {json.dumps(brakes)}"
                               f", the controller's refused (late) states {ctl.stderr().count('not newer than')}")
        assert all(n == 0 for phase, n in brakes.items() if phase != "bags"), (brakes, ctx())
        cap.stop()
        c = json.loads(cap_out.read_text())
        ru.EXTRA_REPORT.append(f"{cfg.id}: secured capture: " + json.dumps(c))
        # (the share: with every case run ten times, SPDP and handshakes of ~90 participants
        # came to 10.6 % of the RTPS messages in a Fast DDS run; what may be plain is checked
        # kind by kind below)
        assert c["rtps"] > 1000 and c["protected"] > 0.8 * c["rtps"], c
        # the joint names are in every joint_states, controller_state and robot_description
        assert c["needles"] == {"theta1": 0}, c
        # what is not RTPS-protected: SPDP and the stateless handshake, submessage-protected
        # submessages (SEC_PREFIX/BODY/POSTFIX: the volatile key exchange, which cannot use
        # the keys it carries), and INFO_TS/INFO_DST/INFO_SRC/PAD or vendor submessages
        # around them; the unsecured attacker's own plain traffic is the exception this
        # check allows by vendor-independent means: it names none of our entities
        bad = {k: n for k, n in c["plain_kinds"].items()
               if int(k.split(" ")[1], 16) in (0x15, 0x16, 0x07, 0x06, 0x08, 0x12, 0x13)
               and k.split(" ")[2] not in UNPROTECTED_OK and k.split(" ")[0] == "0112"}
        assert not bad, c


def test_secured_launch_with_enclave_prefix(open_config, bins, tmp_path):
    """``ROS_SECURITY_ENCLAVE_OVERRIDE=/rpp_launch ros2 launch launch_scripts/rpp.launch.py
    enclave_prefix:=/`` under Enforce: the launch's own node runs in /rpp_launch, each rpp
    node in its own enclave (/rpp_sim, /rpp_controller: the launch clears the override for
    them), and a secured /observer reads both nodes' topics."""
    with open_config(CFG, tmp_path) as ros:
        ks = tmp_path / "ks"
        r = ros.run(["bash", MAKE, ks, "/rpp_sim", "/rpp_controller", "/rpp_launch", "/observer"], timeout=240)
        assert r.rc == 0, r.describe()
        sec = {"ROS_SECURITY_ENABLE": "true", "ROS_SECURITY_STRATEGY": "Enforce", "ROS_SECURITY_KEYSTORE": str(ks),
               "RUST_LOG": "info,rustdds=off,ros2_client=error"}
        bin_dir = bins["rpp_controller"].parent
        launch = ros.spawn(["ros2", "launch", ru.LAUNCH_SCRIPTS / "rpp.launch.py", f"bin_dir:={bin_dir}",
                            "enclave_prefix:=/"], name="ros2_launch",
                           env={**sec, "ROS_SECURITY_ENCLAVE_OVERRIDE": "/rpp_launch"})
        r, o = _probe(ros, tmp_path, "observe", "--seconds", "0.3", "--timeout", "30", timeout=60,
                      env={**sec, "ROS_SECURITY_ENCLAVE_OVERRIDE": "/observer"})
        assert o.get("joint_states", 0) > 0 and o.get("controller_state", 0) > 0, (r.describe(), launch.log(4000))
        out = launch.output()
        assert "DDS Security on, enclave `/rpp_sim`" in out and "DDS Security on, enclave `/rpp_controller`" in out, \
            launch.log(4000)
        assert str(ks / "enclaves" / "rpp_launch") in out, launch.log(4000)     # rcl: "Found security directory"
        launch.stop()
