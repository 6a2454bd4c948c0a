"""10. SROS2, the part that works today (issue 21 in progress): the keystore and policy ship,
the nodes follow SROS2's environment and never run unsecured under Enforce.

* ``test_make_keystore_gives_each_enclave_exactly_its_permissions`` — launch_scripts/
  make_keystore.sh with the bundle's ``ros2 security`` (sros2 0.13.0): every enclave has its
  six files; the signed permissions grant the controller ``rt/joint_commands`` and the
  action, ``/observer`` nothing to publish but rosout, ``/operator`` the setpoint topic and the
  action's requests, on this test's ``ROS_DOMAIN_ID``.
* ``test_nodes_under_enforce_refuse_to_run_unsecured`` — the controller, the sim and the
  recorder with ``ROS_SECURITY_ENABLE=true ROS_SECURITY_STRATEGY=Enforce``: with its
  enclave missing it exits 2 naming the enclave's path; with a valid enclave it exits 2
  too (this build cannot secure its participant yet) and never publishes; with a
  permissive strategy it warns and runs.
"""
from __future__ import annotations

import re
import time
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
    assert _grant(obs, "publish") <= {"rt/rosout", "ros_discovery_info"}, _grant(obs, "publish")
    assert "rt/joint_states" in _grant(obs, "subscribe")
    op = _permissions(ks, "/operator")
    assert "rt/rpp_controller/joint_trajectory" in _grant(op, "publish")
    assert "rq/rpp_controller/follow_joint_trajectory/_action/send_goalRequest" in _grant(op, "publish")
    assert "rt/joint_commands" not in _grant(op, "publish")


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
        # its own enclave: still exit 2, never unsecured
        r = ros.run([bins[node], *extra, "--ros-args", "--enclave", enclave], timeout=20, env=sec)
        assert r.rc == 2 and "refuses to run unsecured" in r.stderr, r.describe()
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
