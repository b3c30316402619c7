"""The kinematic model and the PyBullet body built from it agree, and match the paper's numbers."""

from __future__ import annotations

import numpy as np
import pybullet as p
import pytest

from aerohumanoid.control.model import build_model
from aerohumanoid.control.params import load_robot_params
from aerohumanoid.worlds.body import build_body


@pytest.fixture(scope="module")
def model():
    return build_model(load_robot_params())


def test_mass_and_dof_are_the_robots(model) -> None:
    assert model.mass == pytest.approx(1.652 + 1.691)
    groups = [j.group for j in model.joints]
    assert groups.count("neck") == 2
    assert groups.count("arm") == 10
    assert groups.count("leg") == 8
    assert groups.count("wheel") == 4 and groups.count("servo") == 3 and groups.count("clutch") == 1


def test_cog_frame_is_the_cog_and_rotors_sit_where_q_says(model) -> None:
    q = model.postures["air"]
    np.testing.assert_allclose(model.cog(q), 0.0, atol=1e-6)
    fu = model.params.flight_unit
    Ts = model.link_transforms(q)
    for i, expected in enumerate(fu.rotor_positions(), start=1):
        np.testing.assert_allclose(Ts[model.index[f"rotor_{i}"]][:3, 3], expected, atol=1e-12)
    # the clutch is at the paper's 25° and the feet are level and centred under the CoG
    assert q["torso"] == pytest.approx(np.radians(25))
    soles = model.sole_corners(q)
    np.testing.assert_allclose(soles[:, 2], soles[0, 2], atol=1e-9)
    np.testing.assert_allclose(soles[:, :2].mean(axis=0), 0.0, atol=2e-3)
    # wheels touch the sole plane (radius = heel height)
    np.testing.assert_allclose(model.wheel_contacts(q)[:, 2], soles[0, 2], atol=1e-9)


def test_payload_keeps_the_mount(model) -> None:
    heavy = build_model(load_robot_params(overrides={"payload_mass": 0.2}))
    assert heavy.mass == pytest.approx(model.mass + 0.2)
    assert heavy.links[heavy.index["torso"]].origin == pytest.approx(model.links[model.index["torso"]].origin)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_fk_cog_matches_pybullet(model, seed: int) -> None:
    rng = np.random.default_rng(seed)
    q = {j.name: float(rng.uniform(max(j.limits[0], -1.0), min(j.limits[1], 1.0))) for j in model.joints}
    client = p.connect(p.DIRECT)
    try:
        yaw = float(rng.uniform(-np.pi, np.pi))
        base_pos = rng.uniform(-1, 1, 3)
        body = build_body(client, model, base_pos, yaw=yaw, visual=False)
        for name, angle in q.items():
            p.resetJointState(body.id, body.link_index[name], angle, physicsClientId=client)
        com, _ = p.getBasePositionAndOrientation(body.id, physicsClientId=client)
        acc = model.base.mass * np.asarray(com)
        for lk in model.links[1:]:
            st = p.getLinkState(body.id, body.link_index[lk.name], computeForwardKinematics=True,
                                physicsClientId=client)
            acc += lk.mass * np.asarray(st[0])
        pb_cog = acc / model.mass
        T = np.eye(4)
        c, s = np.cos(yaw), np.sin(yaw)
        T[:3, :3] = [[c, -s, 0], [s, c, 0], [0, 0, 1]]
        T[:3, 3] = base_pos
        np.testing.assert_allclose(model.cog(q, base=T), pb_cog, atol=1e-9)
        for name in ("l_foot", "r_hand", "head", "rotor_3"):
            st = p.getLinkState(body.id, body.link_index[name], computeForwardKinematics=True, physicsClientId=client)
            np.testing.assert_allclose(model.link_transforms(q, T)[model.index[name]][:3, 3], st[4], atol=1e-9)
    finally:
        p.disconnect(client)


def test_frames_are_shared_by_value_and_never_through_a_callers_copy(model) -> None:
    """frames() keeps its last results: the same joints (by value, in a new dict) give the same
    frames, a caller that writes into its result does not change the next one, other joints or
    another base frame are computed anew."""
    q = dict(model.postures["leg"])
    R, P = model.frames(q)
    fresh_R, fresh_P = model._frames(q, None)
    np.testing.assert_array_equal(R, fresh_R)
    np.testing.assert_array_equal(P, fresh_P)
    R[:] = 0.0
    P[:] = 0.0
    R2, P2 = model.frames(dict(q))
    np.testing.assert_array_equal(R2, fresh_R)
    np.testing.assert_array_equal(P2, fresh_P)
    q["l_shin"] = q.get("l_shin", 0.0) + 0.3
    R3, P3 = model.frames(q)
    np.testing.assert_array_equal(P3, model._frames(q, None)[1])
    assert not np.array_equal(P3, fresh_P)
    base = np.eye(4)
    base[:3, 3] = (0.1, 0.0, 0.2)
    np.testing.assert_array_equal(model.frames(q, base)[1], model._frames(q, base)[1])
    np.testing.assert_allclose(model.frames(q, base)[1], P3 + (0.1, 0.0, 0.2))


def test_transforms_of_some_links_are_those_of_all_links_to_the_bit(model) -> None:
    """The feet-and-wheels shortcut gives the numbers of the full pass; the every-tick sole check, worked
    out from heights only (RobotModel.heights_of), the same clearance to rounding."""
    from aerohumanoid.control import ground
    from aerohumanoid.control.model import FEET_AND_WHEELS

    rng = np.random.default_rng(3)
    for _ in range(20):
        q = {lk.name: float(rng.normal(0.0, 0.5)) for lk in model.links}
        rpy = rng.normal(0.0, 0.3, 3)
        base = np.eye(4)
        base[:3, :3] = ground.world_rotation(rpy)
        every = model.link_transforms(q, base)
        some = model.transforms_of((*FEET_AND_WHEELS, "head"), q, base)
        assert sorted(some) == sorted(model.index[n] for n in (*FEET_AND_WHEELS, "head"))
        assert all(np.array_equal(T, every[i]) for i, T in some.items())
        full = float(model.sole_corners(q, base)[:, 2].min() - model.wheel_contacts(q, base)[:, 2].min())
        assert ground.sole_clearance(model, q, rpy) == pytest.approx(full, abs=1e-12)  # heights only: not the bits
