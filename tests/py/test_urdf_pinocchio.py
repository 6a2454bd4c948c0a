"""The shipped URDF read by Pinocchio (PyPI ``pin``), a parser independent of ours.

``rpp_model urdf`` (= ``launch_scripts/config/rpp_arm.urdf`` and ``/robot_description``)
must be a URDF that robotics tools load as they are: Pinocchio builds the kinematic tree,
the visual and the collision model from it. Checked against ``rpp_model``'s own JSON
(forward kinematics, joint-space mass matrix, gravity torques, computed by
``src/model``), at several joint positions:

* three actuated joints (revolute z, prismatic z, prismatic y) with the model's limits;
* the pose of ``tool0`` = the model's FK (1e-12);
* Pinocchio's CRBA mass matrix and RNEA gravity torques = the model's (1e-9): the links'
  masses, centres and inertias say the same dynamics;
* a visual and a collision geometry for every link (pedestal, column, carriage, arm, tool
  marker), of the primitive kinds and materials the URDF names, the arm's bar as long as
  d3's upper limit and ending at the tool point.
"""
from __future__ import annotations

import json
import subprocess

import numpy as np
import pytest

pin = pytest.importorskip("pinocchio")

from conftest import find_binary  # noqa: E402


def rpp_model() -> str:
    p = find_binary("rpp_model")
    if p is None:
        pytest.skip("rpp_model not built (cargo build --bin rpp_model); looked in target/debug")
    return str(p)

Q = [(0.0, 0.0, 0.5), (0.7, 0.3, 0.9), (-2.0, 0.8, 0.3), (3.0, 1.0, 1.2)]


def model_json(q) -> dict:
    out = subprocess.run([rpp_model(), "--params", "physical", f"--q={q[0]},{q[1]},{q[2]}"],
                         capture_output=True, text=True, timeout=30, check=True).stdout
    return json.loads(out)


@pytest.fixture(scope="module")
def urdf_text(repo_root) -> str:
    text = subprocess.run([rpp_model(), "urdf", "--params", "physical"], capture_output=True,
                          text=True, timeout=30, check=True).stdout
    assert text == (repo_root / "launch_scripts" / "config" / "rpp_arm.urdf").read_text()
    return text


def test_pinocchio_kinematics_and_dynamics_equal_the_model(urdf_text):
    model = pin.buildModelFromXML(urdf_text)
    data = model.createData()
    assert model.nq == 3 and model.nv == 3
    assert [model.names[i] for i in range(1, model.njoints)] == ["theta1", "d2", "d3"]
    assert [j.shortname() for j in model.joints[1:]] == ["JointModelRZ", "JointModelPZ", "JointModelPY"]
    np.testing.assert_allclose(model.lowerPositionLimit, [-3.14159, 0.0, 0.25])
    np.testing.assert_allclose(model.upperPositionLimit, [3.14159, 1.0, 1.2])
    np.testing.assert_allclose(model.effortLimit, [60.0, 200.0, 100.0])
    model.gravity.linear = np.array([0.0, 0.0, -9.81])
    tool = model.getFrameId("tool0")
    for q in Q:
        ref = model_json(q)
        qa = np.array(q)
        pin.framesForwardKinematics(model, data, qa)
        np.testing.assert_allclose(data.oMf[tool].homogeneous, np.array(ref["fk"]), atol=1e-12, err_msg=f"q={q}")
        m = pin.crba(model, data, qa)
        m = np.triu(m) + np.triu(m, 1).T
        np.testing.assert_allclose(m, np.array(ref["mass_matrix"]), atol=1e-9, err_msg=f"q={q}")
        g = pin.computeGeneralizedGravity(model, data, qa)
        np.testing.assert_allclose(g, np.array(ref["gravity"]), atol=1e-9, err_msg=f"q={q}")


def test_every_link_has_a_visual_and_a_collision_primitive(urdf_text):
    model = pin.buildModelFromXML(urdf_text)
    kinds = {}
    for gtype in (pin.GeometryType.VISUAL, pin.GeometryType.COLLISION):
        geom = pin.buildGeomFromUrdfString(model, urdf_text, gtype)
        got = {}
        for o in geom.geometryObjects:
            link = model.frames[o.parentFrame].name
            got[link] = (type(o.geometry).__name__, o)
        assert set(got) == {"base_link", "link1", "link2", "link3", "tool0"}, (gtype, sorted(got))
        kinds[gtype] = got
    vis, col = kinds[pin.GeometryType.VISUAL], kinds[pin.GeometryType.COLLISION]
    assert {k: v[0] for k, v in vis.items()} == {"base_link": "Cylinder", "link1": "Cylinder", "link2": "Box",
                                                 "link3": "Box", "tool0": "Sphere"}
    assert {k: v[0] for k, v in col.items()} == {k: v[0] for k, v in vis.items()}
    # materials: the arm's parts in their colours (Pinocchio reads the URDF's rgba)
    colours = {k: tuple(np.round(v[1].meshColor, 4)) for k, v in vis.items()}
    assert colours["link3"] == (1.0, 0.45, 0.0, 1.0) and colours["tool0"] == (0.85, 0.1, 0.1, 1.0), colours
    assert colours["link2"] == (0.12, 0.35, 0.75, 1.0) and colours["link1"] == (0.6, 0.6, 0.62, 1.0), colours
    # the radial arm: a bar along y as long as d3's upper limit, its tip at the tool point
    bar = vis["link3"][1]
    half = bar.geometry.halfSide
    assert abs(2 * half[1] - 1.2) < 1e-4 and half[0] < 0.1 and half[2] < 0.1, half
    p = bar.placement.translation
    assert abs(p[1] + half[1]) < 1e-4 and abs(p[0]) < 1e-9 and abs(p[2]) < 1e-9, p
    # the column reaches above the carriage at d2's upper limit
    colm = vis["link1"][1]
    top = colm.placement.translation[2] + colm.geometry.halfLength
    carriage = vis["link2"][1].geometry.halfSide[2]
    assert top >= 1.0 + carriage - 1e-4, (top, carriage)
