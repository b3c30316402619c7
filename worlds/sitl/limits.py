"""What ``mission sitl`` accepts and where it writes, without PyBullet: mission/robot_cli.py checks its
options against these where they are parsed, before anything starts (docs/robot.md, "The SITL")."""

from __future__ import annotations

from pathlib import Path

ROBOT_BODY = "aerohumanoid"
"""The robot's rigid-body name in the SITL's motion capture (worlds/sitl/channel.py)."""

CAMERA_MAX_AGE = 5.0
"""s, the profile's camera.max_age: on a loaded machine the render process may pause for seconds; a
late pair is still posed by the state it was taken in (docs/robot.md, "The head camera")."""

CAMERA_FPS_MIN = 1.0 / CAMERA_MAX_AGE
"""--camera-fps, at least: one pair each ``camera.max_age``; any slower and every pair is stale before the next."""
CAMERA_FPS_MAX = 30.0
"""--camera-fps, at most: a pair costs PyBullet's renderer 0.07-0.2 s (worlds/sitl/render.py), so the
render process never comes near it; a faster rate only renders back to back."""

VOLTAGE_MAX = 65.534
"""V, the most MAVLink's SYS_STATUS carries (voltage_battery: uint16 mV, 65535 meaning "unknown")."""
BATTERY_MAX = 60.0
"""V, --battery at most: over twice the robot's 6S pack full (25.2 V), within :data:`VOLTAGE_MAX`."""


def profile_temporary(profile: Path) -> Path:
    """The file the profile is written to first and then renamed over ``profile`` (an atomic write)."""
    return profile.with_suffix(profile.suffix + ".tmp")
