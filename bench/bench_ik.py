"""CPU time of one arm IK solve (control/arm_ik.py), against the one-start-at-a-time solve it replaced
(each start's damped least squares run on its own, one posture's residual at a time), measured interleaved
in the same run, and whether both give the same joints to the bit.

    python bench/bench_ik.py [--repeats 7] [--targets 6]

The targets are grip poses of random arm configurations (seeded), half with a pointing direction, as
``pick`` and ``place_on_wall`` ask for them; a third of them out of reach, as pick's failing grip
heights are. CPU time (``time.process_time``).
"""

from __future__ import annotations

import argparse
import os
import statistics
import time

import numpy as np

from aerohumanoid.control import arm_ik
from aerohumanoid.control.arm_ik import ArmChain, ArmSolution, GripTarget
from aerohumanoid.control.model import build_model
from aerohumanoid.control.params import load_robot_params


def _cross_t(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """(3, N) ``np.cross(a, b).T`` for rows (N, 3), written out as the replaced solve had it."""
    out = np.empty((len(a), 3))
    out[:, 0] = a[:, 1] * b[..., 2] - a[:, 2] * b[..., 1]
    out[:, 1] = a[:, 2] * b[..., 0] - a[:, 0] * b[..., 2]
    out[:, 2] = a[:, 0] * b[..., 1] - a[:, 1] * b[..., 0]
    return out.T


class ReferenceChain(ArmChain):
    """The solve as it was before: one start after another, one posture's residual at a time."""

    def _residual(self, q: np.ndarray, torso_angle: float, goal: tuple[np.ndarray, np.ndarray, np.ndarray | None]
                  ) -> tuple[np.ndarray, np.ndarray]:
        frames, F = self.frames(q, torso_angle)
        R = F[:3, :3]
        p, c = R @ self._pad + F[:3, 3], R @ self._close_local
        axes = np.stack([Tj[:3, :3] @ z for Tj, z in zip(frames, self._axes, strict=True)])
        origins = np.stack([Tj[:3, 3] for Tj in frames])
        position, closing, pointing = goal
        e = [arm_ik.W_POSITION * (position - p), arm_ik.W_CLOSING * (closing - c)]
        J = [arm_ik.W_POSITION * _cross_t(axes, p - origins), arm_ik.W_CLOSING * _cross_t(axes, c)]
        if pointing is not None:
            a = -R[:, 2]
            e.append(arm_ik.W_POINTING * (pointing - a))
            J.append(arm_ik.W_POINTING * _cross_t(axes, a))
        return np.concatenate(e), np.vstack(J)

    def solve(self, target: GripTarget, torso_angle: float, q0: np.ndarray | None = None,
              iterations: int = 150) -> ArmSolution:
        best: tuple[float, np.ndarray] | None = None
        goal = self._goal(target)
        damping = arm_ik.DAMPING**2 * np.eye(9 if target.pointing is not None else 6)
        for q in self.starts(q0):
            q = np.clip(q.copy(), self.limits[:, 0], self.limits[:, 1])
            before = None
            for _ in range(iterations):
                e, J = self._residual(q, torso_angle, goal)
                dq = J.T @ np.linalg.solve(J @ J.T + damping, e)
                moved = np.clip(q + dq, self.limits[:, 0], self.limits[:, 1])
                step = float(np.linalg.norm(moved - q))
                swing = np.inf if before is None else float(np.linalg.norm(moved - before))
                before, q = q, moved
                if step < arm_ik.STILL or swing < arm_ik.STILL:  # still, or swinging between two postures
                    break
            cost = float(np.linalg.norm(self._residual(q, torso_angle, goal)[0]))
            if best is None or cost < best[0]:
                best = (cost, q)
        assert best is not None
        return self.solution(best[1], target, torso_angle)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=7)
    ap.add_argument("--targets", type=int, default=6)
    args = ap.parse_args()
    print(f"load average {os.getloadavg()[0]:.2f} on {os.cpu_count()} CPUs")
    model = build_model(load_robot_params())
    chains = {"now": ArmChain(model, "l"), "before": ReferenceChain(model, "l")}
    rng = np.random.default_rng(1)
    arm = chains["now"]
    targets = []
    for i in range(args.targets):
        q = rng.uniform(arm.limits[:, 0], arm.limits[:, 1]) * 0.5
        grip, closing, pointing = arm.grip(q, 0.0)
        reach = 0.2 if i % 3 == 2 else 0.01  # a third out of reach
        targets.append(GripTarget(position=tuple(grip + reach), closing=tuple(closing),
                                  pointing=tuple(pointing) if i % 2 else None))
    ms: dict[str, list[float]] = {k: [] for k in chains}
    joints: dict[str, list[dict[str, float]]] = {}
    for _ in range(args.repeats):
        for name, chain in chains.items():
            t0 = time.process_time()
            sols = [chain.solve(t, 0.0) for t in targets]
            ms[name].append((time.process_time() - t0) / len(targets) * 1e3)
            joints[name] = [s.joints for s in sols]
    now, before = (statistics.median(ms[k]) for k in ("now", "before"))
    print(f"CPU ms per solve, median of {args.repeats}: now {now:.1f}, before {before:.1f} "
          f"({before / now:.2f}x); same joints to the bit: {joints['now'] == joints['before']}")
    print(f"load average {os.getloadavg()[0]:.2f}")


if __name__ == "__main__":
    main()
