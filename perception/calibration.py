"""Stereo calibration of the head camera: a checked YAML file in OpenCV conventions.

File format (all keys but ``marker_size`` required, unknown keys are errors)::

    image_size: [640, 480]          # [w, h] px
    K_left:  [[fx, 0, cx], [0, fy, cy], [0, 0, 1]]   # px
    dist_left: [k1, k2, p1, p2, k3]  # OpenCV order; 4, 5, 8, 12 or 14 values (or [] for none)
    K_right: ...
    dist_right: ...
    R: [[...], [...], [...]]        # rotation, right camera from left: x_r = R x_l + T
    T: [tx, ty, tz]                 # m, same transform (≈ [-baseline, 0, 0] for a side-by-side pair)
    dictionary: DICT_4X4_50         # a cv2.aruco predefined dictionary
    marker_size: 0.10               # m, side of the black square (optional)

Camera frames are OpenCV's: x right, y down, z forward (optical axis), origin at the optical centre.

Values that no camera has are refused (see the ``*_RANGE`` constants): a focal length outside
0.05–100 × the image's larger side (a > 170° fisheye to a < 1° telephoto), a principal point off
the image, a baseline under 1 mm or over 10 m, a marker under 1 mm or over 10 m; booleans are not
numbers. A file is read only if it is a regular file of at most 1 MiB of UTF-8 text; every error
names the file, and the line and column of the value where YAML gives one (``FILE:LINE:COL: ...``).
"""

from __future__ import annotations

import os
import stat
from functools import cached_property
from pathlib import Path
from typing import Any

import cv2
import numpy as np
import yaml
from pydantic import BaseModel, ConfigDict, ValidationError, field_validator, model_validator

from aerohumanoid.control.yamlio import compose, safe_load

DEFAULT_CALIBRATION = Path(__file__).with_name("head_camera.yaml")
"""The head stereo camera shipped with the package (640×480, 6 cm baseline, DICT_4X4_50)."""

_DIST_LENGTHS = (0, 4, 5, 8, 12, 14)
IMAGE_SIZE_RANGE = (16, 16384)
"""px, each of width and height."""
FOCAL_RANGE = (0.05, 100.0)
"""× the image's larger side: a focal length of 0.05 w is a > 170° fisheye, 100 w a < 0.6° telephoto."""
ASPECT_RANGE = (0.5, 2.0)
"""fy / fx (pixel aspect)."""
BASELINE_RANGE = (0.001, 10.0)
"""m, distance between the two optical centres."""
MARKER_RANGE = (0.001, 10.0)
"""m, side of a marker's black square."""
DISTORTION_MAX = 1000.0
"""largest |coefficient| accepted (real lenses, rational model included, stay far below)."""
MAX_FILE_BYTES = 1 << 20
"""A calibration file is ~1 kB; anything over 1 MiB is not one (and is not read)."""


class CalibrationError(ValueError):
    """A calibration file that cannot be read or does not make sense; ``str()`` names the file.

    ``problems``: (line, col, message) of each problem, line/col 0 when unknown; ``str()`` gives
    ``FILE:LINE:COL: message`` (``FILE: message`` without a position), joined by ``"; "``.
    """

    def __init__(self, source: str, message: str | list[tuple[int, int, str]]) -> None:
        self.source = source
        self.problems = [(0, 0, message)] if isinstance(message, str) else list(message)
        self.message = "; ".join(m for _, _, m in self.problems)
        super().__init__("; ".join(f"{source}:{ln}:{col}: {m}" if ln else f"{source}: {m}"
                                   for ln, col, m in self.problems))


def aruco_dictionary(name: str) -> cv2.aruco.Dictionary:
    """The predefined cv2.aruco dictionary called ``name`` (e.g. ``"DICT_4X4_50"``); KeyError if none."""
    if not name.startswith("DICT_") or not isinstance(getattr(cv2.aruco, name, None), int):
        raise KeyError(name)
    return cv2.aruco.getPredefinedDictionary(getattr(cv2.aruco, name))


_UNDISTORT_CRITERIA = (cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 40, 1e-9)


def undistort_points(points: np.ndarray, k: np.ndarray, dist: np.ndarray | None) -> np.ndarray:
    """(N, 2) ideal (undistorted) px of image points (N, 2) px of a camera ``k`` (3, 3), ``dist``.

    Iterates to convergence (OpenCV's default 5 iterations leave ~0.1 px at the image corners with
    strong distortion); works with OpenCV 4 (``undistortPointsIter``) and 5 (``criteria=``).
    """
    pts = np.asarray(points, dtype=np.float64).reshape(-1, 1, 2)
    if dist is None or not np.any(dist):
        return pts.reshape(-1, 2).copy()
    d = np.asarray(dist, dtype=np.float64)
    if hasattr(cv2, "undistortPointsIter"):
        out = cv2.undistortPointsIter(pts, k, d, None, k, _UNDISTORT_CRITERIA)
    else:
        out = cv2.undistortPoints(pts, k, d, None, None, k, criteria=_UNDISTORT_CRITERIA)
    return out.reshape(-1, 2)


def _reject_non_numbers(value: Any, what: str) -> None:
    """ValueError if ``value`` (a number or nested lists of them) holds a bool, a string or None."""
    if isinstance(value, (list, tuple)):
        for v in value:
            _reject_non_numbers(v, what)
    elif isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
        raise ValueError(f"{what} must hold numbers, got {value!r}")


def _matrix(value: Any, rows: int, cols: int, what: str) -> tuple[tuple[float, ...], ...]:
    _reject_non_numbers(value, what)
    a = np.asarray(value, dtype=float)
    if a.shape != (rows, cols):
        raise ValueError(f"{what} must be {rows}x{cols}, got shape {list(a.shape)}")
    if not np.all(np.isfinite(a)):
        raise ValueError(f"{what} has non-finite entries")
    return tuple(tuple(float(x) for x in row) for row in a)


class StereoCalibration(BaseModel):
    """Intrinsics of both cameras, their relative pose, and the marker dictionary (frozen).

    Arrays are stored as tuples (hashable, YAML-friendly); the ``k_left``, ``t`` … properties give
    numpy views in OpenCV shapes.
    """

    model_config = ConfigDict(extra="forbid", frozen=True, populate_by_name=True)

    image_size: tuple[int, int]
    """[w, h] px."""
    K_left: tuple[tuple[float, ...], ...]
    """3×3 px, left intrinsic matrix."""
    dist_left: tuple[float, ...] = ()
    """OpenCV distortion coefficients of the left camera (k1, k2, p1, p2[, k3, ...])."""
    K_right: tuple[tuple[float, ...], ...]
    """3×3 px, right intrinsic matrix."""
    dist_right: tuple[float, ...] = ()
    R: tuple[tuple[float, ...], ...]
    """3×3 rotation, right camera from left: x_r = R x_l + T."""
    T: tuple[float, float, float]
    """(3,) m, right camera from left."""
    dictionary: str = "DICT_4X4_50"
    """cv2.aruco predefined dictionary name."""
    marker_size: float | None = None
    """m, side of the markers' black square; None if unknown (then only triangulation sizes them)."""

    @field_validator("image_size", mode="before")
    @classmethod
    def _size_numbers(cls, v: Any) -> Any:
        if isinstance(v, (list, tuple)):
            _reject_non_numbers(v, "image_size")
        return v

    @field_validator("image_size")
    @classmethod
    def _size(cls, v: tuple[int, int]) -> tuple[int, int]:
        lo, hi = IMAGE_SIZE_RANGE
        if not (lo <= v[0] <= hi and lo <= v[1] <= hi):
            raise ValueError(f"image_size must be [w, h] with each {lo}..{hi} px, got {list(v)}")
        return v

    @field_validator("K_left", "K_right", mode="before")
    @classmethod
    def _k(cls, v: Any) -> tuple[tuple[float, ...], ...]:
        k = _matrix(v, 3, 3, "intrinsic matrix")
        a = np.asarray(k)
        if a[0, 0] <= 0 or a[1, 1] <= 0:
            raise ValueError(f"focal lengths must be positive, got fx={a[0, 0]}, fy={a[1, 1]}")
        if not np.allclose(a[2], [0.0, 0.0, 1.0]) or a[1, 0] != 0.0:
            raise ValueError("intrinsic matrix must be [[fx, s, cx], [0, fy, cy], [0, 0, 1]]")
        return k

    @field_validator("dist_left", "dist_right", mode="before")
    @classmethod
    def _dist(cls, v: Any) -> tuple[float, ...]:
        if v is None:
            return ()
        _reject_non_numbers(v, "distortion")
        a = np.asarray(v, dtype=float).ravel()
        if a.size not in _DIST_LENGTHS:
            raise ValueError(f"distortion must have one of {list(_DIST_LENGTHS)} coefficients, got {a.size}")
        if not np.all(np.isfinite(a)):
            raise ValueError("distortion has non-finite entries")
        if np.any(np.abs(a) > DISTORTION_MAX):
            raise ValueError(f"distortion coefficients must be within ±{DISTORTION_MAX:g}, got {a.tolist()}")
        return tuple(float(x) for x in a)

    @field_validator("R", mode="before")
    @classmethod
    def _rot(cls, v: Any) -> tuple[tuple[float, ...], ...]:
        r = _matrix(v, 3, 3, "R")
        a = np.asarray(r)
        if not np.allclose(a @ a.T, np.eye(3), atol=1e-6) or np.linalg.det(a) < 0:
            raise ValueError("R must be a rotation matrix (orthonormal, det +1)")
        return r

    @field_validator("T", mode="before")
    @classmethod
    def _t(cls, v: Any) -> tuple[float, float, float]:
        _reject_non_numbers(v, "T")
        a = np.asarray(v, dtype=float).ravel()
        if a.shape != (3,) or not np.all(np.isfinite(a)):
            raise ValueError(f"T must be 3 finite numbers (m), got {v!r}")
        return (float(a[0]), float(a[1]), float(a[2]))

    @field_validator("dictionary")
    @classmethod
    def _dict(cls, v: str) -> str:
        try:
            aruco_dictionary(v)
        except KeyError:
            raise ValueError(f"unknown ArUco dictionary {v!r} (expected a cv2.aruco name like DICT_4X4_50)"
                             ) from None
        return v

    @field_validator("marker_size", mode="before")
    @classmethod
    def _msize(cls, v: Any) -> float | None:
        if v is None:
            return None
        _reject_non_numbers(v, "marker_size")
        lo, hi = MARKER_RANGE
        if not (np.isfinite(float(v)) and lo <= float(v) <= hi):
            raise ValueError(f"marker_size must be between {lo} and {hi} m, got {v}")
        return float(v)

    @model_validator(mode="after")
    def _plausible(self) -> StereoCalibration:
        b = float(np.linalg.norm(self.T))
        if b < 1e-9:
            raise ValueError("T: T is zero: the two cameras coincide, nothing can be triangulated")
        lo, hi = BASELINE_RANGE
        if not lo <= b <= hi:
            raise ValueError(f"T: baseline |T| = {b:.6g} m is not a stereo camera's ({lo}..{hi} m)")
        w, h = self.image_size
        for side, k in (("K_left", self.K_left), ("K_right", self.K_right)):
            fx, s, cx = k[0]
            fy, cy = k[1][1], k[1][2]
            flo, fhi = (f * max(w, h) for f in FOCAL_RANGE)
            if not (flo <= fx <= fhi and flo <= fy <= fhi):
                raise ValueError(f"{side}: focal lengths fx={fx:.6g}, fy={fy:.6g} px are not a camera's at "
                                 f"{w}x{h} px ({flo:.6g}..{fhi:.6g})")
            if not ASPECT_RANGE[0] <= fy / fx <= ASPECT_RANGE[1]:
                raise ValueError(f"{side}: fy/fx = {fy / fx:.3g} is not a pixel aspect "
                                 f"({ASPECT_RANGE[0]}..{ASPECT_RANGE[1]})")
            if abs(s) > 0.1 * fx:
                raise ValueError(f"{side}: skew {s:.6g} px is more than a tenth of fx")
            if not (-0.5 <= cx <= w - 0.5 and -0.5 <= cy <= h - 0.5):
                raise ValueError(f"{side}: principal point ({cx:.6g}, {cy:.6g}) px is off the {w}x{h} image")
        return self

    # numpy views (cached: the model is frozen)
    @cached_property
    def k_left(self) -> np.ndarray:
        """(3, 3) px."""
        return np.array(self.K_left, dtype=float)

    @cached_property
    def k_right(self) -> np.ndarray:
        """(3, 3) px."""
        return np.array(self.K_right, dtype=float)

    @cached_property
    def d_left(self) -> np.ndarray:
        """(n,) OpenCV distortion of the left camera (n may be 0)."""
        return np.array(self.dist_left, dtype=float)

    @cached_property
    def d_right(self) -> np.ndarray:
        """(n,) OpenCV distortion of the right camera."""
        return np.array(self.dist_right, dtype=float)

    @cached_property
    def r(self) -> np.ndarray:
        """(3, 3) right from left."""
        return np.array(self.R, dtype=float)

    @cached_property
    def t(self) -> np.ndarray:
        """(3,) m, right from left."""
        return np.array(self.T, dtype=float)

    @property
    def baseline(self) -> float:
        """m, distance between the optical centres."""
        return float(np.linalg.norm(self.T))

    @cached_property
    def T_right_left(self) -> np.ndarray:  # noqa: N802 - the frame name is the point
        """(4, 4) homogeneous transform taking left-camera points to the right-camera frame."""
        m = np.eye(4)
        m[:3, :3] = self.r
        m[:3, 3] = self.t
        return m

    @cached_property
    def projection_left(self) -> np.ndarray:
        """(3, 4) px, K_left [I | 0]: projects left-frame points to undistorted left pixels."""
        return self.k_left @ np.hstack([np.eye(3), np.zeros((3, 1))])

    @cached_property
    def projection_right(self) -> np.ndarray:
        """(3, 4) px, K_right [R | T]: projects left-frame points to undistorted right pixels."""
        return self.k_right @ np.hstack([self.r, self.t[:, None]])

    @cached_property
    def fundamental(self) -> np.ndarray:
        """(3, 3) F with x_r^T F x_l = 0 for undistorted pixel coordinates (homogeneous)."""
        tx = np.array([[0.0, -self.t[2], self.t[1]], [self.t[2], 0.0, -self.t[0]], [-self.t[1], self.t[0], 0.0]])
        return np.linalg.inv(self.k_right).T @ tx @ self.r @ np.linalg.inv(self.k_left)

    def aruco_dictionary(self) -> cv2.aruco.Dictionary:
        """The configured cv2.aruco dictionary."""
        return aruco_dictionary(self.dictionary)

    def scaled(self, factor: int) -> StereoCalibration:
        """The same cameras at ``factor``× resolution (pixel centres kept: c' = (c + 0.5) f − 0.5)."""
        def k(kk: np.ndarray) -> list[list[float]]:
            m = kk.copy()
            m[0, 0] *= factor
            m[1, 1] *= factor
            m[0, 1] *= factor
            m[0, 2] = (m[0, 2] + 0.5) * factor - 0.5
            m[1, 2] = (m[1, 2] + 0.5) * factor - 0.5
            return m.tolist()

        # validated afresh (model_copy would carry the cached numpy views over)
        return StereoCalibration.model_validate({
            **self.model_dump(),
            "image_size": (self.image_size[0] * factor, self.image_size[1] * factor),
            "K_left": k(self.k_left),
            "K_right": k(self.k_right),
        })


def _problems(err: ValidationError) -> list[tuple[str | None, str]]:
    """(top-level key or None, "key: message") of each validation error."""
    out: list[tuple[str | None, str]] = []
    for e in err.errors():
        loc = ".".join(str(x) for x in e["loc"])
        msg = e["msg"].removeprefix("Value error, ")
        if e["type"] == "extra_forbidden":
            msg = "unknown key"
        key = str(e["loc"][0]) if e["loc"] else None
        if key is None:  # a check across keys names the key it is about: "K_left: ..."
            head, sep, rest = msg.partition(": ")
            if sep and head in StereoCalibration.model_fields:
                key, loc, msg = head, head, rest
        out.append((key, f"{loc or '(file)'}: {msg}"))
    return out


def _validate(data: Any, source: str, where: dict[str, tuple[int, int]], top: tuple[int, int]
              ) -> StereoCalibration:
    if not isinstance(data, dict):
        raise CalibrationError(source, [(*top, f"expected a mapping of calibration keys, got {type(data).__name__}")])
    try:
        return StereoCalibration.model_validate(data)
    except ValidationError as err:
        raise CalibrationError(source, [(*where.get(key or "", top), msg) for key, msg in _problems(err)]
                               ) from None


def calibration_from_dict(data: Any, source: str = "<calibration>") -> StereoCalibration:
    """Checked calibration from a mapping (as loaded from YAML); raises :class:`CalibrationError`."""
    return _validate(data, source, {}, (0, 0))


def read_text_file(path: str | Path, max_bytes: int, what: str) -> str:
    """The UTF-8 text of the regular file ``path`` of at most ``max_bytes``; :class:`CalibrationError`
    naming the file otherwise (devices, FIFOs and directories are refused before being opened, so a
    read never blocks or runs without end)."""
    p = str(path)
    try:
        st = os.stat(p)
        if not stat.S_ISREG(st.st_mode):
            kind = "a directory" if stat.S_ISDIR(st.st_mode) else "not a regular file"
            raise CalibrationError(p, f"cannot read {what}: {kind}")
        if st.st_size > max_bytes:
            raise CalibrationError(p, f"cannot read {what}: {st.st_size} bytes, more than {max_bytes} (not a {what})")
        with open(p, "rb") as f:
            raw = f.read(max_bytes + 1)
    except OSError as err:
        raise CalibrationError(p, f"cannot read {what}: {err.strerror or err}") from None
    if len(raw) > max_bytes:
        raise CalibrationError(p, f"cannot read {what}: more than {max_bytes} bytes")
    try:
        return raw.decode("utf-8")
    except UnicodeDecodeError as err:
        line = raw[: err.start].count(b"\n") + 1
        col = err.start - (raw.rfind(b"\n", 0, err.start) + 1) + 1
        raise CalibrationError(p, [(line, col, f"not UTF-8 text (byte 0x{raw[err.start]:02x})")]) from None


def _key_positions(text: str, path: str) -> tuple[dict[str, tuple[int, int]], tuple[int, int]]:
    """(line, col) of each top-level key's value, and of the document, 1-based. A key given twice is
    an error at the second (YAML would keep the last: an intrinsic or T silently replaced)."""
    node = compose(text)
    if node is None:
        return {}, (1, 1)
    top = (node.start_mark.line + 1, node.start_mark.column + 1)
    if not isinstance(node, yaml.MappingNode):
        return {}, top
    where: dict[str, tuple[int, int]] = {}
    twice = []
    for k, v in node.value:
        key = str(k.value)
        if key in where:
            twice.append((k.start_mark.line + 1, k.start_mark.column + 1, f"'{key}' is given twice"))
        where[key] = (v.start_mark.line + 1, v.start_mark.column + 1)
    if twice:
        raise CalibrationError(path, twice)
    return where, top


def load_calibration(path: str | Path | None = None) -> StereoCalibration:
    """Load and check a stereo calibration YAML file (None: the shipped head camera).

    Raises :class:`CalibrationError` (with the file name, the line and column of each problem, and
    every problem found) if the file is missing, not a regular file, too large, not UTF-8, not
    YAML, or does not describe a plausible stereo camera.
    """
    p = str(path) if path is not None else str(DEFAULT_CALIBRATION)
    text = read_text_file(p, MAX_FILE_BYTES, "calibration")
    try:
        where, top = _key_positions(text, p)
        data = safe_load(text)
    except yaml.MarkedYAMLError as err:
        mark = err.problem_mark or err.context_mark
        pos = (mark.line + 1, mark.column + 1) if mark is not None else (0, 0)
        raise CalibrationError(p, [(*pos, f"not valid YAML: {err.problem or err}")]) from None
    except yaml.YAMLError as err:
        raise CalibrationError(p, f"not valid YAML: {err}") from None
    return _validate(data, p, where, top)


def save_calibration(calib: StereoCalibration, path: str | Path) -> None:
    """Write ``calib`` as YAML that :func:`load_calibration` reads back."""
    data = calib.model_dump()
    data = {k: (list(map(list, v)) if k.startswith(("K_", "R")) else list(v) if isinstance(v, tuple) else v)
            for k, v in data.items()}
    Path(path).write_text(yaml.safe_dump(data, sort_keys=False, default_flow_style=None), encoding="utf-8")


__all__ = [
    "DEFAULT_CALIBRATION",
    "CalibrationError",
    "StereoCalibration",
    "aruco_dictionary",
    "calibration_from_dict",
    "load_calibration",
    "read_text_file",
    "save_calibration",
    "undistort_points",
]
