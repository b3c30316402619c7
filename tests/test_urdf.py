"""``mission urdf``: the exported URDF loads into PyBullet with the model's links, joints, limits and masses."""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET

import pybullet as p
import pytest

from aerohumanoid.control.model import build_model
from aerohumanoid.control.params import load_robot_params
from aerohumanoid.mission.cli import main

MODEL = build_model(load_robot_params())
_TYPES = {p.JOINT_REVOLUTE: {"revolute", "continuous"}, p.JOINT_PRISMATIC: {"prismatic"}, p.JOINT_FIXED: {"fixed"}}


@pytest.fixture(scope="module")
def urdf_file(tmp_path_factory):
    path = tmp_path_factory.mktemp("urdf") / "robot.urdf"
    assert main(["urdf", "-o", str(path)]) == 0
    return path


@pytest.fixture(scope="module")
def loaded(urdf_file):
    cid = p.connect(p.DIRECT)
    body = p.loadURDF(str(urdf_file), flags=p.URDF_USE_INERTIA_FROM_FILE, physicsClientId=cid)
    yield cid, body
    p.disconnect(cid)


def test_links_joints_and_limits_match_the_model(loaded):
    cid, body = loaded
    assert p.getBodyInfo(body, physicsClientId=cid)[0].decode() == MODEL.base.name
    n = p.getNumJoints(body, physicsClientId=cid)
    assert n == len(MODEL.links) - 1
    seen = set()
    for i in range(n):
        info = p.getJointInfo(body, i, physicsClientId=cid)
        name, link = info[1].decode(), info[12].decode()
        lk = MODEL.links[MODEL.index[link]]
        assert name == lk.name
        assert lk.joint in _TYPES[info[2]]
        parent = info[16]
        parent_name = (MODEL.base.name if parent == -1
                       else p.getJointInfo(body, parent, physicsClientId=cid)[12].decode())
        assert parent_name == lk.parent
        assert info[13] == pytest.approx(lk.axis)
        if lk.joint in ("revolute", "prismatic"):
            assert (info[8], info[9]) == pytest.approx(lk.limits, abs=1e-9)
            assert info[10] == pytest.approx(lk.max_torque) and info[11] == pytest.approx(lk.max_speed)
        seen.add(link)
    assert seen == {lk.name for lk in MODEL.links[1:]}


def test_masses_and_inertias_match_the_model(loaded):
    cid, body = loaded
    name_of = {p.getJointInfo(body, i, physicsClientId=cid)[12].decode(): i
               for i in range(p.getNumJoints(body, physicsClientId=cid))}
    name_of[MODEL.base.name] = -1
    for lk in MODEL.links:
        dyn = p.getDynamicsInfo(body, name_of[lk.name], physicsClientId=cid)
        assert dyn[0] == pytest.approx(lk.mass)
        assert dyn[2] == pytest.approx(lk.inertia, rel=1e-6)
        assert dyn[3] == pytest.approx(lk.com, abs=1e-9)
    total = sum(p.getDynamicsInfo(body, i, physicsClientId=cid)[0] for i in name_of.values())
    assert total == pytest.approx(MODEL.mass)


def test_forward_kinematics_matches_the_model(loaded):
    """Joint origins and axes: PyBullet's link frames at the air posture equal the model's."""
    cid, body = loaded
    q = MODEL.postures["air"]
    index = {}
    for i in range(p.getNumJoints(body, physicsClientId=cid)):
        link = p.getJointInfo(body, i, physicsClientId=cid)[12].decode()
        index[link] = i
        p.resetJointState(body, i, q.get(link, 0.0), physicsClientId=cid)
    base_com = MODEL.base.com
    p.resetBasePositionAndOrientation(body, base_com, (0, 0, 0, 1), physicsClientId=cid)  # base frame at origin
    Ts = MODEL.link_transforms(q)
    for link, i in index.items():
        st = p.getLinkState(body, i, computeForwardKinematics=True, physicsClientId=cid)
        assert st[4] == pytest.approx(Ts[MODEL.index[link]][:3, 3], abs=1e-6), link


def test_visuals_are_the_model_shapes(urdf_file):
    root = ET.parse(urdf_file).getroot()
    for lk in MODEL.links:
        el = root.find(f"link[@name='{lk.name}']")
        assert el is not None
        visuals = el.findall("visual")
        assert len(visuals) == len(lk.shapes)
        for v, s in zip(visuals, lk.shapes, strict=True):
            geom = v.find("geometry")[0]
            assert geom.tag == s.kind
            if s.kind == "box":
                assert [float(x) for x in geom.get("size").split()] == pytest.approx(s.size)
            elif s.kind == "cylinder":
                assert float(geom.get("radius")) == pytest.approx(s.size[0])
                assert float(v.find("origin").get("rpy").split()[0]) == pytest.approx(math.pi / 2)


def test_stdout_and_errors(capsys, tmp_path):
    assert main(["urdf"]) == 0
    assert capsys.readouterr().out.startswith("<?xml")
    assert main(["urdf", "--robot", str(tmp_path / "missing.yaml")]) == 2
    assert capsys.readouterr().err.startswith(f"{tmp_path / 'missing.yaml'}:1:1: error: cannot read the file")
    (tmp_path / "d").mkdir()
    assert main(["urdf", "-o", str(tmp_path / "d")]) == 2
