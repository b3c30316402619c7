"""The robot's devices as the hardware backend sees them (docs/robot.md, "The robot").

Each is a structural Protocol: the rcb4 servo board (robot/rcb4_bus.py), the motion-capture client
(robot/mocap.py), the stereo camera (robot/camera.py) and the SITL's own channel
(robot/sitl_channel.py) all implement them without inheriting from anything here.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Protocol, runtime_checkable

import numpy as np


@dataclass(frozen=True)
class RigidBodyPose:
    """One motion-capture sample of one rigid body."""

    position: np.ndarray
    """(3,) m, world frame."""
    quaternion: np.ndarray
    """(4,) x, y, z, w."""
    t: float
    """s, ``time.monotonic()`` when it was received."""


@runtime_checkable
class ServoBus(Protocol):
    """The KRS servos and foot force sensors on the STM32H7 board."""

    def connect(self) -> None: ...

    def missing(self) -> list[str]:
        """Joint names whose servo does not answer (pre-flight)."""
        ...

    def read_joints(self) -> dict[str, float]:
        """rad, by joint name (ids, directions and offsets applied)."""
        ...

    def send_joints(self, targets: Mapping[str, float], speed: float | None = None) -> None:
        """rad position targets by joint name; ``speed`` rad/s (None: servo maximum)."""
        ...

    def set_hold(self, hold: bool) -> None:
        """Servo stiffness on (True) or free (False)."""
        ...

    def set_grippers(self, closed: bool) -> None: ...

    def read_foot_forces(self) -> tuple[float, float]:
        """N, (left, right) heel force sensors."""
        ...

    def close(self) -> None: ...


@runtime_checkable
class MocapSource(Protocol):
    """The external motion-capture system."""

    def connect(self) -> None: ...

    def poses(self) -> dict[str, RigidBodyPose]:
        """The latest pose of each tracked rigid body (a body not tracked now is absent)."""
        ...

    def close(self) -> None: ...


@runtime_checkable
class StereoSource(Protocol):
    """The head stereo camera."""

    def open(self) -> None: ...

    def read(self) -> tuple[np.ndarray, np.ndarray]:
        """(left, right) HxWx3 uint8 RGB images, like ``SimRobot.stereo_images``."""
        ...

    def close(self) -> None: ...
