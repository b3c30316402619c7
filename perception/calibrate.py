"""Stereo calibration of the head camera from views of a ChArUco board or a chessboard (OpenCV only).

Pipeline (docs/calibration.md):

1. find the board in every image: ChArUco with ``cv2.aruco.CharucoDetector.detectBoard`` (each
   interior chessboard corner with its id, so partial views count), a chessboard with
   ``cv2.findChessboardCornersSB`` (all interior corners or nothing);
2. a view is **usable** when both images show at least ``min_corners`` of the same corners, not all
   on one line;
3. each camera alone: ``cv2.calibrateCamera`` (fx, fy, cx, cy and k1, k2, p1, p2, k3; or without
   the tangential terms, ``distortion="radial"``, or none, ``"none"``);
4. the pair: ``cv2.stereoCalibrate`` on the corners both images share, started from step 3 and
   refining everything (``CALIB_USE_INTRINSIC_GUESS``) → R, T (m: the board's square size sets the
   scale) with x_r = R x_l + T, the convention of :mod:`aerohumanoid.perception.calibration`;
5. check: ``cv2.stereoRectify`` the pair and measure the rectified epipolar error, the mean
   |y_left − y_right| of every shared corner after rectification (0 for a perfect calibration).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any, Literal

import cv2
import numpy as np

from aerohumanoid.perception.calibration import StereoCalibration, aruco_dictionary, calibration_from_dict

BoardKind = Literal["charuco", "chessboard"]
Distortion = Literal["full", "radial", "none"]
DISTORTION_FLAGS: dict[str, int] = {
    "full": 0,  # k1, k2, p1, p2, k3
    "radial": cv2.CALIB_ZERO_TANGENT_DIST,  # k1, k2, k3
    "none": cv2.CALIB_FIX_K1 | cv2.CALIB_FIX_K2 | cv2.CALIB_FIX_K3 | cv2.CALIB_ZERO_TANGENT_DIST,
}
"""calibrateCamera / stereoCalibrate flags of each lens model."""
_CRITERIA = (cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 100, 1e-9)
CHESSBOARD_MIN_SQUARES = 4
"""fewest squares of a chessboard each way: cv2.findChessboardCornersSB refuses a grid of interior
corners (one fewer each way) that is not more than 2 wide and high."""


class CalibrateError(ValueError):
    """The views cannot give a calibration (too few usable, mismatched sizes …); says why."""


@dataclass(frozen=True)
class Board:
    """A calibration board: ``squares`` (columns, rows) of side ``square`` m; a ChArUco board's
    markers are ``marker`` m wide, from ``dictionary``."""

    kind: BoardKind
    squares: tuple[int, int]
    square: float
    marker: float | None = None
    dictionary: str = "DICT_4X4_50"

    def __post_init__(self) -> None:
        if self.kind not in ("charuco", "chessboard"):
            raise ValueError(f"board must be charuco or chessboard, got {self.kind!r}")
        if len(self.squares) != 2 or min(self.squares) < 2 or max(self.squares) > 100:
            raise ValueError(f"squares must be COLSxROWS with 2..100 each, got {self.squares}")
        if self.kind == "chessboard" and min(self.squares) < CHESSBOARD_MIN_SQUARES:
            raise ValueError(f"a chessboard needs at least {CHESSBOARD_MIN_SQUARES}x{CHESSBOARD_MIN_SQUARES} "
                             f"squares (OpenCV finds its interior corners only on a grid of at least "
                             f"{CHESSBOARD_MIN_SQUARES - 1}x{CHESSBOARD_MIN_SQUARES - 1}), got "
                             f"{self.squares[0]}x{self.squares[1]}")
        if not (np.isfinite(self.square) and 0.001 <= self.square <= 1.0):
            raise ValueError(f"square must be a side in m between 0.001 and 1, got {self.square}")
        if self.kind == "charuco":
            if self.marker is None or not (np.isfinite(self.marker) and 0 < self.marker < self.square):
                raise ValueError(f"a ChArUco board needs a marker side (m) smaller than its square "
                                 f"({self.square}), got {self.marker}")
            try:
                d = aruco_dictionary(self.dictionary)
            except KeyError:
                raise ValueError(f"unknown ArUco dictionary {self.dictionary!r}") from None
            need = (self.squares[0] * self.squares[1]) // 2
            if d.bytesList.shape[0] < need:
                raise ValueError(f"{self.dictionary} has {d.bytesList.shape[0]} markers, a "
                                 f"{self.squares[0]}x{self.squares[1]} ChArUco board needs {need}")

    @property
    def corners_grid(self) -> tuple[int, int]:
        """(columns, rows) of interior corners."""
        return self.squares[0] - 1, self.squares[1] - 1

    def object_points(self) -> np.ndarray:
        """(N, 3) float32 m, every interior corner in the board frame (id order, z = 0)."""
        if self.kind == "charuco":
            return np.asarray(self._charuco().getChessboardCorners(), dtype=np.float32).reshape(-1, 3)
        cols, rows = self.corners_grid
        g = np.zeros((rows * cols, 3), np.float32)
        g[:, :2] = np.mgrid[0:cols, 0:rows].T.reshape(-1, 2) * self.square
        return g

    def _charuco(self) -> cv2.aruco.CharucoBoard:
        return cv2.aruco.CharucoBoard(self.squares, float(self.square), float(self.marker),
                                      aruco_dictionary(self.dictionary))


@dataclass(frozen=True)
class Detection:
    """Corners of the board found in one image: ids (N,) into :meth:`Board.object_points`, px (N, 2)."""

    ids: np.ndarray
    points: np.ndarray


class BoardDetector:
    """Finds a :class:`Board` in grey images (build once, call :meth:`detect` per image)."""

    def __init__(self, board: Board) -> None:
        self.board = board
        self.object_points = board.object_points()
        if board.kind == "charuco":
            self._charuco = cv2.aruco.CharucoDetector(board._charuco())

    def detect(self, gray: np.ndarray) -> Detection:
        """The corners seen in ``gray`` (H, W) uint8 (an empty detection when none)."""
        if self.board.kind == "charuco":
            corners, ids, _, _ = self._charuco.detectBoard(gray)
            if ids is None or len(ids) == 0:
                return Detection(np.zeros(0, int), np.zeros((0, 2)))
            return Detection(np.asarray(ids, int).ravel(), np.asarray(corners, float).reshape(-1, 2))
        found, corners = cv2.findChessboardCornersSB(
            gray, self.board.corners_grid, flags=cv2.CALIB_CB_EXHAUSTIVE | cv2.CALIB_CB_ACCURACY)
        if not found:
            return Detection(np.zeros(0, int), np.zeros((0, 2)))
        pts = np.asarray(corners, float).reshape(-1, 2)
        return Detection(np.arange(len(pts)), pts)


@dataclass
class StereoCalibrationResult:
    """What :func:`calibrate_stereo` found, with its quality figures."""

    calibration: StereoCalibration
    rms_left: float
    """px, RMS reprojection error of the left camera alone (calibrateCamera)."""
    rms_right: float
    rms_stereo: float
    """px, RMS reprojection error of the joint stereo fit (stereoCalibrate), both cameras."""
    epipolar_error: float
    """px, mean |y_left − y_right| of the shared corners after rectification."""
    views_used: int
    views_total: int
    rejected: list[tuple[int, str]] = field(default_factory=list)
    """(view index, why) of every view that was not used."""
    intrinsics_std: tuple[tuple[float, ...], tuple[float, ...]] = ((), ())
    """px, standard deviations of (fx, fy, cx, cy) of the left and right camera alone, as
    calibrateCameraExtended estimates them: how well the views pin the intrinsics."""

    def summary(self) -> dict[str, Any]:
        """JSON-friendly figures: fx, fy, cx, cy of both cameras (px), baseline (m), errors (px)."""
        c = self.calibration
        cam = {side: {"fx": k[0, 0], "fy": k[1, 1], "cx": k[0, 2], "cy": k[1, 2],
                      **{f"{n}_std": v for n, v in zip(("fx", "fy", "cx", "cy"), std, strict=False)}}
               for side, k, std in (("left", c.k_left, self.intrinsics_std[0]),
                                    ("right", c.k_right, self.intrinsics_std[1]))}
        return {
            "views_used": self.views_used, "views_total": self.views_total,
            "rejected": [{"view": i, "reason": r} for i, r in self.rejected],
            "rms_left": round(self.rms_left, 4), "rms_right": round(self.rms_right, 4),
            "rms_stereo": round(self.rms_stereo, 4), "epipolar_error": round(self.epipolar_error, 4),
            "image_size": list(c.image_size), "baseline": round(c.baseline, 6),
            "cameras": {s: {k: round(float(v), 3) for k, v in d.items()} for s, d in cam.items()},
        }


def _gray(image: np.ndarray) -> np.ndarray:
    img = np.asarray(image)
    if img.dtype != np.uint8:
        raise CalibrateError(f"expected uint8 images, got {img.dtype}")
    if img.ndim == 2:
        return img
    if img.ndim == 3 and img.shape[2] == 3:
        return cv2.cvtColor(img, cv2.COLOR_RGB2GRAY)
    raise CalibrateError(f"expected HxW or HxWx3 images, got shape {img.shape}")


def _spread(points: np.ndarray) -> bool:
    """Whether (N, 2) points span a plane patch (not all on one line): 2nd singular value > 1 px."""
    c = points - points.mean(axis=0)
    return len(points) >= 3 and float(np.linalg.svd(c, compute_uv=False)[-1]) > np.sqrt(len(points))


def _same_order(left: Detection, right: Detection) -> Detection:
    """``right`` reordered like ``left``: a chessboard with an odd number of squares both ways looks
    the same turned by 180°, so the two cameras may number its corners from opposite ends; the two
    views of one pair are nearly alike, so the first corner must be near the first, not the last."""
    a, b = left.points, right.points
    if np.linalg.norm(a[0] - b[0]) > np.linalg.norm(a[0] - b[-1]):
        return Detection(right.ids, b[::-1].copy())
    return right


@dataclass
class _Views:
    """Board points gathered over the views: each camera's (all it saw) and the pairs' (shared)."""

    obj_l: list[np.ndarray] = field(default_factory=list)
    img_l: list[np.ndarray] = field(default_factory=list)
    obj_r: list[np.ndarray] = field(default_factory=list)
    img_r: list[np.ndarray] = field(default_factory=list)
    obj_s: list[np.ndarray] = field(default_factory=list)
    st_l: list[np.ndarray] = field(default_factory=list)
    st_r: list[np.ndarray] = field(default_factory=list)
    rejected: list[tuple[int, str]] = field(default_factory=list)

    def add(self, i: int, label: str, det: BoardDetector, dl: Detection, dr: Detection, min_corners: int) -> None:
        if det.board.kind == "chessboard" and len(dl.ids) and len(dr.ids):
            dr = _same_order(dl, dr)
        for d, obj, img in ((dl, self.obj_l, self.img_l), (dr, self.obj_r, self.img_r)):  # each camera: all
            if len(d.ids) >= min_corners and _spread(d.points):
                obj.append(det.object_points[d.ids])
                img.append(d.points.astype(np.float32))
        common, il, ir = np.intersect1d(dl.ids, dr.ids, return_indices=True)
        if len(common) < min_corners or not _spread(dl.points[il]):
            self.rejected.append((i, f"{label}: {len(dl.ids)} corners left, {len(dr.ids)} right, "
                                     f"{len(common)} shared (need {min_corners}, not on one line)"))
            return
        self.obj_s.append(det.object_points[common])
        self.st_l.append(dl.points[il].astype(np.float32))
        self.st_r.append(dr.points[ir].astype(np.float32))


def calibrate_stereo(pairs: Sequence[tuple[np.ndarray, np.ndarray]], board: Board, *,
                     names: Sequence[str] | None = None, min_views: int = 8, min_corners: int = 8,
                     dictionary: str | None = None, marker_size: float | None = None,
                     distortion: Distortion = "full") -> StereoCalibrationResult:
    """Calibrate the stereo pair from ``pairs`` of (left, right) images (grey or RGB uint8, all the
    same size) of ``board``.

    ``names``: a label per pair for messages (e.g. the file names); ``min_views``: fewest usable
    views accepted; ``min_corners``: fewest shared corners for a view to count; ``distortion``: the
    lens model (:data:`DISTORTION_FLAGS`). The calibration
    written carries ``dictionary`` (default: the board's) and ``marker_size`` (the mission
    markers' side, m, or None). Raises :class:`CalibrateError`.
    """
    if distortion not in DISTORTION_FLAGS:
        raise CalibrateError(f"distortion must be one of {sorted(DISTORTION_FLAGS)}, got {distortion!r}")
    labels = list(names) if names is not None else [f"view {i}" for i in range(len(pairs))]
    if len(labels) != len(pairs):
        raise CalibrateError(f"{len(labels)} names for {len(pairs)} views")
    det = BoardDetector(board)
    views = _Views()
    size: tuple[int, int] | None = None
    for i, (left, right) in enumerate(pairs):
        gl, gr = _gray(left), _gray(right)
        for g, side in ((gl, "left"), (gr, "right")):
            s = (g.shape[1], g.shape[0])
            if size is None:
                size = s
            elif s != size:
                raise CalibrateError(f"{labels[i]} ({side}): image is {s[0]}x{s[1]} px, "
                                     f"the first image is {size[0]}x{size[1]}")
        views.add(i, labels[i], det, det.detect(gl), det.detect(gr), min_corners)
    if size is None:
        raise CalibrateError("no images")
    n = len(views.obj_s)
    if n < min_views:
        raise CalibrateError(f"found {n} usable view{'s' if n != 1 else ''} of "
                             f"{len(pairs)} (need at least {min_views}): show the whole board to both "
                             "cameras, at several distances and tilts")
    return _solve(size, (views.obj_l, views.img_l), (views.obj_r, views.img_r),
                  (views.obj_s, views.st_l, views.st_r), len(pairs), views.rejected,
                  dictionary or board.dictionary, marker_size, DISTORTION_FLAGS[distortion])


def _solve(size: tuple[int, int], left: tuple[list, list], right: tuple[list, list],
           stereo: tuple[list, list, list], total: int, rejected: list[tuple[int, str]],
           dictionary: str, marker_size: float | None, flags: int) -> StereoCalibrationResult:
    rms_l, k_l, d_l, std_l = _single(size, *left, flags)
    rms_r, k_r, d_r, std_r = _single(size, *right, flags)
    obj_s, st_l, st_r = stereo
    out = cv2.stereoCalibrate(obj_s, st_l, st_r, k_l, d_l, k_r, d_r, size,
                              flags=cv2.CALIB_USE_INTRINSIC_GUESS | flags, criteria=_CRITERIA)
    rms_s, k_l, d_l, k_r, d_r, r, t = out[:7]
    t = np.asarray(t, float).ravel()
    epi = _rectified_epipolar_error(size, k_l, d_l, k_r, d_r, r, t, st_l, st_r)
    calib = calibration_from_dict({
        "image_size": list(size),
        "K_left": np.asarray(k_l).tolist(), "dist_left": np.asarray(d_l).ravel().tolist(),
        "K_right": np.asarray(k_r).tolist(), "dist_right": np.asarray(d_r).ravel().tolist(),
        "R": _orthonormal(np.asarray(r)).tolist(), "T": t.tolist(),
        "dictionary": dictionary, "marker_size": marker_size,
    }, "<calibration result>")
    return StereoCalibrationResult(calib, float(rms_l), float(rms_r), float(rms_s), epi, len(obj_s), total,
                                   rejected, (tuple(std_l.tolist()), tuple(std_r.tolist())))


def _single(size: tuple[int, int], obj: list[np.ndarray], img: list[np.ndarray], flags: int
            ) -> tuple[float, np.ndarray, np.ndarray, np.ndarray]:
    """RMS px, K (3, 3), distortion (5,), standard deviations of (fx, fy, cx, cy) px."""
    if len(obj) < 3:
        raise CalibrateError(f"only {len(obj)} views show enough of the board to one camera (need 3)")
    rms, k, d, _, _, std, _, _ = cv2.calibrateCameraExtended(obj, img, size, None, None, flags=flags,
                                                             criteria=_CRITERIA)
    return float(rms), np.asarray(k, float), np.asarray(d, float).ravel()[:5], np.asarray(std, float).ravel()[:4]


def _orthonormal(r: np.ndarray) -> np.ndarray:
    u, _, vt = np.linalg.svd(r)
    return u @ vt


def _rectified_epipolar_error(size: tuple[int, int], k_l: np.ndarray, d_l: np.ndarray, k_r: np.ndarray,
                              d_r: np.ndarray, r: np.ndarray, t: np.ndarray, st_l: list[np.ndarray],
                              st_r: list[np.ndarray]) -> float:
    r1, r2, p1, p2 = cv2.stereoRectify(k_l, d_l, k_r, d_r, size, r, t.reshape(3, 1), alpha=0)[:4]
    dy = []
    for a, b in zip(st_l, st_r, strict=True):
        ua = cv2.undistortPoints(a.reshape(-1, 1, 2), k_l, d_l, R=r1, P=p1).reshape(-1, 2)
        ub = cv2.undistortPoints(b.reshape(-1, 1, 2), k_r, d_r, R=r2, P=p2).reshape(-1, 2)
        dy.append(np.abs(ua[:, 1] - ub[:, 1]))
    return float(np.mean(np.concatenate(dy)))


__all__ = ["CHESSBOARD_MIN_SQUARES", "DISTORTION_FLAGS", "Board", "BoardDetector", "CalibrateError", "Detection",
           "StereoCalibrationResult", "calibrate_stereo"]
