"""Flight-unit orientation design (paper II-D, eq. 7-12): control/design.py and ``mission design``.

The exact interval method is checked three ways: against closed forms where the problem has them,
point by point against the constraints themselves (membership of tau_y values and of random actuator
inputs), and against the paper's exhaustive search over actuator inputs on random geometries and
limits, with the search's accuracy bounded as argued in ``test_exhaustive_*``.
"""

from __future__ import annotations

import argparse
import json
import math
from pathlib import Path

import numpy as np
import pytest
import yaml

from aerohumanoid.control import design as D
from aerohumanoid.control.allocation import thrust_and_angle
from aerohumanoid.control.params import DEFAULT_ROBOT_FILE, GRAVITY, FlightUnitParams, load_robot_params
from aerohumanoid.mission import design_cli
from aerohumanoid.mission.cli import main


def paper_eq3(l: float, d_f: float, d_r: float, h: float) -> np.ndarray:
    """The paper's Q (eq. 2) typed in from the paper, independent of control/allocation.py."""
    return np.array([
        [0, 1, 0, 1, 0, 0],
        [0, 0, 0, 0, 0, 1],
        [1, 0, 1, 0, 1, 0],
        [l, 0, -l, 0, 0, -h],
        [-d_f, h, -d_f, h, d_r, 0],
        [0, -l, 0, l, 0, -d_r],
    ], dtype=float)


FLIGHT_UNIT = load_robot_params().flight_unit
"""The project's flight unit (control/robot.yaml): geometry and limits in one model."""


def limits(lmin: float, lmax: float, amin: float, amax: float, base: FlightUnitParams = FLIGHT_UNIT,
           **geometry: float) -> FlightUnitParams:
    """``base`` with thrust limits ``lmin``, ``lmax`` N, angle limits ``amin``, ``amax`` rad and any
    ``geometry`` (l, d_f, d_r, h m) changed, checked as robot.yaml is."""
    return base.with_overrides({"thrust_min": lmin, "thrust_max": lmax, "alpha_min": amin, "alpha_max": amax,
                                **geometry})


PAPER_LIMITS = limits(0.0, 18.0, -3 * math.pi / 4, 3 * math.pi / 4)
"""The paper's limits (0..18 N, ±135°) on the project's geometry."""


@pytest.fixture(scope="module")
def project() -> D.DesignProblem:
    return D.DesignProblem.from_params(load_robot_params())


def random_problem(rng: np.random.Generator, kind: str) -> D.DesignProblem:
    """A random geometry, mass and limits. ``kind``: 'convex' (thrust_min 0, angle range <= pi, so
    every rotor's force set is convex), 'reflex' (angle range in (pi, 2 pi)), 'annulus' (thrust_min
    > 0) or 'any' (a mix, angle limits up to ±pi)."""
    g = dict(l=rng.uniform(0.05, 0.4), d_f=rng.uniform(0.05, 0.5), d_r=rng.uniform(0.05, 0.5),
             h=rng.uniform(-0.2, 0.3))
    lmax = rng.uniform(5.0, 25.0)
    if kind == "any":
        kind = str(rng.choice(["convex", "reflex", "annulus", "wide"]))
    lmin = rng.uniform(0.05, 0.4) * lmax if kind == "annulus" else 0.0
    if kind == "convex":
        half, off = rng.uniform(0.2, math.pi / 2), rng.uniform(-0.3, 0.3)
        amin, amax = -half + off * half, half + off * half
    elif kind == "wide":
        amin, amax = -rng.uniform(0.5, 1.0) * math.pi, rng.uniform(0.5, 1.0) * math.pi
    else:
        amin, amax = -rng.uniform(0.55, 0.8) * math.pi, rng.uniform(0.55, 0.8) * math.pi
    mass = rng.uniform(0.3, 2.2) * lmax / GRAVITY
    return D.DesignProblem(limits(lmin, lmax, amin, amax, **g), mass)


def ends(Q: np.ndarray, w: np.ndarray, fu: FlightUnitParams) -> tuple[float, float] | None:
    s = D.feasible_set(Q, w, fu)
    return (s[0].lo, s[-1].hi) if s else None


def contains(intervals: tuple[D.Interval, ...], t: float, tol: float = 1e-9) -> bool:
    return any(iv.lo - tol <= t <= iv.hi + tol for iv in intervals)


# ------------------------------------------------------------------------------------------- Q


@pytest.mark.parametrize("seed", range(8))
def test_wrench_matrix_is_eq3_and_its_determinant(seed: int) -> None:
    rng = np.random.default_rng(seed)
    l, d_f, d_r, h = rng.uniform(0.05, 0.5, 4) * np.array([1, 1, 1, rng.choice([-1, 1])])
    Q = D.wrench_matrix(l, d_f, d_r, h)
    np.testing.assert_allclose(Q, paper_eq3(l, d_f, d_r, h), atol=1e-15)
    fu = FLIGHT_UNIT.with_overrides({"l": l, "d_f": d_f, "d_r": d_r, "h": h})
    np.testing.assert_array_equal(D.DesignProblem(fu, 1.0).wrench_matrix(), Q)
    assert np.linalg.det(Q) == pytest.approx(-4 * l**2 * (d_f + d_r), rel=1e-9)
    # eq. 2 from first principles: tau = r_i x f_i, rotors 1, 2 push (par, 0, perp), rotor 3 (0, par, perp)
    lam = rng.normal(size=6)
    r = np.array([[d_f, l, h], [d_f, -l, h], [-d_r, 0, h]])
    f = np.array([[lam[1], 0, lam[0]], [lam[3], 0, lam[2]], [0, lam[5], lam[4]]])
    np.testing.assert_allclose(Q @ lam, np.concatenate([f.sum(0), np.cross(r, f).sum(0)]), atol=1e-12)


# --------------------------------------------------------------------------- closed-form checks


def test_project_geometry_closed_form(project: D.DesignProblem) -> None:
    """With Q's structure, fy = tau_z = tau_x = 0 force l3_par = 0 and rotors 1, 2 to share the load,
    so l3_perp = (d_f Mg cos θ + h Mg sin θ + tau_y) / (d_f + d_r): the rear rotor's thrust range alone
    spans a tau_y width (d_f + d_r)(lambda_max - lambda_min), whatever θ."""
    g = lim = project.flight_unit
    W = project.weight
    D_ = g.d_f + g.d_r
    for theta in np.linspace(-1.4, 1.4, 15):
        s = D.feasible_pitch_torque(project, float(theta))
        A = W * (g.d_f * math.cos(theta) + g.h * math.sin(theta))
        assert len(s.intervals) == 1
        assert s.tau_min == pytest.approx(D_ * lim.thrust_min - A, abs=1e-9)
        assert s.tau_max == pytest.approx(D_ * lim.thrust_max - A, abs=1e-9)
        assert s.min_binding == (D.Binding(3, "thrust_min"),)
        assert s.max_binding == (D.Binding(3, "thrust_max"),)
    s0 = D.feasible_pitch_torque(project, 0.0)
    assert s0.tau_min == pytest.approx(-g.d_f * W) and s0.tau_max == pytest.approx(D_ * 18.0 - g.d_f * W)


def test_angle_convention(project: D.DesignProblem) -> None:
    """Nose down (θ > 0) needs thrust toward -x: rotors 1, 2 tilt to negative alpha; rotor 3 stays at 0."""
    lam = np.linalg.solve(project.wrench_matrix(), project.wrench(0.4))
    thrust, alpha = thrust_and_angle(lam)
    assert alpha[0] < 0 and alpha[1] < 0 and alpha[2] == pytest.approx(0.0)
    assert thrust.sum() > project.weight * math.cos(0.4)


def test_reflex_wedge_lets_front_rotors_point_below_horizontal(project: D.DesignProblem) -> None:
    """With alpha up to 3π/4 rotors 1, 2 may push downward (l_perp < 0) down to l_perp = -|l_par|;
    with a large thrust_max that, not rotor 3, sets max tau_y = B + 2 (d_f + d_r)|l_par|."""
    p = D.DesignProblem(limits(0.0, 40.0, -3 * math.pi / 4, 3 * math.pi / 4), project.mass)
    g, W, theta = p.flight_unit, p.weight, 0.1
    s = D.feasible_pitch_torque(p, theta)
    D_ = g.d_f + g.d_r
    B = W * (g.d_r * math.cos(theta) - g.h * math.sin(theta))
    assert s.tau_max == pytest.approx(B + D_ * W * abs(math.sin(theta)), abs=1e-9)
    assert s.max_binding == (D.Binding(1, "alpha_min"), D.Binding(2, "alpha_min"))
    # a convex 90° limit forbids it: then the front rotors' zero thrust binds, at tau_y = B
    convex = D.DesignProblem(limits(0.0, 40.0, -math.pi / 2, math.pi / 2), p.mass)
    s90 = D.feasible_pitch_torque(convex, theta)
    assert s90.tau_max == pytest.approx(B, abs=1e-9)
    assert {b.rotor for b in s90.max_binding} == {1, 2}


def test_union_of_intervals_with_reversible_rotors(project: D.DesignProblem) -> None:
    """No angle limit and thrust_min > 0: every rotor's l_perp is in ±[lmin, lmax], so tau_y is a
    union of intervals; compare with the intersection computed by hand."""
    lmin, lmax = 4.0, 30.0
    p = D.DesignProblem(limits(lmin, lmax, -math.pi, math.pi), project.mass)
    g, W, theta = p.flight_unit, p.weight, 0.0
    D_ = g.d_f + g.d_r
    A = W * g.d_f  # l3_perp = (A + tau) / D
    B = W * g.d_r  # l1_perp = l2_perp = (B - tau) / (2 D)
    r3 = [(-A + D_ * lmin, -A + D_ * lmax), (-A - D_ * lmax, -A - D_ * lmin)]
    r12 = [(B - 2 * D_ * lmax, B - 2 * D_ * lmin), (B + 2 * D_ * lmin, B + 2 * D_ * lmax)]
    want = sorted((max(a[0], b[0]), min(a[1], b[1])) for a in r3 for b in r12 if max(a[0], b[0]) <= min(a[1], b[1]))
    s = D.feasible_pitch_torque(p, theta)
    assert len(want) >= 2, "the case must have a gap"
    assert [e for iv in s.intervals for e in (iv.lo, iv.hi)] == pytest.approx([e for iv in want for e in iv], abs=1e-9)
    assert s.width == pytest.approx(want[-1][1] - want[0][0])
    assert s.measure < s.width


# --------------------------------------------------------------------- membership, point by point


@pytest.mark.parametrize("seed", range(40))
def test_exact_set_is_the_set_of_feasible_tau(seed: int) -> None:
    """For general wrenches (all six components random), tau_y is in the exact set iff Q^-1 w meets
    every rotor's limits; checked on a fine tau grid away (> 1e-6 N·m) from the interval ends."""
    rng = np.random.default_rng(100 + seed)
    p = random_problem(rng, "any")
    Q = p.wrench_matrix()
    w = p.wrench(rng.uniform(-math.pi / 2, math.pi / 2)) + np.r_[rng.normal(0, 1, 4), 0, rng.normal(0, 0.2)]
    w[4] = 0.0
    s = D.feasible_set(Q, w, p.flight_unit)
    ends_ = [e for iv in s for e in (iv.lo, iv.hi)]
    Qinv = np.linalg.inv(Q)
    for t in np.linspace(-30, 30, 1201):
        if ends_ and min(abs(t - e) for e in ends_) < 1e-6:
            continue
        wt = w.copy()
        wt[4] = t
        assert contains(s, t, 0.0) == D.input_feasible(Qinv @ wt, p.flight_unit, tol=1e-12), (t, s)


@pytest.mark.parametrize("seed", range(20))
def test_random_actuator_inputs_lie_in_the_exact_set(seed: int) -> None:
    rng = np.random.default_rng(200 + seed)
    p = random_problem(rng, "any")
    Q, lim = p.wrench_matrix(), p.flight_unit
    for _ in range(20):
        thrust = rng.uniform(lim.thrust_min, lim.thrust_max, 3)
        alpha = rng.uniform(lim.alpha_min, lim.alpha_max, 3)
        lam = np.column_stack([thrust * np.cos(alpha), thrust * np.sin(alpha)]).ravel()
        w = Q @ lam
        assert contains(D.feasible_set(Q, w, lim), float(w[4]), 1e-9)


# ------------------------------------------------------------------------ the paper's exhaustive search


@pytest.mark.parametrize("seed", range(6))
def test_slab_search_is_the_brute_force(seed: int) -> None:
    rng = np.random.default_rng(300 + seed)
    p = random_problem(rng, "any")
    S = D.ExhaustiveSearch(p.wrench_matrix(), p.flight_unit, 7, 15)
    for theta in rng.uniform(-1.5, 1.5, 3):
        r = S.run(p.wrench(theta))
        assert (r.tau_min, r.tau_max, r.accepted) == S.brute_force(p.wrench(theta))


@pytest.mark.parametrize("seed", range(16))
def test_exhaustive_inner_side_and_density(seed: int) -> None:
    """Proved for any limits: every feasible input's nearest grid input is within ``force_error`` N
    per rotor, so its wrench is within the default ``tol`` and it is accepted, with tau_y within
    ``resolution``. Hence every point of the exact set has an accepted tau_y within ``resolution``
    (so do its ends), and every accepted extreme is a genuine input that holds its own wrench exactly."""
    rng = np.random.default_rng(400 + seed)
    p = random_problem(rng, "any")
    Q = p.wrench_matrix()
    S = D.ExhaustiveSearch(Q, p.flight_unit, 13, 33)
    checked = 0
    for theta in rng.uniform(-math.pi / 2, math.pi / 2, 4):
        w = p.wrench(theta)
        exact = D.feasible_set(Q, w, p.flight_unit)
        r = S.run(w, keep_all=True)
        if not exact:
            continue
        checked += 1
        assert r.feasible
        assert r.tau_max >= exact[-1].hi - S.resolution - 1e-9
        assert r.tau_min <= exact[0].lo + S.resolution + 1e-9
        for iv in exact:
            for t in np.linspace(iv.lo, iv.hi, 7):
                assert np.min(np.abs(r.taus - t)) <= S.resolution + 1e-9
        for lam in (r.lam_min, r.lam_max):
            assert D.input_feasible(lam, p.flight_unit, 1e-9)
            wg = Q @ lam
            assert np.all(np.abs(wg - w)[S.rest] <= S.tol[S.rest])
            assert contains(D.feasible_set(Q, wg, p.flight_unit), float(wg[4]), 1e-9)
    if seed < 4:
        assert checked, "some thetas of the first cases should be feasible"


def first_order_outer_bound(Q: np.ndarray, w: np.ndarray, S: D.ExhaustiveSearch,
                            limits: FlightUnitParams) -> tuple[float, float] | None:
    """N·m, sum_j s_j tol_j for the (max, min) end, s_j its steepest one-sided slope in w_j (so a
    kink, e.g. a rotor at its zero-thrust apex, counts with its steeper side); None near infeasibility."""
    e0 = ends(Q, w, limits)
    hi = lo = 0.0
    h = 1e-6
    for j in S.rest:
        d = np.zeros(6)
        d[j] = h
        a, b = ends(Q, w + d, limits), ends(Q, w - d, limits)
        if e0 is None or a is None or b is None:
            return None
        hi += max(abs(a[1] - e0[1]), abs(b[1] - e0[1])) / h * S.tol[j]
        lo += max(abs(a[0] - e0[0]), abs(b[0] - e0[0])) / h * S.tol[j]
    return hi, lo


@pytest.mark.parametrize("seed", range(16))
def test_exhaustive_two_sided_on_convex_limits(seed: int) -> None:
    """With thrust_min = 0 and an angle range <= π each rotor's force set is convex, so the largest
    tau_y as a function of the other five wrench components, v(w), is concave (the smallest, convex).
    An accepted input holds some w + δ with |δ_j| <= tol_j, so its tau_y <= v(w + δ) <= v(w) + ∇v·δ
    <= v(w) + Σ_j |∂_j v| tol_j: the outer error is bounded by the end's sensitivity times the
    wrench tolerance, the inner one by ``resolution``. (For λ_min > 0 or wide angle ranges the set
    can jump with the wrench — a new interval appears — and no such bound holds: the search may then
    report tau_y that no input reaches; see the inner-side test for what always holds.)"""
    rng = np.random.default_rng(500 + seed)
    p = random_problem(rng, "convex")
    Q = p.wrench_matrix()
    S = D.ExhaustiveSearch(Q, p.flight_unit, 13, 33)
    for theta in rng.uniform(-1.2, 1.2, 3):
        w = p.wrench(theta)
        e = ends(Q, w, p.flight_unit)
        bound = first_order_outer_bound(Q, w, S, p.flight_unit) if e else None
        if bound is None:
            continue
        r = S.run(w)
        assert e[1] - S.resolution - 1e-9 <= r.tau_max <= e[1] + bound[0] + 1e-6
        assert e[0] - bound[1] - 1e-6 <= r.tau_min <= e[0] + S.resolution + 1e-9


def test_exhaustive_converges_on_the_project(project: D.DesignProblem) -> None:
    """On the project's geometry and the paper's limits the search's ends approach the exact ones as
    the grid is refined, within the inner resolution and the first-order outer bound."""
    Q = project.wrench_matrix()
    errors = []
    for n_thrust, n_alpha in ((7, 13), (13, 25), (19, 49)):
        S = D.ExhaustiveSearch(Q, project.flight_unit, n_thrust, n_alpha)
        worst = 0.0
        for theta in (-0.6, 0.0, 0.6):
            w = project.wrench(theta)
            lo, hi = ends(Q, w, project.flight_unit)
            r = S.run(w)
            b_hi, b_lo = first_order_outer_bound(Q, w, S, project.flight_unit)
            assert hi - S.resolution - 1e-9 <= r.tau_max <= hi + b_hi + 1e-6
            assert lo - b_lo - 1e-6 <= r.tau_min <= lo + S.resolution + 1e-9
            worst = max(worst, abs(r.tau_max - hi), abs(r.tau_min - lo))
        errors.append(worst)
    assert errors[0] > errors[1] > errors[2]


# ------------------------------------------------------------------------------------- optimum


def test_project_optimum_is_reported_flat(project: D.DesignProblem) -> None:
    d = D.optimal_orientation(project, points=181)
    assert d.feasible and d.flat
    lo, hi = d.near_optimal
    assert lo < -1.4 and hi > 1.4
    assert d.variation < 1e-9
    assert d.width == pytest.approx((project.flight_unit.d_f + project.flight_unit.d_r) * 18.0)
    mins, maxs = d.plateau_bindings()
    assert mins == ["rotor 3 at thrust_min (0 N)"] and maxs == ["rotor 3 at thrust_max (18 N)"]
    # on the flat range the tie is broken by the hover margin: the set is centred on tau_y = 0
    assert d.optimum.tau_max == pytest.approx(-d.optimum.tau_min, abs=1e-5)
    assert "flat" in d.rule


def test_peaked_width_is_not_reported_flat(project: D.DesignProblem) -> None:
    """Narrow vectoring (±30°) and strong rotors: the front pair's angle limit binds away from θ = 0."""
    p = D.DesignProblem(limits(0.0, 30.0, -math.pi / 6, math.pi / 6), project.mass)
    d = D.optimal_orientation(p, points=181)
    assert d.feasible and not d.flat
    assert d.width >= max(s.width for s in d.curve) - 1e-12
    assert d.near_optimal[1] - d.near_optimal[0] < d.flat_span
    assert abs(d.optimal_theta) < 0.2


def test_nothing_feasible_is_reported(project: D.DesignProblem) -> None:
    heavy = D.DesignProblem(PAPER_LIMITS, 3 * 18.0 / GRAVITY * 1.05)  # 5 % too heavy
    assert not D.feasible_pitch_torque(heavy, 0.0).feasible
    d = D.optimal_orientation(heavy, points=61)
    assert not d.feasible and d.optimal_theta is None
    assert any("no feasible" in n for n in d.notes)
    # the tolerance search agrees once its wrench tolerance (fz: ~7.5 N here) is below the shortfall
    too_heavy = D.DesignProblem(PAPER_LIMITS, 3 * 18.0 / GRAVITY * 1.3)
    assert not D.exhaustive_pitch_torque(too_heavy, 0.0, n_thrust=13, n_alpha=25).feasible
    # ... but a coarse search, whose tolerance exceeds it, "finds" inputs for the 5 % case: a known
    # weakness of matching within a tolerance
    assert D.exhaustive_pitch_torque(heavy, 0.0, n_thrust=7, n_alpha=13).feasible


def test_limits_are_validated() -> None:
    """The flight unit's limits are checked where they are defined (control/params.py)."""
    with pytest.raises(ValueError, match="thrust_min <= thrust_max"):
        limits(5.0, 1.0, -1.0, 1.0)
    with pytest.raises(ValueError, match="alpha_min < 0 < alpha_max"):
        limits(0.0, 1.0, 1.0, -1.0)
    with pytest.raises(ValueError, match="finite"):
        limits(0.0, math.inf, -1.0, 1.0)


# ------------------------------------------------------------------------------------------ CLI


def run_cli(argv: list[str]) -> int:
    parser = argparse.ArgumentParser(prog="mission")
    design_cli.register(parser.add_subparsers())
    args = parser.parse_args(["design", *argv])
    return args.func(args)


def test_cli_json(capsys: pytest.CaptureFixture[str], project: D.DesignProblem) -> None:
    assert run_cli(["--json", "--points", "91"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["geometry"] == {"l": 0.19, "h": 0.12, "d_f": 0.18, "d_r": 0.36}
    assert out["mass"] == pytest.approx(3.343)
    assert (out["lambda_min"], out["lambda_max"]) == (0.0, 18.0)
    assert out["alpha_max"] == pytest.approx(3 * math.pi / 4) and out["alpha_min"] == pytest.approx(-3 * math.pi / 4)
    assert len(out["curve"]) == 91
    first = out["curve"][0]
    assert {"theta", "tau_min", "tau_max"} <= set(first)
    assert first["theta"] == pytest.approx(-math.pi / 2)
    mid = out["curve"][45]
    assert mid["theta"] == pytest.approx(0.0, abs=1e-12)
    assert mid["tau_max"] - mid["tau_min"] == pytest.approx(0.54 * 18.0)
    assert mid["binding_max"] == [{"rotor": 3, "limit": "thrust_max"}]
    assert out["optimum"]["flat"] is True
    assert out["optimal_theta"] == pytest.approx(D.optimal_orientation(project, points=91).optimal_theta)
    assert set(out["clutch"]) == {"leg", "wheel", "air"} and out["feasible"] is True


def test_cli_text_and_plot(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    png = tmp_path / "torque.png"
    assert run_cli(["--plot", str(png), "--points", "61"]) == 0
    text = capsys.readouterr().out
    assert "FLAT" in text and "rotor 3 at thrust_max (18 N)" in text and "clutch" in text
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def write_robot(tmp_path: Path, **flight_unit: float) -> Path:
    data = yaml.safe_load(DEFAULT_ROBOT_FILE.read_text())
    data["flight_unit"].update(flight_unit)
    path = tmp_path / "robot.yaml"
    path.write_text(yaml.safe_dump(data))
    return path


def test_cli_infeasible_robot(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    path = write_robot(tmp_path, thrust_max=9.0)  # 27 N for a 32.8 N robot
    assert run_cli(["--robot", str(path), "--points", "31"]) == 0
    assert "NOTHING IS FEASIBLE" in capsys.readouterr().out
    assert run_cli(["--robot", str(path), "--json", "--points", "31"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["feasible"] is False and out["optimal_theta"] is None and out["lambda_max"] == 9.0


@pytest.mark.parametrize("content, message", [
    ("flight_unit:\n  mass: -1.0\n", "{f}:2:9: error: 'flight_unit.mass': Input should be greater than 0"),
    ("flight_unit:\n  mas: 1.0\n", "{f}:2:3: error: unknown parameter 'mas'; did you mean 'mass'?"),
    ("flight_unit:\n  mass: '1.0'\n", "{f}:2:9: error: 'flight_unit.mass': expected a number, got text"),
    ("[1, 2\n", "{f}:2:1: error: YAML syntax"),
    (None, "{f}:1:1: error: cannot read the file"),
])
def test_cli_bad_robot_file_is_an_error_at_its_line(tmp_path: Path, capsys: pytest.CaptureFixture[str],
                                                    content: str | None, message: str) -> None:
    path = tmp_path / "robot.yaml"
    if content is not None:
        path.write_text(content)
    for cli in (run_cli, lambda argv: main(["urdf", *argv])):
        assert cli(["--robot", str(path)]) == 2
        assert capsys.readouterr().err.startswith(message.format(f=path))


def test_cli_a_robot_file_of_a_few_keys_keeps_the_rest_of_the_packaged_one(tmp_path: Path,
                                                                         capsys: pytest.CaptureFixture[str]) -> None:
    (tmp_path / "robot.yaml").write_text("flight_unit: {thrust_max: 9.0}\n")  # 27 N for a 32.8 N robot
    assert run_cli(["--robot", str(tmp_path / "robot.yaml"), "--json", "--points", "31"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["feasible"] is False and out["lambda_max"] == 9.0


def test_cli_rejects_bad_alpha_limits(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    path = write_robot(tmp_path, alpha_min=1.0, alpha_max=-1.0)
    assert run_cli(["--robot", str(path)]) == 2
    assert "alpha_min < 0 < alpha_max" in capsys.readouterr().err
