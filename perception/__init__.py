"""aerohumanoid.perception: stereo ArUco detection and stall (contact) detection (numpy/OpenCV only).

* :mod:`.calibration` — the stereo calibration YAML and its loader;
* :mod:`.stereo` — markers in a stereo pair: id, centre, normal in the left camera frame;
* :mod:`.corners` — edge-based sub-pixel corner refinement;
* :mod:`.stall` — contact when a commanded push stalls (paper IV-C);
* :mod:`.synthetic` — synthetic stereo views of a marker with known pose (tests, benchmarks);
* :mod:`.detect_cli` — ``mission detect``.
"""

from aerohumanoid.perception.calibration import (
    DEFAULT_CALIBRATION,
    CalibrationError,
    StereoCalibration,
    load_calibration,
)
from aerohumanoid.perception.stall import StallDetector, StallSettings
from aerohumanoid.perception.stereo import (
    MarkerDetection,
    Rejection,
    StereoMarkerDetector,
    StereoResult,
    StereoSettings,
    detect_markers,
)

__all__ = [
    "DEFAULT_CALIBRATION",
    "CalibrationError",
    "MarkerDetection",
    "Rejection",
    "StallDetector",
    "StallSettings",
    "StereoCalibration",
    "StereoMarkerDetector",
    "StereoResult",
    "StereoSettings",
    "detect_markers",
    "load_calibration",
]
