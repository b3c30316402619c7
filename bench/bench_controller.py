"""Cost of one flight-control tick (FlightController.update, allocation included), in µs.

    python bench/bench_controller.py [--n 20000]

Cases: hover (allocation feasible, the fast path), a manoeuvre (large but feasible wrench) and a
saturated tick (prioritised desaturation through all four groups). Prints the allocator alone too.
"""

from __future__ import annotations

import argparse
import statistics
import time
from collections.abc import Callable

import numpy as np

from aerohumanoid.control.allocation import Allocator
from aerohumanoid.control.flight import FlightController
from aerohumanoid.control.params import load_robot_params
from aerohumanoid.control.types import FlightMode, FlightSetpoint

INERTIA = np.diag([0.06, 0.05, 0.09])


def per_call_us(fn: Callable[[], object], n: int, repeats: int = 5) -> tuple[float, float]:
    """(best, median) µs per call over ``repeats`` runs of ``n`` calls."""
    for _ in range(min(n, 1000)):
        fn()
    runs = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        for _ in range(n):
            fn()
        runs.append((time.perf_counter() - t0) / n * 1e6)
    return min(runs), statistics.median(runs)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=20000, help="calls per run")
    args = ap.parse_args()
    params = load_robot_params()
    ctrl = FlightController(params, INERTIA)
    alloc = Allocator(params.flight_unit)
    z = np.zeros(3)
    sp = FlightSetpoint(mode=FlightMode.POSE, position=np.array([0.0, 0.0, 1.0]))
    cases: dict[str, tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]] = {
        "hover": (np.array([0.001, -0.002, 0.999]), z, np.array([0.002, -0.001, 0.003]), z),
        "manoeuvre": (np.array([-0.3, 0.2, 0.8]), np.array([0.2, 0.1, 0.0]), np.array([0.05, -0.04, 0.2]),
                      np.array([0.1, -0.1, 0.3])),
        "saturated": (np.array([0.0, 0.0, 1.0]), z, np.array([0.0, 0.0, -0.05]), np.array([0.0, 0.0, -60.0])),
    }
    # Each timed call starts from reset integrators, so every call is the same case (left running, the
    # integrators would drift the manoeuvre into saturation); reset's own cost is subtracted.
    reset_us, _ = per_call_us(ctrl.reset, args.n)
    print(f"FlightController.update (incl. allocation), {args.n} calls x 5 runs, one core:")
    for name, (pos, vel, rpy, omega) in cases.items():
        def tick(pos: np.ndarray = pos, vel: np.ndarray = vel, rpy: np.ndarray = rpy,
                 omega: np.ndarray = omega) -> object:
            ctrl.reset()
            return ctrl.update(0.0, pos, vel, rpy, omega, sp)

        cmd = tick()
        best, med = per_call_us(tick, args.n)
        print(f"  {name:10s} saturated={cmd.saturated!s:5s}  best {best - reset_us:6.1f} µs   "
              f"median {med - reset_us:6.1f} µs")
    weight = params.weight
    wrenches = {
        "feasible": [2.0, -1.0, weight, 0.3, -0.2, 0.1],
        "saturated": [3.0, 2.0, 1.45 * weight, 0.3, -0.2, 3.0],
    }
    print("Allocator.allocate_floats (plain floats) / allocate (numpy in and out):")
    for name, w in wrenches.items():
        wa = np.array(w)
        b1, _ = per_call_us(lambda w=w: alloc.allocate_floats(w), args.n)
        b2, _ = per_call_us(lambda wa=wa: alloc.allocate(wa), args.n)
        print(f"  {name:10s} floats {b1:5.1f} µs   numpy {b2:5.1f} µs")
    q_inv = alloc.Q_inv
    wa = np.array(wrenches["feasible"])
    b3, _ = per_call_us(lambda: q_inv @ wa, args.n)
    print(f"  (for scale: one numpy 6x6 @ 6 product costs {b3:.1f} µs)")


if __name__ == "__main__":
    main()
