"""Flight controller in closed loop on a small 6-DoF trirotor model (no simulator).

The model is not easier than the robot where it matters to the controller: rotor thrust lags its
command (first order) and saturates, servos are rate limited, every rotor exerts a reaction torque
about its thrust axis that the allocation ignores, sensors are noisy and the gyro is biased, control
runs at 100 Hz and the physics at 400 Hz. The controller is given the nominal mass and inertia; the
plant's may differ.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from aerohumanoid.control.flight import FlightController, FlightGains, load_flight_gains
from aerohumanoid.control.params import GRAVITY, RobotParams, load_robot_params
from aerohumanoid.control.trajectory import clamp
from aerohumanoid.control.types import FlightCommand, FlightMode, FlightSetpoint

NOMINAL_INERTIA = np.diag([0.06, 0.05, 0.09])
PAPER_RMS_POS = np.array([0.0208, 0.0262, 0.0125])  # m
PAPER_RMS_ATT = np.array([0.0147, 0.0278, 0.0557])  # rad
PAPER_MAX_POS = np.array([0.0471, 0.0401, 0.0239])  # m
PAPER_MAX_ATT = np.array([0.0369, 0.0735, 0.0930])  # rad
CONTROL_DT = 0.01
SUBSTEPS = 4


def _hat(w: np.ndarray) -> np.ndarray:
    return np.array([[0.0, -w[2], w[1]], [w[2], 0.0, -w[0]], [-w[1], w[0], 0.0]])


def rotation_rpy(rpy: np.ndarray) -> np.ndarray:
    """(3, 3) CoG -> world for Z-Y-X Euler angles."""
    r, p, y = rpy
    cr, sr, cp, sp, cy, sy = math.cos(r), math.sin(r), math.cos(p), math.sin(p), math.cos(y), math.sin(y)
    return np.array(
        [
            [cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
            [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
            [-sp, cp * sr, cp * cr],
        ]
    )


_GRAVITY = np.array([0.0, 0.0, GRAVITY])
_EYE = np.eye(3)


def _cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """``np.cross`` of two 3-vectors or of the rows of two (n, 3): the same products and differences in
    the same order, so the same bits, without its axis handling (which was most of the plant's time)."""
    if a.ndim == 1 and b.ndim == 1:
        a0, a1, a2 = a.tolist()
        b0, b1, b2 = b.tolist()
        return np.array([a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0])
    a0, a1, a2 = a.T
    b0, b1, b2 = b.T
    return np.array([a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0]).T


def rpy_of(R: np.ndarray) -> np.ndarray:
    return np.array([math.atan2(R[2, 1], R[2, 2]), -math.asin(max(-1.0, min(1.0, R[2, 0]))),
                     math.atan2(R[1, 0], R[0, 0])])


@dataclass(frozen=True)
class Sensing:
    """Sensor model, as worlds/devices.py has it: white noise plus a constant per-run bias; velocity
    by differentiating the mocap positions through a first-order low-pass of gain ``velocity_filter``
    per sample."""

    position_noise: float = 0.002  # m, 1σ white
    position_bias: float = 0.0  # m, 1σ per run
    velocity_filter: float = 0.3  # low-pass gain per 100 Hz sample (≈ 6.8 Hz)
    attitude_noise: float = 0.003  # rad, 1σ white
    attitude_bias: float = 0.0  # rad, 1σ per run
    gyro_noise: float = 0.01  # rad/s, 1σ white
    gyro_bias: float = 0.003  # rad/s, 1σ per run

    @classmethod
    def of(cls, params: RobotParams) -> Sensing:
        s = params.sensing
        return cls(s.position_noise, s.position_bias, s.velocity_filter, s.attitude_noise, s.attitude_bias,
                   s.gyro_noise, s.gyro_bias)


BRIEF_SENSING = Sensing()
"""The figures the controller was specified against: 2 mm mocap, 3 mrad attitude, 0.01 rad/s gyro (white)."""
NO_NOISE = Sensing(0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0)


@dataclass
class Plant:
    """Rigid trirotor: actuators, reaction torque, optional spring floor, sensors."""

    params: RobotParams
    mass: float
    inertia: np.ndarray
    sensing: Sensing = BRIEF_SENSING
    floor_z: float | None = None
    """m: a spring-damper contact acts on the CoG below this height (wheel-mode stand-in)."""
    floor_stiffness: float = 5000.0  # N/m
    floor_damping: float = 150.0  # N·s/m
    seed: int = 0

    def __post_init__(self) -> None:
        fu = self.params.flight_unit
        self.rng = np.random.default_rng(self.seed)
        self.r_rotor = fu.rotor_positions()
        self.spin = np.array(fu.rotor_spin, dtype=float)
        self.p = np.zeros(3)
        self.v = np.zeros(3)
        self.R = np.eye(3)
        self.w = np.zeros(3)
        self.thrusts = np.zeros(3)
        self.alphas = np.zeros(3)
        self.I_inv = np.linalg.inv(self.inertia)
        s = self.sensing
        self.gyro_bias = self.rng.normal(0.0, s.gyro_bias, 3)
        self.position_bias = self.rng.normal(0.0, s.position_bias, 3)
        self.attitude_bias = self.rng.normal(0.0, s.attitude_bias, 3)
        self._p_meas_prev: np.ndarray | None = None
        self._v_est = np.zeros(3)

    def set_state(self, p: np.ndarray, rpy: np.ndarray | None = None, hover: bool = True) -> None:
        self.p = np.array(p, dtype=float)
        self.R = rotation_rpy(np.zeros(3) if rpy is None else np.asarray(rpy, dtype=float))
        if hover:
            self.thrusts = np.full(3, self.mass * GRAVITY / 3.0)

    def rotor_dirs(self) -> np.ndarray:
        s, c = np.sin(self.alphas), np.cos(self.alphas)
        return np.array([[s[0], 0.0, c[0]], [s[1], 0.0, c[1]], [0.0, s[2], c[2]]])

    def contact_force(self) -> float:
        if self.floor_z is None or self.p[2] >= self.floor_z:
            return 0.0
        return max(0.0, self.floor_stiffness * (self.floor_z - self.p[2]) - self.floor_damping * self.v[2])

    def step(self, cmd: FlightCommand, dt: float) -> None:
        fu = self.params.flight_unit
        t_cmd = np.clip(cmd.thrusts, fu.thrust_min, fu.thrust_max)
        a_cmd = np.clip(cmd.alphas, fu.alpha_min, fu.alpha_max)
        h = dt / SUBSTEPS
        lag = 1.0 - math.exp(-h / fu.thrust_time_constant)
        max_da = fu.servo_speed * h
        spin = fu.reaction_torque_ratio * self.spin[:, None]
        for _ in range(SUBSTEPS):
            self.thrusts += lag * (t_cmd - self.thrusts)
            self.alphas += np.minimum(np.maximum(a_cmd - self.alphas, -max_da), max_da)  # np.clip, cheaper
            forces = self.thrusts[:, None] * self.rotor_dirs()
            f_body = forces.sum(axis=0)
            tau = _cross(self.r_rotor, forces).sum(axis=0)
            tau += (spin * forces).sum(axis=0)
            acc = (self.R @ f_body) / self.mass - _GRAVITY
            acc[2] += self.contact_force() / self.mass
            w_dot = self.I_inv @ (tau - _cross(self.w, self.inertia @ self.w))
            self.w = self.w + h * w_dot
            self.v = self.v + h * acc
            self.p = self.p + h * self.v
            norm = math.sqrt(self.w @ self.w)
            angle = norm * h
            if angle > 0.0:
                k = _hat(self.w / norm)
                self.R = self.R @ (_EYE + math.sin(angle) * k + (1.0 - math.cos(angle)) * k @ k)
        u, _, vt = np.linalg.svd(self.R)  # keep R orthonormal
        self.R = u @ vt

    def measure(self, dt: float) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """(position, velocity, rpy, omega) as the robot would sense them."""
        s = self.sensing
        p = self.p + self.position_bias + self.rng.normal(0.0, s.position_noise, 3)
        if self._p_meas_prev is None:
            self._v_est = self.v.copy()
        else:
            self._v_est = self._v_est + s.velocity_filter * ((p - self._p_meas_prev) / dt - self._v_est)
        self._p_meas_prev = p
        rpy = rpy_of(self.R) + self.attitude_bias + self.rng.normal(0.0, s.attitude_noise, 3)
        w = self.w + self.gyro_bias + self.rng.normal(0.0, s.gyro_noise, 3)
        return p, self._v_est.copy(), rpy, w


@dataclass
class Log:
    t: np.ndarray
    p: np.ndarray
    rpy: np.ndarray
    cmds: list[FlightCommand]
    accel: np.ndarray
    contact: np.ndarray
    integrators: list[dict]


def run(
    ctrl: FlightController,
    plant: Plant,
    setpoint: FlightSetpoint,
    duration: float,
    setpoint_at: dict[float, FlightSetpoint] | None = None,
) -> Log:
    ts, ps, rpys, cmds, accels, contacts, integ = [], [], [], [], [], [], []
    n = int(round(duration / CONTROL_DT))
    for k in range(n):
        t = k * CONTROL_DT
        if setpoint_at:
            for t_switch, sp in setpoint_at.items():
                if abs(t - t_switch) < 0.5 * CONTROL_DT:
                    setpoint = sp
        p, v, rpy, w = plant.measure(CONTROL_DT)
        fc = plant.contact_force() + plant.rng.normal(0.0, 0.05)
        cmd = ctrl.update(t, p, v, rpy, w, setpoint, contact_force=fc, dt=CONTROL_DT)
        plant.step(cmd, CONTROL_DT)
        ts.append(t)
        ps.append(plant.p.copy())
        rpys.append(rpy_of(plant.R))
        cmds.append(cmd)
        accels.append(ctrl.accel_command)
        contacts.append(plant.contact_force())
        integ.append(ctrl.integrators)
        assert np.all(np.isfinite(plant.p)), f"diverged at t={t:.2f}"
    return Log(np.array(ts), np.array(ps), np.array(rpys), cmds, np.array(accels), np.array(contacts), integ)


def _wrap(a: np.ndarray) -> np.ndarray:
    return (a + np.pi) % (2 * np.pi) - np.pi


@pytest.fixture(scope="module")
def params() -> RobotParams:
    return load_robot_params()


def hover(pos: tuple[float, float, float], yaw: float = 0.0, **kw: object) -> FlightSetpoint:
    return FlightSetpoint(mode=FlightMode.POSE, position=np.array(pos), rpy=np.array([0.0, 0.0, yaw]), **kw)


# Plant variations: (mass scale, inertia scale), the controller always given the nominal model.
VARIANTS = [(1.0, 1.0), (1.0, 0.5), (1.0, 1.5), (0.9, 1.0), (1.1, 1.0), (1.1, 1.5), (0.9, 0.5)]


def make(params: RobotParams, mass_scale: float, inertia_scale: float, seed: int = 0,
         gains: FlightGains | None = None, **plant_kw: object) -> tuple[FlightController, Plant]:
    ctrl = FlightController(params, NOMINAL_INERTIA, gains)
    plant = Plant(params, params.mass * mass_scale, NOMINAL_INERTIA * inertia_scale, seed=seed, **plant_kw)
    return ctrl, plant


# -- closed loop --------------------------------------------------------------------------------------


@pytest.mark.parametrize(("mass_scale", "inertia_scale"), VARIANTS)
def test_hover_from_offset_converges(params, mass_scale, inertia_scale):
    ctrl, plant = make(params, mass_scale, inertia_scale)
    plant.set_state([0.3, -0.2, 0.7], rpy=[0.1, -0.1, 0.3])
    log = run(ctrl, plant, hover((0.0, 0.0, 1.0)), 8.0)
    late = log.t > 6.0
    assert np.all(np.abs(log.p[late] - [0.0, 0.0, 1.0]) < 0.02)
    assert np.all(np.abs(_wrap(log.rpy[late])) < 0.03)


@pytest.mark.parametrize(("mass_scale", "inertia_scale"), VARIANTS)
def test_position_step_response(params, mass_scale, inertia_scale):
    """A 0.5 m step on every axis at once, after 5 s of hover (integrators settled on the biases)."""
    ctrl, plant = make(params, mass_scale, inertia_scale)
    plant.set_state([0.0, 0.0, 1.0])
    t_step, goal = 5.0, np.array([0.5, -0.5, 1.5])
    log = run(ctrl, plant, hover((0.0, 0.0, 1.0)), t_step + 4.0, setpoint_at={t_step: hover(tuple(goal))})
    after = log.t >= t_step
    err = log.p[after] - goal
    t_after = log.t[after] - t_step
    overshoot = np.max(err * np.sign(goal - [0.0, 0.0, 1.0]), axis=0) / 0.5
    assert np.all(overshoot < 0.1), overshoot
    assert np.all(np.abs(err[t_after > 1.5]) < 0.025)  # 5 % settling within 1.5 s
    assert np.all(np.abs(err[t_after > 3.0]) < 0.015)
    # Fully actuated: the robot translates without tilting; only the transient moment mismatch
    # (servo-fast λ∥ against rotor-lagged λ⊥) disturbs the attitude.
    assert np.max(np.abs(_wrap(log.rpy[after]))) < 0.1


@pytest.mark.parametrize(("mass_scale", "inertia_scale"), VARIANTS)
def test_yaw_step_response(params, mass_scale, inertia_scale):
    ctrl, plant = make(params, mass_scale, inertia_scale)
    plant.set_state([0.0, 0.0, 1.0])
    log = run(ctrl, plant, hover((0.0, 0.0, 1.0)), 9.0, setpoint_at={5.0: hover((0.0, 0.0, 1.0), yaw=1.0)})
    after = log.t >= 5.0
    yaw_err = _wrap(log.rpy[after, 2] - 1.0)
    assert np.max(yaw_err) < 0.1  # overshoot below 10 %
    assert np.all(np.abs(yaw_err[log.t[after] > 7.0]) < 0.02)
    assert np.max(np.abs(log.p[after] - [0.0, 0.0, 1.0])) < 0.05
    assert np.max(np.abs(log.rpy[after, :2])) < 0.05


def test_yaw_wraps_the_short_way(params):
    ctrl, plant = make(params, 1.0, 1.0)
    plant.set_state([0.0, 0.0, 1.0], rpy=[0.0, 0.0, 3.0])
    log = run(ctrl, plant, hover((0.0, 0.0, 1.0), yaw=-3.0), 4.0)
    yaw = np.unwrap(log.rpy[:, 2])
    assert np.all(yaw > 2.9)  # turned through π, not back through 0
    assert abs(_wrap(log.rpy[-1, 2] + 3.0)) < 0.02


# With the robot's sensing the RMS is dominated by the per-run sensor biases (2 mm mocap offset,
# 3 mrad attitude offset, 1σ), which no controller can see, let alone remove.
def hover_rms(params: RobotParams, mass_scale: float, inertia_scale: float, seed: int,
              sensing: Sensing = BRIEF_SENSING, duration: float = 30.0
              ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """(RMS position error (3,) m, RMS attitude error (3,) rad, max abs position, max abs attitude),
    true state against the setpoint, after 5 s for the integrators to take up the biases."""
    ctrl, plant = make(params, mass_scale, inertia_scale, seed=seed, sensing=sensing)
    plant.set_state([0.0, 0.0, 1.0])
    log = run(ctrl, plant, hover((0.0, 0.0, 1.0)), duration)
    keep = log.t > 5.0  # integrators settled on the reaction torque and mass error
    pe = log.p[keep] - [0.0, 0.0, 1.0]
    ae = _wrap(log.rpy[keep])
    return (np.sqrt(np.mean(pe**2, axis=0)), np.sqrt(np.mean(ae**2, axis=0)),
            np.max(np.abs(pe), axis=0), np.max(np.abs(ae), axis=0))


@pytest.mark.parametrize("sensing", ["brief", "robot"])
@pytest.mark.parametrize(("mass_scale", "inertia_scale"), VARIANTS)
def test_hover_rms_under_noise_within_half_the_paper(params, mass_scale, inertia_scale, sensing):
    """brief: 2 mm / 3 mrad white noise; robot: robot.yaml's (white noise plus per-run biases)."""
    sens = BRIEF_SENSING if sensing == "brief" else Sensing.of(params)
    rms_p, rms_a, max_p, max_a = hover_rms(params, mass_scale, inertia_scale, seed=1, sensing=sens)
    assert np.all(rms_p < 0.5 * PAPER_RMS_POS), rms_p
    assert np.all(rms_a < 0.5 * PAPER_RMS_ATT), rms_a
    assert np.all(max_p < 0.5 * PAPER_MAX_POS), max_p
    assert np.all(max_a < 0.5 * PAPER_MAX_ATT), max_a


def test_hover_rejects_reaction_torque(params):
    """The allocation ignores ~0.11 N·m of yaw reaction torque; the yaw integrator must carry it."""
    ctrl, plant = make(params, 1.0, 1.0, sensing=NO_NOISE)
    plant.set_state([0.0, 0.0, 1.0])
    log = run(ctrl, plant, hover((0.0, 0.0, 1.0)), 10.0)
    fu = params.flight_unit
    expected = fu.reaction_torque_ratio * sum(fu.rotor_spin) * params.mass * GRAVITY / 3.0
    assert log.integrators[-1]["attitude"][2] == pytest.approx(-expected, rel=0.05)
    assert abs(log.rpy[-1, 2]) < 1e-3


# -- limits -------------------------------------------------------------------------------------------


def test_integrators_bounded_under_saturation(params):
    """A goal far above, on a plant 60 % heavier than the controller thinks: the lift is clamped
    (flight range and lift headroom) and the robot cannot climb; the integrators must not wind up."""
    ctrl, plant = make(params, 1.6, 1.0)
    plant.set_state([0.0, 0.0, 1.0])
    log = run(ctrl, plant, hover((0.0, 0.0, 5.0)), 6.0)
    g = ctrl.gains
    i_pos = np.array([d["position"] for d in log.integrators])
    i_att = np.array([d["attitude"] for d in log.integrators])
    assert np.all(np.abs(i_pos) <= np.array(g.position.i_limit) + 1e-12)
    assert np.all(np.abs(i_att) <= np.array(g.attitude.i_limit) * np.diag(NOMINAL_INERTIA) + 1e-12)
    hi = min(g.accel_z_range[1], ctrl.accel_z_cap)
    assert np.mean(log.accel[:, 2] == pytest.approx(hi)) > 0.9  # clamped nearly all the time
    # Conditional integration: the z integrator stops once the command is cut, far below its bound
    # (it only charges during the first ticks, before the error leaves i_gate/e_limit territory).
    assert np.max(i_pos[:, 2]) < 0.1 * g.position.i_limit[2]
    assert np.max(np.abs(log.rpy[:, :2])) < 0.02
    assert np.max(np.abs(_wrap(log.rpy[:, 2]))) < 0.1  # the yaw integrator takes up ~0.17 N·m reaction torque


def test_attitude_integrator_frozen_while_allocation_saturates(params):
    """A yaw demand far beyond the servos' reach, held: the allocation gives up yaw, and the yaw
    integrator does not charge in the saturated direction; roll/pitch and lift are kept."""
    ctrl = FlightController(params, NOMINAL_INERTIA)
    z = np.zeros(3)
    sp = hover((0.0, 0.0, 1.0), yaw=0.0)
    omega = np.array([0.0, 0.0, -60.0])  # k_d ω alone asks ~43 N·m of yaw
    for k in range(200):
        cmd = ctrl.update(0.01 * k, np.array([0, 0, 1.0]), z, np.array([0.0, 0.0, -0.05]), omega, sp)
        assert cmd.saturated
        assert cmd.wrench_achieved[2] == pytest.approx(cmd.wrench_desired[2])
        assert cmd.wrench_achieved[3:5] == pytest.approx(cmd.wrench_desired[3:5], abs=1e-6)
        assert abs(cmd.wrench_achieved[5]) < abs(cmd.wrench_desired[5])
    assert ctrl.integrators["attitude"][2] == 0.0  # the error (+) pushes the saturated direction (+)
    thrusts = cmd.thrusts
    assert np.all(thrusts <= params.flight_unit.thrust_max + 1e-9)
    assert np.all(thrusts >= params.flight_unit.thrust_min - 1e-9)


def test_lift_capped_below_rotor_limit(params):
    ctrl = FlightController(params, NOMINAL_INERTIA, load_flight_gains(overrides={"accel_z_range": [0, 40]}))
    z = np.zeros(3)
    cmd = ctrl.update(0.0, np.array([0, 0, 0.0]), z, z, z, hover((0.0, 0.0, 10.0)))
    lift_max = ctrl.allocator.lift_max
    assert cmd.wrench_desired[2] == pytest.approx((1 - ctrl.gains.lift_headroom) * lift_max)
    assert not cmd.saturated


def test_recovers_after_saturation_without_overshoot(params):
    """Anti-windup pays off when the goal comes in reach: a 2 m climb held to +1 m/s² by the clamp for
    most of the way does not overshoot (a wound-up z integrator would carry it well past)."""
    ctrl, plant = make(params, 1.0, 1.0)
    plant.set_state([0.0, 0.0, 1.0])
    far = hover((0.0, 0.0, 3.0), accel_z_limits=(0.0, GRAVITY + 1.0))
    log = run(ctrl, plant, far, 8.0)
    z = log.p[:, 2]
    assert np.max(z) < 3.0 + 0.15


@pytest.mark.parametrize("limits", [(0.4 * GRAVITY, GRAVITY), (0.75 * GRAVITY, GRAVITY)])
def test_accel_clamp_honoured(params, limits):
    """Leg/wheel clamp (eq. 16/19): r̈_z stays in limits even with a setpoint far above and below."""
    ctrl, plant = make(params, 1.0, 1.0)
    plant.set_state([0.0, 0.0, 1.0])
    up = hover((0.0, 0.0, 3.0), accel_z_limits=limits)
    down = hover((0.0, 0.0, -1.0), accel_z_limits=limits)
    log = run(ctrl, plant, up, 3.0, setpoint_at={1.5: down})
    lo, hi = limits
    assert np.all(log.accel[:, 2] >= lo - 1e-9) and np.all(log.accel[:, 2] <= hi + 1e-9)
    # ... and the wrench sent to allocation carries exactly that vertical acceleration.
    for cmd, a in zip(log.cmds, log.accel, strict=True):
        assert np.linalg.norm(cmd.wrench_desired[:3]) == pytest.approx(params.mass * np.linalg.norm(a), rel=1e-9)
    assert np.min(log.accel[:, 2]) == pytest.approx(lo)
    assert np.max(log.accel[:, 2]) == pytest.approx(hi)


@pytest.mark.parametrize(("mass_scale", "target"), [(1.0, 6.0), (1.0, 4.0), (1.15, 8.0)])
def test_contact_feedback_drives_force_to_target(params, mass_scale, target):
    """Wheel mode (eq. 17–19) on a spring floor: the contact force settles at the target."""
    ctrl, plant = make(params, mass_scale, 1.0, floor_z=0.3)
    plant.set_state([0.0, 0.0, 0.3 - plant.mass * GRAVITY / plant.floor_stiffness], hover=False)
    plant.thrusts = np.full(3, 0.75 * plant.mass * GRAVITY / 3.0)
    sp = hover((0.0, 0.0, 0.3), accel_z_limits=(0.5 * GRAVITY, GRAVITY), contact_force_target=target)
    log = run(ctrl, plant, sp, 6.0)
    late = log.t > 4.0
    assert np.mean(log.contact[late]) == pytest.approx(target, abs=0.1 * target)
    assert np.sqrt(np.mean((log.contact[late] - target) ** 2)) < 0.5
    assert np.all(log.accel[:, 2] <= GRAVITY + 1e-9)  # never asked to hover (eq. 19)
    assert abs(log.integrators[-1]["contact"]) <= ctrl.gains.contact_accel_limit


def test_contact_feedback_sign(params):
    """Contact force above target must raise the commanded a_z (unload the wheels), and vice versa."""
    ctrl = FlightController(params, NOMINAL_INERTIA)
    sp = hover((0.0, 0.0, 0.3), accel_z_limits=(0.0, 2 * GRAVITY), contact_force_target=5.0)
    z = np.zeros(3)
    # 2 N above: with the proportional term (k_fp) the first tick stays below the a_z cap
    ctrl.update(0.0, np.array([0, 0, 0.3]), z, z, z, sp, contact_force=7.0)
    a0 = ctrl.accel_command[2]
    for k in range(10):
        ctrl.update(0.01 * k, np.array([0, 0, 0.3]), z, z, z, sp, contact_force=7.0)
    assert ctrl.accel_command[2] > a0
    assert ctrl.integrators["contact"] > 0
    ctrl.reset()
    for k in range(10):
        ctrl.update(0.01 * k, np.array([0, 0, 0.3]), z, z, z, sp, contact_force=0.0)
    assert ctrl.integrators["contact"] < 0


# -- unit behaviour -----------------------------------------------------------------------------------


def test_off_mode_zero_and_resets(params):
    ctrl = FlightController(params, NOMINAL_INERTIA)
    z = np.zeros(3)
    for k in range(50):
        ctrl.update(0.01 * k, np.array([0.1, 0.0, 0.5]), z, z, z, hover((0.0, 0.0, 1.0)))
    assert np.any(ctrl.integrators["position"] != 0)
    cmd = ctrl.update(0.5, z, z, z, z, FlightSetpoint(mode=FlightMode.OFF))
    assert np.all(cmd.thrusts == 0) and np.all(cmd.alphas == 0) and not cmd.saturated
    assert np.all(ctrl.integrators["position"] == 0) and np.all(ctrl.integrators["attitude"] == 0)


def test_reset_integrators_flag(params):
    ctrl = FlightController(params, NOMINAL_INERTIA)
    z = np.zeros(3)
    for k in range(50):
        ctrl.update(0.01 * k, np.array([0.1, 0.0, 0.5]), z, z, z, hover((0.0, 0.0, 1.0)))
    ctrl.update(0.5, np.array([0.1, 0.0, 0.9]), z, z, z, hover((0.0, 0.0, 1.0), reset_integrators=True))
    # Reset before this tick's integration: exactly one tick's worth remains.
    g = ctrl.gains.position
    assert ctrl.integrators["position"][2] == pytest.approx(g.ki[2] * 0.1 * 0.01)


def test_hover_command_is_mg_and_level(params):
    ctrl = FlightController(params, NOMINAL_INERTIA)
    z = np.zeros(3)
    cmd = ctrl.update(0.0, np.array([0, 0, 1.0]), z, z, z, hover((0.0, 0.0, 1.0)))
    assert cmd.wrench_desired == pytest.approx([0, 0, params.mass * GRAVITY, 0, 0, 0])
    assert np.sum(cmd.thrusts) == pytest.approx(params.mass * GRAVITY)
    assert np.all(cmd.alphas == 0)


def test_position_force_is_rotated_into_the_body_frame(params):
    """eq. 11: f = M R⁻¹ a; at 90° yaw a world +x demand is a body −y force."""
    ctrl = FlightController(params, NOMINAL_INERTIA)
    z = np.zeros(3)
    sp = hover((0.1, 0.0, 1.0), yaw=math.pi / 2)
    cmd = ctrl.update(0.0, np.array([0, 0, 1.0]), z, np.array([0, 0, math.pi / 2]), z, sp)
    kp = ctrl.gains.position.kp[0]
    assert cmd.wrench_desired[:3] == pytest.approx([0.0, -params.mass * kp * 0.1, params.weight], abs=1e-9)


def test_gyroscopic_term(params):
    ctrl = FlightController(params, NOMINAL_INERTIA, load_flight_gains(overrides={
        "attitude": {"kp": [0, 0, 0], "ki": [0, 0, 0], "kd": [0, 0, 0]}}))
    z = np.zeros(3)
    w = np.array([0.3, -0.2, 0.5])
    cmd = ctrl.update(0.0, np.array([0, 0, 1.0]), z, z, w, hover((0.0, 0.0, 1.0)))
    assert cmd.wrench_desired[3:] == pytest.approx(np.cross(w, NOMINAL_INERTIA @ w))


def test_gains_reject_unknown_keys():
    with pytest.raises(ValueError, match="extra"):
        load_flight_gains(overrides={"positon": {"kp": [1, 1, 1]}})
    with pytest.raises(ValueError, match="kp"):
        load_flight_gains(overrides={"position": {"kp": [-1, 1, 1]}})
    with pytest.raises(ValueError):
        load_flight_gains(overrides={"accel_z_range": [5.0, 1.0]})


def test_bad_inertia_rejected(params):
    with pytest.raises(ValueError, match="inertia"):
        FlightController(params, np.diag([0.06, -0.05, 0.09]))


_EDGES = st.sampled_from([0.0, -0.0, 1.0, -1.0, math.inf, -math.inf, math.nan])


@given(st.one_of(st.floats(), _EDGES), st.one_of(st.floats(), _EDGES), st.one_of(st.floats(), _EDGES))
def test_clamp_is_min_of_max_to_the_bit(x: float, lo: float, hi: float) -> None:
    """The controller's clamp gives the very float min(max(x, lo), hi) gives: equal values, signed
    zeros, NaN and lo > hi included (the sim's logs stay byte-identical with it)."""
    assert repr(clamp(x, lo, hi)) == repr(min(max(x, lo), hi))
