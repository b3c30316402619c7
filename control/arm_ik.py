"""Dual-arm inverse kinematics of the humanoid's 5-DoF arms, from the kinematic model (pure numpy).

Each arm is the chain torso → shoulder (pitch, y) → upper arm (roll, x) → elbow (yaw, z) → forearm
(pitch, y) → hand (pitch, y) → finger (prismatic gripper). The IK places the **grip point** — the
centre of the finger pad's inner face with the gripper open — at a target, with the finger's
closing direction along a wanted direction (into the object's side face). Five joints for three
position and two closing-axis coordinates leave the hand's turn about the closing axis free: a soft
preference for the hand's long axis (``pointing``) fixes it.

Solved by damped least squares on the stacked, weighted task errors with analytic Jacobians
(revolute joints: ∂p/∂θ = z × (p − o), ∂d/∂θ = z × d), joint limits enforced by clipping, from a few
starting postures; the best solution is kept. All frames are the base (CoG) frame unless said
otherwise; the torso's clutch angle is given, not solved for.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

from aerohumanoid.control.model import RobotModel, transform

ARM_JOINTS: tuple[str, ...] = ("shoulder", "upper_arm", "elbow", "forearm", "hand")
"""Joint names of one arm, without the side prefix, base to hand."""
FINGER_PAD = 0.003
"""m, half thickness of the finger pad across the closing direction (model: 6 mm finger)."""
FINGER_PAD_DEPTH = 0.01
"""m, pad centre below the finger's joint frame along the hand's long axis (model finger shape)."""
W_POSITION = 1.0
"""weight of the grip point's position error (m)."""
W_CLOSING = 0.05
"""weight of the closing-direction error (unit-vector difference ≈ rad): 5° ≈ 4 mm."""
W_POINTING = 0.01
"""weight of the soft hand-pointing preference."""
DAMPING = 0.01
"""damped-least-squares λ."""
STILL = 1e-7
"""rad, a start whose posture moves less than this in a step, or comes back to within this of where it
was two steps before, has stopped (:meth:`ArmChain.solve`)."""


@dataclass(frozen=True)
class GripTarget:
    """Where one hand should grip, in the base (CoG) frame."""

    position: np.ndarray
    """(3,) m, grip point: the open finger pad's inner face centre."""
    closing: np.ndarray
    """(3,) unit direction in which the finger closes (into the object's side face)."""
    pointing: np.ndarray | None = None
    """(3,) preferred direction of the hand's long axis (hand −z), soft; None: no preference."""


@dataclass(frozen=True)
class ArmSolution:
    """One arm's IK result."""

    joints: dict[str, float]
    """rad, the arm's five joints by full name (e.g. ``l_shoulder``)."""
    position_error: float
    """m, grip point to target."""
    closing_error: float
    """rad, angle between the finger's closing direction and the wanted one."""

    def ok(self, position_tol: float = 0.005, closing_tol: float = np.radians(10.0)) -> bool:
        return self.position_error <= position_tol and self.closing_error <= closing_tol


@dataclass(frozen=True)
class DualArmSolution:
    left: ArmSolution
    right: ArmSolution

    @property
    def joints(self) -> dict[str, float]:
        """rad, all ten arm joints."""
        return {**self.left.joints, **self.right.joints}

    @property
    def position_error(self) -> float:
        """m, the worse of the two grip points."""
        return max(self.left.position_error, self.right.position_error)

    @property
    def closing_error(self) -> float:
        return max(self.left.closing_error, self.right.closing_error)

    def ok(self, position_tol: float = 0.005, closing_tol: float = np.radians(10.0)) -> bool:
        return self.left.ok(position_tol, closing_tol) and self.right.ok(position_tol, closing_tol)


_EYE3 = np.eye(3)
_WEIGHTS = np.array([[W_POSITION], [W_CLOSING], [W_POINTING]])
"""(3, 1) the tasks' weights, in their rows' order, for (…, task, 3) arrays."""


def _cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """``np.cross(a, b)`` over the last axis of (…, 3) arrays (broadcast), with the same products and
    differences, without np.cross's axis handling (most of its cost at these sizes), written in place."""
    a0, a1, a2 = a[..., 0], a[..., 1], a[..., 2]
    b0, b1, b2 = b[..., 0], b[..., 1], b[..., 2]
    out = np.empty(np.broadcast_shapes(a.shape, b.shape))
    out[..., 0] = a1 * b2 - a2 * b1
    out[..., 1] = a2 * b0 - a0 * b2
    out[..., 2] = a0 * b1 - a1 * b0
    return out


def _norms(x: np.ndarray) -> np.ndarray:
    """(n,) the rows' Euclidean norms of real (n, m) ``x``: ``np.linalg.norm(x, axis=1)``'s sum, in its
    order, without its argument handling."""
    return np.sqrt(np.add.reduce(x * x, axis=1))


class ArmChain:
    """One arm's kinematic chain read from the model; FK and Jacobians of its grip point."""

    def __init__(self, model: RobotModel, side: str) -> None:
        if side not in ("l", "r"):
            raise ValueError(f"side must be 'l' or 'r', got {side!r}")
        self.side = side
        self.sign = 1.0 if side == "l" else -1.0
        self.names = [f"{side}_{j}" for j in ARM_JOINTS]
        links = model.links
        self._torso = links[model.index["torso"]]
        self._links = [links[model.index[n]] for n in self.names]
        self._finger = links[model.index[f"{side}_finger"]]
        self.limits = np.array([lk.limits for lk in self._links])
        # the pad's inner face centre, finger frame; the finger closes along its joint axis
        close = np.asarray(self._finger.axis, float)
        self._pad = close * FINGER_PAD + np.array([0.0, 0.0, -FINGER_PAD_DEPTH])
        self._close_local = close
        axes = self._axes = np.array([lk.axis for lk in self._links], float)
        """(5, 3) the joints' axes, each in its link's frame."""
        x, y, z = axes.T
        zero = np.zeros(5)
        self._skew = np.stack([np.stack([zero, -z, y], 1), np.stack([z, zero, -x], 1), np.stack([-y, x, zero], 1)], 1)
        """(5, 3, 3) each joint axis's cross-product matrix [k]×."""
        self._outer = axes[:, :, None] * axes[:, None, :]
        """(5, 3, 3) each joint axis's k kᵀ."""
        self._origins = np.array([lk.origin for lk in self._links], float)
        self._finger_local = transform((0.0, 0.0, 1.0), 0.0, self._finger.origin)  # gripper open
        self.reach = float(sum(np.linalg.norm(lk.origin) for lk in self._links[1:])
                           + np.linalg.norm(np.asarray(self._finger.origin, float) + self._pad))
        """m, no posture puts the grip point farther than this from the shoulder joint (the links' lengths
        from it to the grip point, summed: the triangle inequality)."""

    def beyond_reach(self, target: GripTarget, torso_angle: float) -> float:
        """m, how much farther ``target``'s grip point is from the shoulder joint than :attr:`reach`: a
        lower bound of any solution's position error (≤ 0: it may be reachable)."""
        shoulder = self.frames(np.zeros(5), torso_angle)[0][0][:3, 3]  # the first joint turns about it
        return float(np.linalg.norm(np.asarray(target.position, float) - shoulder)) - self.reach

    def names_of(self, q: Mapping[str, float]) -> np.ndarray:
        """(5,) rad, this arm's joints from a joint dict (missing: 0)."""
        return np.array([float(q.get(n, 0.0)) for n in self.names])

    def frames(self, q: np.ndarray, torso_angle: float) -> tuple[list[np.ndarray], np.ndarray]:
        """(joint frames (4, 4) ×5, finger frame (4, 4)) in the base frame, gripper open."""
        T = transform(self._torso.axis, torso_angle, self._torso.origin)
        out = []
        for lk, angle in zip(self._links, q.tolist(), strict=True):
            T = T @ transform(lk.axis, angle, lk.origin)
            out.append(T)
        return out, T @ self._finger_local

    def grip(self, q: np.ndarray, torso_angle: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(grip point (3,) m, closing direction (3,), hand long axis (3,)) in the base frame."""
        _, F = self.frames(q, torso_angle)
        R = F[:3, :3]
        return F[:3, :3] @ self._pad + F[:3, 3], R @ self._close_local, -R[:, 2]

    @staticmethod
    def _goal(target: GripTarget) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
        ct = np.asarray(target.closing, float)
        at = None if target.pointing is None else np.asarray(target.pointing, float)
        return (np.asarray(target.position, float), ct / np.linalg.norm(ct),
                None if at is None else at / np.linalg.norm(at))

    def _frames_batch(self, Q: np.ndarray, torso_angle: float,  # noqa: N803
                      base: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
        """(joint frames (n, 5, 4, 4), finger frames (n, 4, 4)) of n postures ``Q`` (n, 5) at once: every
        link's rotation in one Rodrigues pass (c I + s [k]× + (1 − c) k kᵀ, which rounds as
        :func:`~aerohumanoid.control.model.transform` does), then the chain's five products. ``base``:
        the torso's frame at ``torso_angle``, if the caller has it already."""
        c, s_ = np.cos(Q)[:, :, None, None], np.sin(Q)[:, :, None, None]
        local = np.zeros((len(Q), 5, 4, 4))
        local[:, :, :3, :3] = c * _EYE3 + s_ * self._skew + (1.0 - c) * self._outer
        local[:, :, :3, 3] = self._origins
        local[:, :, 3, 3] = 1.0
        out = np.empty_like(local)
        T = self._base(torso_angle) if base is None else base
        for j in range(5):
            T = out[:, j] = T @ local[:, j]
        return out, T @ self._finger_local

    def _base(self, torso_angle: float) -> np.ndarray:
        """(4, 4) the torso's frame (the chain's first) at ``torso_angle``."""
        return transform(self._torso.axis, torso_angle, self._torso.origin)

    def _residual_batch(self, Q: np.ndarray, torso_angle: float,  # noqa: N803
                        goal: tuple[np.ndarray, np.ndarray, np.ndarray | None],
                        base: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
        """(weighted task errors (n, m), their Jacobians (n, m, 5)) of n postures ``Q`` (n, 5) for ``goal`` =
        (position, unit closing, unit pointing or None); ``base`` as for :meth:`_frames_batch`. The tasks'
        rows, each task's three in one array: position, closing, then pointing; every Jacobian column is
        a joint axis crossed with the task's lever (grip point − joint origin) or direction, all of them
        in one cross product."""
        frames, F = self._frames_batch(Q, torso_angle, base)
        R = F[:, :3, :3]
        p = R @ self._pad + F[:, :3, 3]  # (n, 3)
        c = R @ self._close_local
        axes = np.einsum("njab,jb->nja", frames[:, :, :3, :3], self._axes)  # (n, 5, 3) joint axes
        position, closing, pointing = goal
        n, k = len(Q), 2 if pointing is None else 3
        e = np.empty((n, k, 3))
        lever = np.empty((n, 5, k, 3))  # per joint and task: what the joint axis is crossed with
        e[:, 0] = W_POSITION * (position - p)
        e[:, 1] = W_CLOSING * (closing - c)
        lever[:, :, 0] = p[:, None, :] - frames[:, :, :3, 3]
        lever[:, :, 1] = c[:, None, :]
        if pointing is not None:
            a = -R[:, :, 2]
            e[:, 2] = W_POINTING * (pointing - a)
            lever[:, :, 2] = a[:, None, :]
        J = _cross(axes[:, :, None, :], lever) * _WEIGHTS[:k]  # (n, 5, k, 3): joint by task row
        return e.reshape(n, 3 * k), J.reshape(n, 5, 3 * k).transpose(0, 2, 1)

    def solve(self, target: GripTarget, torso_angle: float, q0: np.ndarray | None = None,
              iterations: int = 150) -> ArmSolution:
        """The joints (within limits) that best place the grip point at ``target``: damped least squares
        from each start posture, all starts stepped together (one numpy pass per iteration), the lowest
        residual kept (the first of equals). Each start stops on its own, before ``iterations``, once
        its step, as the limits clip it, is below :data:`STILL` (a start pressed against a limit stops
        there), or once it is back within :data:`STILL` of where it was two steps before: beyond reach,
        with a joint at its limit, the step swings the arm to and fro between two postures for good."""
        goal = self._goal(target)
        damping = DAMPING**2 * np.eye(9 if target.pointing is not None else 6)
        lo, hi = self.limits[:, 0], self.limits[:, 1]
        base = self._base(torso_angle)
        Q = np.clip(np.array(self.starts(q0)), lo, hi)  # noqa: N806
        before = np.full_like(Q, np.nan)  # each start's posture a step before its last (none yet)
        active = np.arange(len(Q))
        for _ in range(iterations):
            now = Q[active]
            e, J = self._residual_batch(now, torso_angle, goal, base)
            Jt = J.transpose(0, 2, 1)
            dq = (Jt @ np.linalg.solve(J @ Jt + damping, e[:, :, None]))[:, :, 0]
            moved = np.clip(now + dq, lo, hi)
            step = _norms(moved - now)  # as clipped: a start pinned at a limit stops
            swing = _norms(moved - before[active])  # NaN at first: not back
            before[active] = now
            Q[active] = moved
            active = active[(step >= STILL) & ~(swing < STILL)]
            if not len(active):
                break
        costs = _norms(self._residual_batch(Q, torso_angle, goal, base)[0])
        return self.solution(Q[int(np.argmin(costs))], target, torso_angle)

    @staticmethod
    def starts(q0: np.ndarray | None) -> list[np.ndarray]:
        """The solve's start postures: ``q0`` (None: zero), then arm down, arm forward, arm forward-down
        (shoulder pitch negative swings the arm forward)."""
        return [np.zeros(5) if q0 is None else np.asarray(q0, float), np.array([-0.3, 0.0, 0.0, -0.6, 0.0]),
                np.array([-1.6, 0.0, 0.0, -0.2, 0.0]), np.array([-1.0, 0.0, 0.0, -0.8, -0.3])]

    def solution(self, q: np.ndarray, target: GripTarget, torso_angle: float) -> ArmSolution:
        """Joints ``q`` (5,) rad as an :class:`ArmSolution` for ``target``, with their errors."""
        p, c, _ = self.grip(q, torso_angle)
        ct = np.asarray(target.closing, float) / np.linalg.norm(target.closing)
        return ArmSolution(
            joints={n: float(v) for n, v in zip(self.names, q, strict=True)},
            position_error=float(np.linalg.norm(np.asarray(target.position, float) - p)),
            closing_error=float(np.arccos(np.clip(c @ ct, -1.0, 1.0))),
        )


class DualArmIK:
    """Both arms of a model: :meth:`solve` places each grip point at its target."""

    def __init__(self, model: RobotModel) -> None:
        self.left = ArmChain(model, "l")
        self.right = ArmChain(model, "r")

    def solve(self, left: GripTarget, right: GripTarget, torso_angle: float,
              q0: Mapping[str, float] | None = None) -> DualArmSolution:
        """Both arms' joints; ``q0`` (joint dict, rad) seeds the search (e.g. the measured joints)."""
        q0 = q0 or {}
        return DualArmSolution(self.left.solve(left, torso_angle, self.left.names_of(q0) if q0 else None),
                               self.right.solve(right, torso_angle, self.right.names_of(q0) if q0 else None))

    def beyond_reach(self, left: GripTarget, right: GripTarget, torso_angle: float) -> float:
        """m, the larger of the two arms' :meth:`ArmChain.beyond_reach`: a lower bound of a dual solution's
        ``position_error``."""
        return max(self.left.beyond_reach(left, torso_angle), self.right.beyond_reach(right, torso_angle))

    def grips(self, q: Mapping[str, float], torso_angle: float) -> tuple[np.ndarray, np.ndarray]:
        """(left, right) grip points (3,) m, base frame, for joints ``q``."""
        return (self.left.grip(self.left.names_of(q), torso_angle)[0],
                self.right.grip(self.right.names_of(q), torso_angle)[0])


__all__ = ["ARM_JOINTS", "ArmChain", "ArmSolution", "DualArmIK", "DualArmSolution", "GripTarget"]
