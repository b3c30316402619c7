"""``mission design``: flight-unit orientation and clutch-angle analysis (paper II-D/E).

Prints the feasible pitch torque over the flight unit's pitch, its optimum and what binds there, then
the valid clutch angles of each locomotion mode (eq. 13) and the one chosen; ``--json`` gives the same
as data (``"clutch": {"leg"|"wheel"|"air": {"min", "max", "chosen", ...}}``, rad and m), ``--plot``
draws the paper's feasible-torque figure beside the CoG margin against the clutch angle.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path
from typing import TYPE_CHECKING, Any

import yaml
from pydantic import ValidationError

from aerohumanoid.control.clutch import (
    DEFAULT_TOE_UP,
    WHEEL_SOLE_CLEARANCE,
    WHEEL_TOLERANCE,
    ClutchChoice,
    clutch_design,
    evaluate,
)
from aerohumanoid.control.model import build_model
from aerohumanoid.control.params import DEFAULT_ROBOT_FILE, load_robot_params
from aerohumanoid.mission.argtypes import real_number, whole_number
from aerohumanoid.mission.outputs import check_outputs

if TYPE_CHECKING:  # control.design imports scipy.optimize (~0.5 s): only `mission design` needs it
    from aerohumanoid.control.design import OrientationDesign, PitchTorqueSet

THETA_RANGE = (-math.pi / 2, math.pi / 2)
"""rad: from nose straight up to nose straight down; beyond it the problem repeats mirrored."""
CLUTCH_NOTE = ("clutch angle = torso pitch - flight-unit pitch (paper II-E, eq. 13), valid where the whole "
               "robot's CoG projects into the support: the feet's hull (leg, air; feet level) or the wheel-"
               "contact segment within a tolerance (wheel: the transform behaviour's IK posture, toes up, "
               "axles under the CoG, soles clear, reachable by its leg -> wheel path); chosen = largest "
               "margin (wheel: smallest of the CoG's distance to the segment's ends, the clearance beyond "
               "its minimum and the legs' joint-limit room). The transform behaviour uses these angles; "
               "the paper used 25 deg (air, leg) and 35 deg (wheel) for its robot")
Paper = dict[str, tuple[float, bool, float]]
"""mode -> (the paper's clutch angle rad (robot.yaml ``clutch.angle_*``), valid in this model, margin m)."""
Clutch = dict[str, ClutchChoice]
"""mode name ('leg', 'wheel', 'air') -> its clutch design."""


MAX_POINTS = 3601
"""Grid points at most, of --points and --clutch-points (0.05 deg apart over 180 deg): the clutch grid
costs about a millisecond a point, so 3601 take a few seconds; 10^8 would take days."""
_points = whole_number(3, MAX_POINTS)


def _finite(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a number: {text!r}") from None
    if not math.isfinite(value):
        raise argparse.ArgumentTypeError(f"must be finite, got {text!r}")
    return value


_pitch = real_number(THETA_RANGE[0], THETA_RANGE[1], f"must be between {THETA_RANGE[0]:.6f} and "
                     f"{THETA_RANGE[1]:.6f} rad (-pi/2 to pi/2)")
"""--theta-fu: a flight-unit pitch within THETA_RANGE (rad), the range the orientation design spans."""


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add ``design`` to the ``mission`` command's subparsers; sets ``func(args) -> int``."""
    p = subparsers.add_parser(
        "design", help="flight-unit orientation and clutch-angle analysis (paper II-D/E)",
        description="Feasible pitch torque tau_y of the flight unit against its pitch theta (paper "
                    "eq. 7-12), computed exactly, and the theta that maximises max tau_y - min tau_y.")
    p.add_argument("--json", action="store_true", help="print the analysis as JSON (SI units)")
    p.add_argument("--plot", metavar="PNG", help="write the feasible-torque figure to PNG")
    p.add_argument("--robot", metavar="PARAMS",
                   help="robot parameter YAML: keys of control/robot.yaml replacing the packaged values")
    p.add_argument("--points", type=_points, default=361,
                   help=f"theta grid points over [-pi/2, pi/2], 3 to {MAX_POINTS} (default 361)")
    p.add_argument("--flat-tol", type=_finite, default=1e-3,
                   help="relative width tolerance under which the curve counts as flat (default 0.001)")
    p.add_argument("--theta-fu", type=_pitch, default=0.0, metavar="RAD",
                   help="flight-unit pitch for the clutch analysis, within [-pi/2, pi/2] (default 0: level, "
                        "the paper's optimum)")
    p.add_argument("--wheel-toe-up", type=_finite, default=DEFAULT_TOE_UP, metavar="RAD",
                   help=f"toe-up pitch of the feet in wheel mode (default {DEFAULT_TOE_UP:.4f} = "
                        f"{math.degrees(DEFAULT_TOE_UP):.1f} deg, the transform behaviour's)")
    p.add_argument("--wheel-tol", type=_finite, default=WHEEL_TOLERANCE, metavar="M",
                   help=f"CoG band around the wheel-contact segment (default {WHEEL_TOLERANCE} m)")
    p.add_argument("--clutch-points", type=_points, default=361,
                   help=f"clutch-angle grid points over the clutch's range, 3 to {MAX_POINTS} (default 361)")
    p.set_defaults(func=run)


ROBOT_FILE_ERRORS = (OSError, UnicodeDecodeError, yaml.YAMLError, ValueError)
"""What reading a robot parameter file can raise (:func:`robot_file_error` says each)."""


def robot_file_error(path: str | None, e: BaseException) -> str:
    """The message for ``e``, raised while reading the robot parameter file ``path`` (None: the default)."""
    if isinstance(e, FileNotFoundError):
        return f"robot file not found: {path}"
    if isinstance(e, (OSError, UnicodeDecodeError)):
        return f"cannot read robot file {path}: {e}"
    if isinstance(e, yaml.YAMLError):
        return f"robot file {path} is not valid YAML: {e}"
    if isinstance(e, ValidationError):
        lines = [f"  {'.'.join(map(str, err['loc'])) or '(top)'}: {err['msg']}" for err in e.errors()]
        return f"robot file {path or DEFAULT_ROBOT_FILE} has invalid parameters:\n" + "\n".join(lines)
    return f"robot file {path or DEFAULT_ROBOT_FILE}: {e}"


def robot_file_inputs(path: str | None) -> dict[str, str | Path]:
    """The files a robot model is read from, which no output may be (mission/outputs.py): the robot
    parameter file ``path`` (None: none) and the packaged control/robot.yaml it completes."""
    inputs: dict[str, str | Path] = {"the packaged robot file": DEFAULT_ROBOT_FILE}
    if path is not None:
        inputs["the robot file"] = path
    return inputs


def _fail(message: str) -> int:
    print(f"mission design: error: {message}", file=sys.stderr)
    return 2


def run(args: argparse.Namespace) -> int:
    """Run the analysis; 0 on success (also when nothing is feasible: that is a result), 2 on bad input."""
    from aerohumanoid.control.design import DesignProblem, optimal_orientation

    path = args.robot
    from aerohumanoid.mission.errors import MissionInvalid
    from aerohumanoid.mission.language import load_robot_param_file

    try:
        params = load_robot_params() if path is None else load_robot_param_file(path)
        problem = DesignProblem.from_params(params)
    except MissionInvalid as e:  # every problem at its line
        print(e, file=sys.stderr)
        return 2
    except ROBOT_FILE_ERRORS as e:
        return _fail(robot_file_error(path, e))
    if not 0.0 < args.flat_tol < 1.0:
        return _fail("--flat-tol must be in (0, 1)")
    if not args.wheel_tol > 0.0:
        return _fail("--wheel-tol must be positive")
    if args.plot:  # the file savefig writes: a name without a suffix gets .png
        from aerohumanoid.mission.plot import figure_path

        args.plot = str(figure_path(args.plot))
    if args.plot is not None and (refused := check_outputs(robot_file_inputs(path), {"--plot": args.plot})):
        return _fail(refused)
    design = optimal_orientation(problem, THETA_RANGE, args.points, args.flat_tol)
    model = build_model(params)
    try:
        design_by_mode = clutch_design(model, args.theta_fu, args.wheel_toe_up, args.wheel_tol, args.clutch_points)
    except ValueError as e:
        return _fail(f"clutch analysis: {e}")
    clutch: Clutch = {mode.value: c for mode, c in design_by_mode.items()}
    paper: Paper = {}
    for mode, c in clutch.items():
        angle = params.clutch.angle(mode)
        st = evaluate(model, c.mode, angle, args.theta_fu, args.wheel_toe_up, args.wheel_tol, c.path_from)
        paper[mode] = (angle, st.valid, float(st.margin))
    if args.plot:
        try:
            plot(design, Path(args.plot), clutch)
        except (OSError, ValueError) as e:  # ValueError: an image format matplotlib does not know
            return _fail(f"cannot write plot {args.plot}: {e}")
    if args.json:
        print(json.dumps(to_json(design, clutch, paper), indent=2))
    else:
        print(summary(design, clutch, paper))
        if args.plot:
            print(f"figure written to {args.plot}")
    return 0


def _deg(x: float) -> str:
    return f"{x:+.4f} rad ({math.degrees(x):+.1f} deg)"


def _set_text(s: PitchTorqueSet) -> str:
    if not s.feasible:
        return "nothing feasible"
    ivs = " U ".join(f"[{iv.lo:+.3f}, {iv.hi:+.3f}]" for iv in s.intervals)
    return f"tau_y in {ivs} N·m"


def clutch_summary(clutch: Clutch, paper: Paper | None = None) -> list[str]:
    """Lines of the clutch-angle report (paper II-E, eq. 13); ``paper``: the paper's angles checked."""
    leg = clutch["leg"]
    out = [f"  clutch     angle = torso pitch - flight-unit pitch (paper II-E, eq. 13); flight unit at "
           f"theta_fu = {_deg(leg.theta_fu)}; chosen = largest margin; the transform behaviour uses these"]
    for mode, c in clutch.items():
        if mode == "wheel":
            how = (f"transform's IK posture: feet toe-up {math.degrees(c.toe_up or 0.0):.1f} deg, axles under "
                   f"the CoG, CoG on the wheel-contact segment within {1e3 * (c.tolerance or 0.0):.1f} mm, "
                   f"soles >= {1e3 * WHEEL_SOLE_CLEARANCE:.1f} mm clear")
            if c.path_from is not None:
                how += f", reachable by the leg -> wheel path from {math.degrees(c.path_from):+.1f} deg"
        else:
            how = "feet level, CoG over the soles' hull" + (" (as leg: level feet for take-off and landing)"
                                                           if mode == "air" else "")
        if c.min is None or c.max is None:
            out.append(f"  {mode:<10} NO VALID CLUTCH ANGLE ({how}); least bad {_deg(c.chosen)}, "
                       f"margin {1e3 * c.margin:.1f} mm")
            continue
        out.append(f"  {mode:<10} valid [{c.min:+.4f}, {c.max:+.4f}] rad ([{math.degrees(c.min):+.1f}, "
                   f"{math.degrees(c.max):+.1f}] deg), ends set by {c.bounds[0]} | {c.bounds[1]}; {how}")
        if mode == "wheel":
            terms = ", ".join(f"{k} {1e3 * v:.1f}" for k, v in sorted(c.terms.items(), key=lambda kv: kv[1]))
            out.append(f"             chosen {_deg(c.chosen)}: margin {1e3 * c.margin:.1f} mm (terms, mm: {terms}; "
                       f"ties go to the next-smallest), torso pitch {_deg(c.torso_pitch)}")
        else:
            out.append(f"             chosen {_deg(c.chosen)}: CoG margin {1e3 * c.margin:.1f} mm, torso pitch "
                       f"{_deg(c.torso_pitch)}")
        if c.stance_intervals:
            ivs = ", ".join(f"[{math.degrees(a):+.1f}, {math.degrees(b):+.1f}]" for a, b in c.stance_intervals)
            out.append(f"             the stance alone (without the path) is valid in {ivs} deg")
        if len(c.intervals) > 1:
            others = ", ".join(f"[{a:+.4f}, {b:+.4f}]" for a, b in c.intervals if (a, b) != (c.min, c.max))
            out.append(f"             also valid: {others} rad")
    if paper:
        checks = "; ".join(f"{mode} {math.degrees(a):.0f} deg {'valid' if ok else 'NOT valid'} "
                           f"(margin {1e3 * m:.1f} mm)" for mode, (a, ok, m) in paper.items())
        out.append(f"             the paper's angles (robot.yaml clutch.angle_*) in this model: {checks}")
    else:
        out.append("             the paper used 25 deg (air, leg) and 35 deg (wheel) for its robot")
    return out


def summary(design: OrientationDesign, clutch: Clutch | None = None, paper: Paper | None = None) -> str:
    """The human-readable report (the clutch part when ``clutch`` is given)."""
    from aerohumanoid.control.design import describe_bindings

    p = design.problem
    fu = p.flight_unit
    out = [
        "Flight-unit orientation (paper II-D, eq. 7-12), exact feasible pitch torque",
        f"  geometry   l = {fu.l:.3f} m, d_f = {fu.d_f:.3f} m, d_r = {fu.d_r:.3f} m, h = {fu.h:.3f} m",
        f"  mass       {p.mass:.3f} kg (Mg = {p.weight:.2f} N)",
        f"  limits     thrust {fu.thrust_min:g}..{fu.thrust_max:g} N, alpha "
        f"{math.degrees(fu.alpha_min):.1f}..{math.degrees(fu.alpha_max):.1f} deg "
        "(alpha = atan2(par, perp), 0 = along the CoG frame's z)",
        f"  theta      pitch of the flight unit, positive nose down; {len(design.curve)} points over "
        f"[{math.degrees(THETA_RANGE[0]):.0f}, {math.degrees(THETA_RANGE[1]):.0f}] deg",
    ]
    if not design.feasible:
        out.append("  RESULT     NOTHING IS FEASIBLE: at no theta can the rotors hold the robot's weight "
                   "within their thrust and angle limits")
        out += [f"  note       {n}" for n in design.notes]
        out += clutch_summary(clutch, paper) if clutch else [f"  clutch     {CLUTCH_NOTE}"]
        return "\n".join(out)
    best = design.optimum
    assert best is not None
    out.append(f"  optimum    theta = {_deg(best.theta)}: width max - min tau_y = {best.width:.4f} N·m")
    out.append(f"             {_set_text(best)}; hover margin {best.hover_margin:.3f} N·m")
    out.append(f"             min tau_y bound by {describe_bindings(best.min_binding, fu)}")
    out.append(f"             max tau_y bound by {describe_bindings(best.max_binding, fu)}")
    out.append(f"             rule: {design.rule}")
    lo, hi = design.near_optimal or (best.theta, best.theta)
    mins, maxs = design.plateau_bindings()
    if design.flat:
        out.append(f"  FLAT       the width is constant within {design.flat_tol:.2%} (actual variation "
                   f"{design.variation:.2e}) for theta in [{lo:+.4f}, {hi:+.4f}] rad "
                   f"([{math.degrees(lo):+.1f}, {math.degrees(hi):+.1f}] deg): eq. 7 does not single out a theta")
        out.append(f"             there min tau_y is bound by {' | '.join(mins)}")
        out.append(f"             and max tau_y by {' | '.join(maxs)}")
        one_rotor = {b.rotor for s in design.near_optimal_sets() for b in s.min_binding + s.max_binding}
        if len(one_rotor) == 1:
            r = one_rotor.pop()
            out.append(f"             rotor {r} alone sets both ends; its thrust range, not the pitch, "
                       "limits the pitch torque")
    else:
        out.append(f"  peak       width within {design.flat_tol:.2%} of the max for theta in "
                   f"[{lo:+.4f}, {hi:+.4f}] rad")
    hover = design.hover_ranges()
    if hover:
        ranges = ", ".join(f"[{a:+.3f}, {b:+.3f}]" for a, b in hover)
        out.append(f"  hover      tau_y = 0 is feasible for theta in {ranges} rad")
    else:
        out.append("  hover      tau_y = 0 is feasible at no theta on the grid")
    zero = min(design.curve, key=lambda s: abs(s.theta))
    if zero.theta == 0.0 and best.theta != 0.0:
        out.append(f"  theta = 0  {_set_text(zero)}, width {zero.width:.4f} N·m, hover margin "
                   f"{zero.hover_margin:.3f} N·m (the paper's optimum)")
    out += [f"  note       {n}" for n in design.notes]
    out += clutch_summary(clutch, paper) if clutch else [f"  clutch     {CLUTCH_NOTE}"]
    return "\n".join(out)


def _bindings_json(bindings: tuple[Any, ...]) -> list[dict[str, Any]]:
    return [{"rotor": b.rotor, "limit": b.limit} for b in bindings]


def to_json(design: OrientationDesign, clutch: Clutch | None = None, paper: Paper | None = None) -> dict[str, Any]:
    """The analysis as plain data, SI units (m, kg, N, N·m, rad); ``"clutch"`` is None without ``clutch``;
    ``"clutch_paper"``: the paper's angles checked in this model (None without ``paper``)."""
    p = design.problem
    fu = p.flight_unit

    def num(x: float | None) -> float | None:
        return None if x is None or not math.isfinite(x) else float(x)

    curve = [
        {
            "theta": float(s.theta),
            "tau_min": num(s.tau_min),
            "tau_max": num(s.tau_max),
            "intervals": [[iv.lo, iv.hi] for iv in s.intervals],
            "binding_min": _bindings_json(s.min_binding),
            "binding_max": _bindings_json(s.max_binding),
        }
        for s in design.curve
    ]
    best = design.optimum
    optimum = None
    if best is not None:
        mins, maxs = design.plateau_bindings()
        optimum = {
            "theta": best.theta,
            "width": best.width,
            "tau_min": best.tau_min,
            "tau_max": best.tau_max,
            "intervals": [[iv.lo, iv.hi] for iv in best.intervals],
            "hover_margin": num(best.hover_margin),
            "binding_min": _bindings_json(best.min_binding),
            "binding_max": _bindings_json(best.max_binding),
            "rule": design.rule,
            "flat": design.flat,
            "flat_tol": design.flat_tol,
            "near_optimal_range": list(design.near_optimal) if design.near_optimal else None,
            "width_variation": design.variation,
            "near_optimal_binding_min": mins,
            "near_optimal_binding_max": maxs,
        }
    return {
        "geometry": {"l": fu.l, "h": fu.h, "d_f": fu.d_f, "d_r": fu.d_r},
        "mass": p.mass,
        "gravity": p.gravity,
        "lambda_min": fu.thrust_min,
        "lambda_max": fu.thrust_max,
        "alpha_min": fu.alpha_min,
        "alpha_max": fu.alpha_max,
        "theta_range": list(THETA_RANGE),
        "feasible": design.feasible,
        "curve": curve,
        "optimal_theta": design.optimal_theta,
        "optimum": optimum,
        "hover_feasible_ranges": [list(r) for r in design.hover_ranges()],
        "notes": list(design.notes),
        "clutch": {mode: c.as_dict() for mode, c in clutch.items()} if clutch else None,
        "clutch_paper": ({mode: {"angle": a, "valid": ok, "margin": m} for mode, (a, ok, m) in paper.items()}
                         if paper else None),
        "clutch_note": CLUTCH_NOTE,
    }


def plot(design: OrientationDesign, path: Path, clutch: Clutch | None = None) -> None:
    """The paper's feasible-torque figure: max and min tau_y against theta, the optimum marked; with
    ``clutch``, a second panel of the CoG margin against the clutch angle per mode."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    th = np.array([s.theta for s in design.curve])
    hi = np.array([s.tau_max if s.feasible else np.nan for s in design.curve])
    lo = np.array([s.tau_min if s.feasible else np.nan for s in design.curve])
    if clutch:
        fig, (ax, ax2) = plt.subplots(1, 2, figsize=(13.0, 4.2))
        _plot_clutch(ax2, clutch)
    else:
        fig, ax = plt.subplots(figsize=(7.0, 4.2))
    ax.fill_between(th, lo, hi, color="0.9", label="feasible (between)")
    ax.plot(th, hi, color="tab:blue", label=r"max $\tau_y$")
    ax.plot(th, lo, color="tab:orange", label=r"min $\tau_y$")
    # gaps inside the feasible set, where it is a union of intervals
    for s in design.curve:
        for a, b in zip(s.intervals[:-1], s.intervals[1:], strict=True):
            ax.plot([s.theta, s.theta], [a.hi, b.lo], color="white", lw=1.5)
    if design.near_optimal and design.flat:
        ax.axvspan(*design.near_optimal, color="tab:green", alpha=0.08,
                   label=f"flat width (within {design.flat_tol:.1%})")
    best = design.optimum
    if best is not None:
        ax.axvline(best.theta, color="tab:green", ls="--", lw=1)
        ax.plot([best.theta, best.theta], [best.tau_min, best.tau_max], "o", color="tab:green",
                label=rf"optimum $\theta$ = {best.theta:+.3f} rad, width {best.width:.2f} N·m")
    else:
        ax.text(0.5, 0.5, "nothing feasible", transform=ax.transAxes, ha="center", va="center")
    ax.axhline(0.0, color="0.5", lw=0.6)
    ax.set_xlabel(r"flight-unit pitch $\theta$ [rad]")
    ax.set_ylabel(r"feasible $\tau_y$ [N·m]")
    ax.set_title("Feasible torque around the pitch axis (paper eq. 7-12)")
    ax.legend(loc="best", fontsize=8)
    ax.grid(True, alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def _plot_clutch(ax: Any, clutch: Clutch) -> None:
    """CoG margin (mm) against the clutch angle (deg) per mode, valid intervals shaded, choices marked."""
    import numpy as np

    colors = {"leg": "tab:blue", "wheel": "tab:red", "air": "tab:green"}
    styles = {"leg": "-", "wheel": "-", "air": ":"}
    for mode, c in clutch.items():
        sweep = np.array(c.sweep, float)
        color = colors.get(mode, "k")
        same = mode == "air" and "leg" in clutch and c.sweep == clutch["leg"].sweep
        ax.plot(np.degrees(sweep[:, 0]), 1e3 * sweep[:, 1], styles.get(mode, "-"), color=color,
                label="air (= leg)" if same else mode)
        if same:
            continue
        for a, b in c.intervals:
            ax.axvspan(math.degrees(a), math.degrees(b), color=color, alpha=0.07)
        if c.feasible:
            ax.plot([math.degrees(c.chosen)], [1e3 * c.margin], "o", color=color,
                    label=f"{mode} chosen {math.degrees(c.chosen):+.1f} deg "
                          f"[{math.degrees(c.min or 0.0):+.1f}, {math.degrees(c.max or 0.0):+.1f}]")
    ax.axhline(0.0, color="0.5", lw=0.6)
    ax.set_ylim(bottom=max(ax.get_ylim()[0], -60.0))
    ax.set_xlabel(r"clutch angle $\theta_{clutch}$ [deg]")
    ax.set_ylabel("CoG margin in the support [mm]")
    ax.set_title("Desired clutch angle (paper eq. 13): valid where margin >= 0")
    ax.legend(loc="best", fontsize=8)
    ax.grid(True, alpha=0.3)
