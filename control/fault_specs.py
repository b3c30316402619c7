"""Fault scenarios' fault specs (docs/testing.md) as plain data: what a scenario file writes.

Checked without the simulation (``mission validate``, ``mission test`` before anything runs), as the
world parameters are (control/world_params.py); :mod:`aerohumanoid.worlds.faults` makes each act on
the simulated robot.
"""

from __future__ import annotations

from typing import Annotated, Any, Literal

from pydantic import BaseModel, ConfigDict, Field, TypeAdapter, model_validator

Vec3 = tuple[float, float, float]


class _Spec(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False)

    at: float | None = Field(None, ge=0, description="s of robot time at which the fault starts")
    on_enter: str | None = Field(None, min_length=1, description="state path whose first entry starts it")
    after: float = Field(0.0, ge=0, description="s after the trigger")
    duration: float | None = Field(None, gt=0, description="s the fault lasts (default: to the end)")

    @model_validator(mode="before")
    @classmethod
    def _no_booleans(cls, data: Any) -> Any:
        """No argument of a fault is a boolean: YAML's ``true`` is not 1 m or 1 N."""
        if isinstance(data, dict):
            for key, value in data.items():
                values = value if isinstance(value, (list, tuple)) else [value]
                if any(isinstance(v, bool) for v in values):
                    raise ValueError(f"'{key}': expected a number, got a boolean ({value!r})")
        return data

    @model_validator(mode="after")
    def _one_trigger(self) -> _Spec:
        if self.at is not None and self.on_enter is not None:
            raise ValueError("give 'at' or 'on_enter', not both")
        return self


class ThrustLoss(_Spec):
    """One rotor makes only ``1 − fraction`` of its thrust (a damaged fan, a weak ESC)."""

    kind: Literal["thrust_loss"]
    rotor: int = Field(ge=1, le=3)
    fraction: float = Field(gt=0, le=1)


class JointLimp(_Spec):
    """A joint's servo exerts no torque (power lost): the joint hangs free."""

    kind: Literal["joint_limp"]
    joint: str


class JointStall(_Spec):
    """A joint freezes where it is (a jammed gear): it holds that angle whatever it is commanded."""

    kind: Literal["joint_stall"]
    joint: str


class MocapDropout(_Spec):
    """The motion capture delivers no new frame: the robot's position reading stays at the last one."""

    kind: Literal["mocap_dropout"]


class MocapJump(_Spec):
    """The motion capture's reading of the robot jumps by ``offset`` m (a marker swap, a re-fit)."""

    kind: Literal["mocap_jump"]
    offset: Vec3


class ImuBias(_Spec):
    """A step in the IMU's biases: ``attitude`` rad (roll, pitch, yaw), ``gyro`` rad/s (body axes)."""

    kind: Literal["imu_bias"]
    attitude: Vec3 = (0.0, 0.0, 0.0)
    gyro: Vec3 = (0.0, 0.0, 0.0)


class MarkerOccluded(_Spec):
    """Something covers an ArUco marker (``marker``: its id; None: every marker in the world)."""

    kind: Literal["marker_occluded"]
    marker: int | None = Field(None, ge=0)


class MarkerMoved(_Spec):
    """An ArUco marker is somewhere else by ``offset`` m, world frame (``marker``: id; None: all)."""

    kind: Literal["marker_moved"]
    marker: int | None = Field(None, ge=0)
    offset: Vec3


class Gust(_Spec):
    """A force ``force`` N (world frame) on the flight unit for ``duration`` s."""

    kind: Literal["gust"]
    force: Vec3
    duration: float = Field(gt=0, description="s the gust blows")


class PayloadMass(_Spec):
    """The payload weighs ``error`` kg more (less, if negative) than the mission's ``robot:`` says."""

    kind: Literal["payload_mass"]
    error: float


class CameraBlackout(_Spec):
    """The head stereo camera delivers black images."""

    kind: Literal["camera_blackout"]


class AdhesiveWeak(_Spec):
    """The wall's adhesive holds at most ``hold`` N (default 0: it never takes); the plate is pressed on
    as well as ever, and slides or falls off once let go."""

    kind: Literal["adhesive_weak"]
    hold: float = Field(0.0, ge=0, description="N the adhesive bond holds at most")


FaultSpec = Annotated[ThrustLoss | JointLimp | JointStall | MocapDropout | MocapJump | ImuBias | MarkerOccluded
                      | MarkerMoved | Gust | PayloadMass | CameraBlackout | AdhesiveWeak,
                      Field(discriminator="kind")]
FAULT_ADAPTER: TypeAdapter[Any] = TypeAdapter(FaultSpec)
FAULT_KINDS: tuple[str, ...] = ("thrust_loss", "joint_limp", "joint_stall", "mocap_dropout", "mocap_jump",
                                "imu_bias", "marker_occluded", "marker_moved", "gust", "payload_mass",
                                "camera_blackout", "adhesive_weak")

__all__ = ["FAULT_ADAPTER", "FAULT_KINDS", "FaultSpec"]
