"""Stall (contact) detection on synthetic traces and on a box pushed against a wall in PyBullet."""

from __future__ import annotations

import numpy as np
import pybullet as p
import pytest

from aerohumanoid.perception.stall import StallDetector, StallSettings

DT = 0.01  # s, 100 Hz control
MOCAP = 0.002  # m, position noise (1 sigma)


def _hover(duration: float, rng: np.random.Generator) -> np.ndarray:
    """(N, 3) m: hovering with ~1 cm RMS slow drift plus 2 mm noise."""
    t = np.arange(0, duration, DT)
    drift = np.stack([0.014 * np.sin(2 * np.pi * t / 6.0 + ph) for ph in rng.uniform(0, 6, 3)], axis=1)
    return np.array([1.0, 0.0, 1.2]) + drift + rng.normal(0, MOCAP, (len(t), 3))


def _approach(speed: float, contact_at: float, duration: float, rng: np.random.Generator,
              direction=(1.0, 0.0, 0.0)) -> tuple[np.ndarray, np.ndarray]:
    """(t (N,), p (N, 3)): approach at ``speed`` m/s until a wall at ``contact_at`` s, then pressed
    (a little compliance: 1 mm oscillation), with lateral drift and mocap noise."""
    t = np.arange(0, duration, DT)
    d = np.asarray(direction, float) / np.linalg.norm(direction)
    along = speed * np.minimum(t, contact_at) + 0.001 * np.sin(2 * np.pi * 2 * t) * (t > contact_at)
    lateral = np.stack([0.01 * np.sin(2 * np.pi * t / 5.0), 0.008 * np.cos(2 * np.pi * t / 7.0)], axis=1)
    e1 = np.cross(d, [0, 0, 1.0]) if abs(d[2]) < 0.9 else np.array([1.0, 0, 0])
    e1 /= np.linalg.norm(e1)
    e2 = np.cross(d, e1)
    pos = along[:, None] * d + lateral[:, :1] * e1 + lateral[:, 1:] * e2
    return t, pos + rng.normal(0, MOCAP, pos.shape)


def _run(det: StallDetector, t: np.ndarray, pos: np.ndarray, pushing=True) -> np.ndarray:
    push = np.broadcast_to(np.asarray(pushing), t.shape)
    return np.array([det.update(ti, pi, bool(bi)) for ti, pi, bi in zip(t, pos, push, strict=True)])


@pytest.mark.parametrize("seed", range(5))
def test_no_contact_while_hovering(seed):
    rng = np.random.default_rng(seed)
    pos = _hover(30.0, rng)
    t = np.arange(len(pos)) * DT
    assert not _run(StallDetector(), t, pos, pushing=False).any()
    # a push commanded while the robot stays put (e.g. saturated elsewhere) is not contact either:
    # the robot was never seen moving
    assert not _run(StallDetector(direction=np.array([1.0, 0, 0])), t, pos, pushing=True).any()


@pytest.mark.parametrize("speed", [0.05, 0.1, 0.3])
@pytest.mark.parametrize("direction", [(1.0, 0.0, 0.0), (0.6, -0.8, 0.0), (0.0, 0.0, 1.0)])
@pytest.mark.parametrize("with_direction", [True, False])
def test_approach_then_contact(speed, direction, with_direction):
    rng = np.random.default_rng(int(speed * 100))
    contact_at = 4.0
    t, pos = _approach(speed, contact_at, 7.0, rng, direction)
    det = StallDetector(direction=np.array(direction) if with_direction else None)
    out = _run(det, t, pos)
    assert not out[t < contact_at].any(), "false contact during the approach"
    first = t[np.argmax(out)]
    assert out.any() and contact_at < first < contact_at + StallSettings().window + 0.35
    assert out[t > first + 0.2].all(), "contact should hold while pressed"
    assert det.contact_since == pytest.approx(first)
    assert det.travel is not None and det.travel < 0.01


def test_lateral_motion_only_matters_without_direction():
    rng = np.random.default_rng(1)
    t, pos = _approach(0.1, 2.0, 5.0, rng)
    pos[:, 1] += 0.04 * np.clip(t - 2.0, 0, None)  # still sliding sideways at 4 cm/s on the wall
    assert _run(StallDetector(direction=np.array([1.0, 0, 0])), t, pos)[t > 3.0].all()
    assert not _run(StallDetector(), t, pos)[t > 3.0].any()


def test_bouncing_is_not_contact():
    rng = np.random.default_rng(2)
    t, pos = _approach(0.1, 2.0, 5.0, rng)
    pos[t > 2.0, 0] -= 0.03 * np.abs(np.sin(3 * np.pi * t[t > 2.0]))  # 3 cm bounces at 3 Hz
    assert not _run(StallDetector(direction=np.array([1.0, 0, 0])), t, pos).any()


def test_push_end_resets_and_require_motion_off():
    rng = np.random.default_rng(3)
    t, pos = _approach(0.1, 1.0, 3.0, rng)
    det = StallDetector()
    out = _run(det, t, pos)
    assert out[-1]
    assert det.update(3.0, pos[-1], pushing=False) is False
    assert det.contact_since is None and det.travel is None
    # already touching when the push starts: only detected with require_motion=False
    still = pos[-1] + rng.normal(0, MOCAP, (100, 3))
    ts = 3.01 + np.arange(100) * DT
    assert not _run(StallDetector(), ts, still).any()
    out = _run(StallDetector(StallSettings(require_motion=False)), ts, still)
    assert out[-1] and not out[:40].any()  # needs a full window first


def test_irregular_ticks_and_time_checks():
    det = StallDetector(StallSettings(window=0.3))
    rng = np.random.default_rng(4)
    t = np.cumsum(rng.uniform(0.005, 0.03, 400))
    pos = np.zeros((400, 3))
    pos[:, 0] = 0.1 * np.minimum(t, 2.0) + rng.normal(0, MOCAP, 400)
    out = _run(det, t, pos)
    assert not out[t < 2.0].any() and out[t > 2.5].all()
    with pytest.raises(ValueError, match="backwards"):
        det.update(t[-1] - 1.0, pos[-1], True)
    with pytest.raises(ValueError):
        StallSettings(window=0)
    with pytest.raises(ValueError):
        StallDetector(direction=np.zeros(3))


def test_box_pushed_against_a_wall_in_pybullet():
    """A 1 kg box flown (no gravity) at 0.1 m/s into a wall by a force controller; position read
    at 100 Hz with 2 mm noise. Contact must be detected after the real contact, within ~a window."""
    cid = p.connect(p.DIRECT)
    try:
        p.setGravity(0, 0, 0, physicsClientId=cid)
        sub = 4
        p.setTimeStep(DT / sub, physicsClientId=cid)
        wall = p.createMultiBody(0, p.createCollisionShape(p.GEOM_BOX, halfExtents=[0.05, 1, 1],
                                                           physicsClientId=cid), -1, [1.05, 0, 1],
                                 physicsClientId=cid)
        box = p.createMultiBody(1.0, p.createCollisionShape(p.GEOM_BOX, halfExtents=[0.1, 0.1, 0.1],
                                                            physicsClientId=cid), -1, [0.6, 0, 1],
                                physicsClientId=cid)
        rng = np.random.default_rng(0)
        det = StallDetector(direction=np.array([1.0, 0.0, 0.0]))
        touched_at = detected_at = None
        for k in range(600):
            t = k * DT
            pos, _ = p.getBasePositionAndOrientation(box, physicsClientId=cid)
            vel, _ = p.getBaseVelocity(box, physicsClientId=cid)
            pushing = t >= 1.0  # hover 1 s, then push
            v_des = np.array([0.1, 0.0, 0.0]) if pushing else np.zeros(3)
            hold = np.array([0.0, 0.0, 1.0]) - np.array(pos)
            force = 8.0 * (v_des - np.array(vel)) + np.array([0.0, 20.0 * hold[1], 20.0 * hold[2]])
            force[0] = np.clip(force[0], -3.0, 3.0)
            measured = np.array(pos) + rng.normal(0, MOCAP, 3)
            if det.update(t, measured, pushing) and detected_at is None:
                detected_at = t
            if touched_at is None and p.getContactPoints(box, wall, physicsClientId=cid):
                touched_at = t
            for _ in range(sub):
                p.applyExternalForce(box, -1, force.tolist(), pos, p.WORLD_FRAME, physicsClientId=cid)
                p.stepSimulation(physicsClientId=cid)
        assert touched_at is not None and detected_at is not None
        assert touched_at < detected_at < touched_at + StallSettings().window + 0.4
    finally:
        p.disconnect(cid)
