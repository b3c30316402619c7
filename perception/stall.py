"""Contact by stall (paper IV-C): a push is commanded but the position stops changing.

"Contact to the wall was detected when the time variation of the position was below a threshold
value." Here the variation over the last ``window`` s of robot time is measured robustly: a
least-squares line is fitted to the position samples of the window, and

* **travel** = |fitted velocity| × window (m): how far the robot moved over the window, with the
  sensor's white noise averaged out (2 mm mocap noise at 100 Hz over 0.5 s: ±1 mm), unlike
  max − min, which grows with the noise (≈ 4.5 σ = 9 mm for 50 samples);
* **spread** = RMS residual about that line (m): catches a robot bouncing on the wall, whose
  net travel is zero.

Contact ⇔ pushing is commanded, the window is full of pushing samples, travel < ``threshold`` and
spread < ``spread``. Measured along the push ``direction`` when one is given (lateral motion, e.g.
y/z still converging while pressed on the wall, does not matter), else on the 3-D position.

Defaults (robot time, metres): window 0.5 s, threshold 0.01 m, spread 0.006 m. A slow approach at
0.05 m/s travels 0.025 m per window (2.5× the threshold); pressed on the wall the travel is
~0 ± 0.001 m. Latency after touching: about one window.

Hovering is not contact, but a hovering robot is "stalled" too: so, by default
(``require_motion``), contact is only declared after the robot has been seen moving (one full window
with travel ≥ threshold) during the current push. A push that starts already touching needs
``require_motion=False``.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class StallSettings:
    """Stall-detector parameters (robot time, metres)."""

    window: float = 0.5
    """s, length of the window over which the position must stay still."""
    threshold: float = 0.01
    """m, largest travel (fitted velocity × window) that still counts as stalled."""
    spread: float = 0.006
    """m, largest RMS deviation from the fitted line (about 3× a 2 mm mocap noise)."""
    min_samples: int = 5
    """fewest samples in a window for a decision."""
    require_motion: bool = True
    """Declare contact only after the robot was seen moving during the current push."""

    def __post_init__(self) -> None:
        if not self.window > 0:
            raise ValueError(f"window must be positive (s), got {self.window}")
        if not self.threshold > 0 or not self.spread > 0:
            raise ValueError("threshold and spread must be positive (m)")
        if self.min_samples < 3:
            raise ValueError("min_samples must be at least 3")


class StallDetector:
    """Stall-based contact detector, updated once per control tick with robot time.

    ``direction`` (3,): the push direction (world frame, any length), or None for the 3-D position.
    """

    def __init__(self, settings: StallSettings | None = None, direction: np.ndarray | None = None) -> None:
        self.settings = settings or StallSettings()
        self._direction = self._unit(direction)
        self._t: deque[float] = deque()
        self._p: deque[np.ndarray] = deque()
        self._armed = False
        self._contact = False
        self.contact_since: float | None = None
        """s, robot time at which the current contact was first detected (None: no contact)."""
        self.travel: float | None = None
        """m, travel over the last full window (None until the window is full)."""
        self.spread: float | None = None
        """m, RMS deviation from the fitted line over the last full window."""
        self._last_t: float | None = None

    @staticmethod
    def _unit(direction: np.ndarray | None) -> np.ndarray | None:
        if direction is None:
            return None
        d = np.asarray(direction, dtype=float).reshape(3)
        n = float(np.linalg.norm(d))
        if n < 1e-12:
            raise ValueError("push direction must be non-zero")
        return d / n

    @property
    def direction(self) -> np.ndarray | None:
        """(3,) unit push direction, or None (3-D position)."""
        return self._direction

    @direction.setter
    def direction(self, value: np.ndarray | None) -> None:
        self._direction = self._unit(value)

    @property
    def contact(self) -> bool:
        """Whether the last update declared contact."""
        return self._contact

    def reset(self) -> None:
        """Forget the window and the contact (a new push starts from scratch)."""
        self._t.clear()
        self._p.clear()
        self._armed = False
        self._contact = False
        self.contact_since = None
        self.travel = None
        self.spread = None

    def update(self, t: float, position: np.ndarray, pushing: bool) -> bool:
        """Add the sample at robot time ``t`` (s) of ``position`` (3,) m (world frame); True while in
        contact. ``pushing``: a push is commanded now (False resets the detector)."""
        t = float(t)
        if self._last_t is not None and t < self._last_t:
            raise ValueError(f"robot time went backwards: {t} < {self._last_t}")
        self._last_t = t
        if not pushing:
            if self._t:
                self.reset()
            self._contact = False
            return False
        pos = np.asarray(position, dtype=float).reshape(3)
        if self._t and t == self._t[-1]:
            self._p[-1] = pos  # same tick twice: keep the newest reading
        else:
            self._t.append(t)
            self._p.append(pos)
        s = self.settings
        start = t - s.window
        while len(self._t) >= 2 and self._t[1] <= start + 1e-9:
            self._t.popleft()
            self._p.popleft()
        full = self._t[0] <= start + 1e-9 and len(self._t) >= s.min_samples
        if not full:
            self._set_contact(False, t)
            return False
        travel, spread = self._variation()
        self.travel, self.spread = travel, spread
        if travel >= s.threshold:
            self._armed = True
        stalled = travel < s.threshold and spread < s.spread
        self._set_contact(stalled and (self._armed or not s.require_motion), t)
        return self._contact

    def _variation(self) -> tuple[float, float]:
        """(travel, spread) m of the current window (see the module docstring)."""
        ts = np.fromiter(self._t, dtype=float)
        ps = np.array(self._p)
        if self._direction is not None:
            ps = (ps @ self._direction)[:, None]
        tc = ts - ts.mean()
        pc = ps - ps.mean(axis=0)
        denom = float(tc @ tc)
        slope = (tc @ pc) / denom if denom > 0 else np.zeros(pc.shape[1])
        resid = pc - np.outer(tc, slope)
        travel = float(np.linalg.norm(slope)) * self.settings.window
        spread = float(np.sqrt(np.mean(np.sum(resid**2, axis=1))))
        return travel, spread

    def _set_contact(self, value: bool, t: float) -> None:
        if value and not self._contact:
            self.contact_since = t
        elif not value:
            self.contact_since = None
        self._contact = value


__all__ = ["StallDetector", "StallSettings"]
