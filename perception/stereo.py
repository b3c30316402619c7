"""Stereo ArUco marker detection: 3-D centre and normal of each marker seen by both head cameras.

Pipeline, per stereo pair (numpy + OpenCV, no simulator):

1. detect markers of the calibration's dictionary in each image (``CORNER_REFINE_SUBPIX``);
2. match left and right detections by id (several markers of one id: by epipolar consistency);
3. refine the corners on the marker edges, undistort them with the calibration, and check the
   epipolar constraint;
4. triangulate the 4 corners (``cv2.triangulatePoints`` with P_l = K_l [I|0], P_r = K_r [R|T]);
5. if the marker size is known, fit the marker's pose to both views at once (a square of that size,
   6 parameters, least squares on the 16 corner coordinates), started from the best of the
   IPPE_SQUARE PnP solutions of each view and the triangulated corners. At 2 m a 6 cm baseline gives
   15 px of disparity, so depth from disparity alone is good to ~1 % only with perfect corners; the
   known size pins the scale, the two views pin the orientation;
6. reject pairs whose views disagree (epipolar error, reprojection error, or a triangulated size far
   from the configured one).

All 3-D results are in the **left camera frame** (OpenCV: x right, y down, z forward), metres.
Marker frame (OpenCV ArUco): origin at the centre, x to the marker's right, y up, z out of the
printed face (towards a viewer who can read it); corners are ordered top-left, top-right,
bottom-right, bottom-left as seen on the marker.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable
from dataclasses import dataclass, field
from typing import Any

import cv2
import numpy as np

from aerohumanoid.perception.calibration import StereoCalibration, undistort_points
from aerohumanoid.perception.corners import refine_square_corners


@dataclass(frozen=True)
class StereoSettings:
    """Acceptance thresholds and detector tuning."""

    max_epipolar_error: float = 2.0
    """px, mean distance of matched corners to their epipolar lines (both images) above which a pair
    is rejected as a mismatch."""
    max_reprojection_error: float = 2.0
    """px, RMS reprojection error of the final marker model over both views above which it is
    rejected."""
    size_tolerance: float = 0.3
    """fraction; triangulated side length outside marker_size × (1 ± this) is rejected."""
    marker_size: float | None = None
    """m, side of the black square; None: take the calibration's ``marker_size``."""
    use_known_size: bool = True
    """Fit a square of the known size to both views (step 5); False: triangulation only."""
    corner_refinement_win_size: int = 5
    """px, half-window of the sub-pixel corner refinement."""
    corner_refinement_min_accuracy: float = 0.01
    """px, stop criterion of the sub-pixel corner refinement."""
    edge_refinement: bool = True
    """Refine the corners further by fitting lines to the marker's edges
    (:mod:`aerohumanoid.perception.corners`): removes cornerSubPix's inward bias."""
    max_edge_shift: float = 1.5
    """px, an edge-refined corner farther than this from its cornerSubPix estimate is not used
    (the sub-pixel corners are kept for that marker)."""


@dataclass(frozen=True)
class MarkerDetection:
    """One marker seen by both cameras; positions in the left camera frame (OpenCV axes), metres."""

    id: int
    position: np.ndarray
    """(3,) m, marker centre."""
    normal: np.ndarray
    """(3,) unit normal of the printed face, pointing towards the camera (position · normal < 0)."""
    rotation: np.ndarray
    """(3, 3) marker frame in the left camera frame: columns are the marker's x, y, z (= normal)."""
    side_length: float
    """m, mean side of the triangulated (stereo-only) corners."""
    reprojection_error: float
    """px, RMS over the 8 corners (both views) of the final model."""
    epipolar_error: float
    """px, mean distance of the matched corners to their epipolar lines."""
    corners_left: np.ndarray
    """(4, 2) px, detected corners in the left image (as detected, distorted)."""
    corners_right: np.ndarray
    """(4, 2) px, detected corners in the right image."""
    corners_3d: np.ndarray
    """(4, 3) m, corners of the final model in the left camera frame."""
    used_known_size: bool = False
    """Whether the model was fitted with the known marker size (else: triangulated corners)."""

    @property
    def distance(self) -> float:
        """m, range from the left optical centre to the marker centre."""
        return float(np.linalg.norm(self.position))

    def to_dict(self) -> dict[str, Any]:
        """JSON-friendly summary: id, position (m), normal, reprojection_error (px), side_length (m)."""
        return {
            "id": self.id,
            "position": [round(float(x), 6) for x in self.position],
            "normal": [round(float(x), 6) for x in self.normal],
            "reprojection_error": round(self.reprojection_error, 4),
            "side_length": round(self.side_length, 6),
        }


@dataclass(frozen=True)
class Rejection:
    """A marker id seen in one or both views that did not become a detection, and why."""

    id: int
    reason: str
    """``left_only``, ``right_only``, ``filtered``, ``epipolar``, ``reprojection``, ``size``,
    ``behind`` or ``degenerate``."""
    detail: str = ""


@dataclass(frozen=True)
class StereoResult:
    """Everything :meth:`StereoMarkerDetector.analyse` found."""

    markers: list[MarkerDetection]
    rejections: list[Rejection] = field(default_factory=list)
    left_ids: list[int] = field(default_factory=list)
    right_ids: list[int] = field(default_factory=list)


def marker_model(size: float) -> np.ndarray:
    """(4, 3) m, corners of a square marker of side ``size`` in its own frame (ArUco order, z = 0)."""
    h = size / 2.0
    return np.array([[-h, h, 0.0], [h, h, 0.0], [h, -h, 0.0], [-h, -h, 0.0]])


def _to_gray(image: np.ndarray) -> np.ndarray:
    if image.ndim == 2:
        return image
    if image.ndim == 3 and image.shape[2] == 3:
        return cv2.cvtColor(image, cv2.COLOR_RGB2GRAY)
    if image.ndim == 3 and image.shape[2] == 4:
        return cv2.cvtColor(image, cv2.COLOR_RGBA2GRAY)
    raise ValueError(f"expected an HxW, HxWx3 or HxWx4 image, got shape {image.shape}")


def _project(p: np.ndarray, pts: np.ndarray) -> np.ndarray:
    """(N, 2) px: (N, 3) points through a (3, 4) projection."""
    h = pts @ p[:, :3].T + p[:, 3]
    return h[:, :2] / h[:, 2:3]


def _rodrigues(rvec: np.ndarray) -> np.ndarray:
    return cv2.Rodrigues(np.asarray(rvec, dtype=float).reshape(3, 1))[0]


class StereoMarkerDetector:
    """Detects ArUco markers in stereo pairs of the calibrated head camera.

    Construct once (it holds two OpenCV detectors), then call :meth:`detect` per pair.
    """

    def __init__(self, calib: StereoCalibration, settings: StereoSettings | None = None) -> None:
        self.calib = calib
        self.settings = settings or StereoSettings()
        size = self.settings.marker_size if self.settings.marker_size is not None else calib.marker_size
        self.marker_size: float | None = size
        params = cv2.aruco.DetectorParameters()
        params.cornerRefinementMethod = cv2.aruco.CORNER_REFINE_SUBPIX
        params.cornerRefinementWinSize = int(self.settings.corner_refinement_win_size)
        params.cornerRefinementMinAccuracy = float(self.settings.corner_refinement_min_accuracy)
        params.cornerRefinementMaxIterations = 50
        dictionary = calib.aruco_dictionary()
        self._detectors = (cv2.aruco.ArucoDetector(dictionary, params),
                           cv2.aruco.ArucoDetector(dictionary, params))
        self._p_left = calib.projection_left
        self._p_right = calib.projection_right
        self._f = calib.fundamental
        self._cells = dictionary.markerSize + 2

    # -- images -----------------------------------------------------------------------------
    def detect_view(self, image: np.ndarray, right: bool = False) -> tuple[np.ndarray, np.ndarray]:
        """Markers in one image: corners (N, 4, 2) px as detected, ids (N,) int.

        ``image``: HxW gray or HxWx3 RGB (HxWx4 RGBA) uint8 of the calibration's image size.
        """
        return self._detect_gray(self._gray(image), right)

    def _gray(self, image: np.ndarray) -> np.ndarray:
        gray = _to_gray(np.asarray(image))
        w, h = self.calib.image_size
        if gray.shape != (h, w):
            raise ValueError(f"image is {gray.shape[1]}x{gray.shape[0]} px, the calibration is {w}x{h}")
        if gray.dtype != np.uint8:
            raise ValueError(f"expected a uint8 image, got {gray.dtype}")
        return gray

    def _ideal(self, gray: np.ndarray, corners: np.ndarray, right: bool) -> np.ndarray:
        """(4, 2) ideal px of one marker's corners: edge-refined if enabled and sane, else undistorted."""
        und = self._undistort(corners, right)
        if not self.settings.edge_refinement:
            return und
        k = self.calib.k_right if right else self.calib.k_left
        d = self.calib.d_right if right else self.calib.d_left
        ref = refine_square_corners(gray, corners, k, d, self._cells)
        if ref is None or np.max(np.linalg.norm(ref - und, axis=1)) > self.settings.max_edge_shift:
            return und
        return ref

    def _detect_gray(self, gray: np.ndarray, right: bool) -> tuple[np.ndarray, np.ndarray]:
        corners, ids, _ = self._detectors[int(right)].detectMarkers(gray)
        if ids is None or len(ids) == 0:
            return np.zeros((0, 4, 2)), np.zeros((0,), dtype=int)
        return (np.asarray(corners, dtype=float).reshape(-1, 4, 2),
                np.asarray(ids, dtype=int).ravel())

    def detect(self, left: np.ndarray, right: np.ndarray, ids: Iterable[int] | None = None
               ) -> list[MarkerDetection]:
        """Markers seen consistently by both cameras (sorted by id); ``ids`` keeps only those ids. The
        result goes to the listeners too (:func:`deliver`)."""
        result = self.analyse(left, right, ids)
        deliver(result)
        return result.markers

    def analyse(self, left: np.ndarray, right: np.ndarray, ids: Iterable[int] | None = None
                ) -> StereoResult:
        """Like :meth:`detect`, also reporting what each view saw and why markers were rejected."""
        gl, gr = self._gray(left), self._gray(right)
        cl, il = self._detect_gray(gl, right=False)
        cr, ir = self._detect_gray(gr, right=True)
        ul = np.array([self._ideal(gl, c, right=False) for c in cl]).reshape(-1, 4, 2)
        ur = np.array([self._ideal(gr, c, right=True) for c in cr]).reshape(-1, 4, 2)
        return self.match(cl, il, cr, ir, ids, ul, ur)

    # -- geometry ---------------------------------------------------------------------------
    def match(self, corners_left: np.ndarray, ids_left: np.ndarray, corners_right: np.ndarray,
              ids_right: np.ndarray, ids: Iterable[int] | None = None,
              ideal_left: np.ndarray | None = None, ideal_right: np.ndarray | None = None) -> StereoResult:
        """Pair per-view detections by id and estimate each pair.

        ``corners_*`` (N, 4, 2) px as detected, ``ids_*`` (N,); ``ideal_*`` (N, 4, 2) their ideal
        (undistorted, possibly refined) positions, None to undistort ``corners_*``.
        """
        if ideal_left is None:
            ideal_left = np.array([self._undistort(c, False) for c in corners_left]).reshape(-1, 4, 2)
        if ideal_right is None:
            ideal_right = np.array([self._undistort(c, True) for c in corners_right]).reshape(-1, 4, 2)
        wanted = None if ids is None else {int(i) for i in ids}
        markers: list[MarkerDetection] = []
        rejections: list[Rejection] = []
        left_ids = sorted(int(i) for i in ids_left)
        right_ids = sorted(int(i) for i in ids_right)
        for mid in sorted(set(left_ids) | set(right_ids)):
            li = [k for k, i in enumerate(ids_left) if i == mid]
            ri = [k for k, i in enumerate(ids_right) if i == mid]
            if wanted is not None and mid not in wanted:
                rejections.append(Rejection(mid, "filtered"))
                continue
            if not ri:
                rejections.append(Rejection(mid, "left_only", "not detected in the right image"))
                continue
            if not li:
                rejections.append(Rejection(mid, "right_only", "not detected in the left image"))
                continue
            # Several markers with this id: pair greedily by epipolar consistency.
            und_l = [ideal_left[k] for k in li]
            und_r = [ideal_right[k] for k in ri]
            costs = sorted((self._epipolar_error(a, b), i, j)
                           for i, a in enumerate(und_l) for j, b in enumerate(und_r))
            used_l: set[int] = set()
            used_r: set[int] = set()
            for _, i, j in costs:
                if i in used_l or j in used_r:
                    continue
                used_l.add(i)
                used_r.add(j)
                res = self.estimate(mid, corners_left[li[i]], corners_right[ri[j]], und_l[i], und_r[j])
                (markers if isinstance(res, MarkerDetection) else rejections).append(res)
        markers.sort(key=lambda m: (m.id, m.distance))
        return StereoResult(markers, rejections, left_ids, right_ids)

    def _undistort(self, corners: np.ndarray, right: bool) -> np.ndarray:
        """(4, 2) ideal (undistorted) px of detected corners."""
        k = self.calib.k_right if right else self.calib.k_left
        d = self.calib.d_right if right else self.calib.d_left
        return undistort_points(corners, k, d)

    def _epipolar_error(self, ul: np.ndarray, ur: np.ndarray) -> float:
        """px, mean symmetric point-to-epipolar-line distance of ideal corners (4, 2) each."""
        hl = np.hstack([ul, np.ones((len(ul), 1))])
        hr = np.hstack([ur, np.ones((len(ur), 1))])
        lr = hl @ self._f.T  # epipolar lines in the right image
        ll = hr @ self._f  # in the left image
        num = np.abs(np.sum(hr * lr, axis=1))
        dr = num / np.maximum(np.hypot(lr[:, 0], lr[:, 1]), 1e-12)
        dl = num / np.maximum(np.hypot(ll[:, 0], ll[:, 1]), 1e-12)
        return float(np.mean(0.5 * (dl + dr)))

    def _reprojection(self, pts: np.ndarray, ul: np.ndarray, ur: np.ndarray) -> float:
        el = _project(self._p_left, pts) - ul
        er = _project(self._p_right, pts) - ur
        return float(np.sqrt(np.mean(np.concatenate([np.sum(el**2, 1), np.sum(er**2, 1)]))))

    def triangulate(self, ul: np.ndarray, ur: np.ndarray) -> np.ndarray:
        """(N, 3) m, left frame: ideal (undistorted) pixel correspondences (N, 2) triangulated."""
        x = cv2.triangulatePoints(self._p_left, self._p_right, ul.T.astype(float), ur.T.astype(float))
        return (x[:3] / x[3]).T

    def estimate(self, marker_id: int, corners_left: np.ndarray, corners_right: np.ndarray,
                 ideal_left: np.ndarray | None = None, ideal_right: np.ndarray | None = None
                 ) -> MarkerDetection | Rejection:
        """3-D marker from one matched pair of corner sets ((4, 2) px each, as detected).

        ``ideal_*`` (4, 2) px: the same corners undistorted (and refined); None: undistort them.
        """
        cl = np.asarray(corners_left, dtype=float).reshape(4, 2)
        cr = np.asarray(corners_right, dtype=float).reshape(4, 2)
        ul = self._undistort(cl, right=False) if ideal_left is None else np.asarray(ideal_left, float)
        ur = self._undistort(cr, right=True) if ideal_right is None else np.asarray(ideal_right, float)
        s = self.settings
        epi = self._epipolar_error(ul, ur)
        if epi > s.max_epipolar_error:
            return Rejection(marker_id, "epipolar", f"epipolar error {epi:.2f} px > {s.max_epipolar_error}")
        tri = self.triangulate(ul, ur)
        if not np.all(np.isfinite(tri)) or np.any(tri[:, 2] <= 0):
            return Rejection(marker_id, "behind", "triangulated corners not in front of the camera")
        side = float(np.mean(np.linalg.norm(tri - np.roll(tri, -1, axis=0), axis=1)))
        size = self.marker_size
        if size is not None and abs(side / size - 1.0) > s.size_tolerance:
            return Rejection(marker_id, "size",
                             f"triangulated side {side:.3f} m vs marker_size {size:.3f} m")
        if size is not None and s.use_known_size:
            pose = self._fit_known_size(ul, ur, tri, size)
            if pose is None:
                return Rejection(marker_id, "degenerate", "no pose fits both views")
            rot, centre = pose
            pts = marker_model(size) @ rot.T + centre
            used = True
        else:
            rot, centre = _square_frame(tri)
            pts = tri
            used = False
        err = self._reprojection(pts, ul, ur)
        if err > s.max_reprojection_error:
            return Rejection(marker_id, "reprojection",
                             f"reprojection error {err:.2f} px > {s.max_reprojection_error}")
        normal = rot[:, 2].copy()
        if float(normal @ centre) > 0.0:  # a readable marker faces the camera; guard numerical flips
            normal = -normal
        return MarkerDetection(
            id=int(marker_id), position=centre, normal=normal, rotation=rot, side_length=side,
            reprojection_error=err, epipolar_error=epi, corners_left=cl, corners_right=cr,
            corners_3d=pts, used_known_size=used,
        )

    def _fit_known_size(self, ul: np.ndarray, ur: np.ndarray, tri: np.ndarray, size: float
                        ) -> tuple[np.ndarray, np.ndarray] | None:
        """(R (3, 3), centre (3,)) of a square of side ``size`` best reprojecting into both views."""
        model = marker_model(size)
        c = self.calib
        candidates: list[tuple[np.ndarray, np.ndarray]] = [_square_frame(tri, size)]
        for corners, k, right in ((ul, c.k_left, False), (ur, c.k_right, True)):
            try:  # on ideal corners: no distortion left to model
                n, rvecs, tvecs, _ = cv2.solvePnPGeneric(
                    model, corners.reshape(4, 1, 2), k, None, flags=cv2.SOLVEPNP_IPPE_SQUARE)
            except cv2.error:
                continue
            for rv, tv in zip(rvecs[:n], tvecs[:n], strict=True):
                r = _rodrigues(rv)
                t = np.asarray(tv, dtype=float).ravel()
                if right:  # the right camera's pose of the marker, back in the left frame
                    r, t = c.r.T @ r, c.r.T @ (t - c.t)
                candidates.append((r, t))
        best = min(candidates, key=lambda rt: self._reprojection(model @ rt[0].T + rt[1], ul, ur))
        return self._refine(best[0], best[1], model, ul, ur)

    def _refine(self, r0: np.ndarray, t0: np.ndarray, model: np.ndarray, ul: np.ndarray, ur: np.ndarray,
                iterations: int = 15) -> tuple[np.ndarray, np.ndarray] | None:
        """Levenberg–Marquardt on (rotation increment, translation): reprojection in both views."""
        obs = np.concatenate([ul.ravel(), ur.ravel()])

        def residual(rot: np.ndarray, t: np.ndarray) -> np.ndarray:
            pts = model @ rot.T + t
            return np.concatenate([_project(self._p_left, pts).ravel(),
                                   _project(self._p_right, pts).ravel()]) - obs

        rot, t = r0.copy(), np.asarray(t0, dtype=float).copy()
        res = residual(rot, t)
        cost = float(res @ res)
        lam = 1e-3
        eps_r, eps_t = 1e-6, 1e-6
        for _ in range(iterations):
            jac = np.empty((res.size, 6))
            for i in range(3):
                dw = np.zeros(3)
                dw[i] = eps_r
                jac[:, i] = (residual(_rodrigues(dw) @ rot, t) - res) / eps_r
                dt = np.zeros(3)
                dt[i] = eps_t
                jac[:, 3 + i] = (residual(rot, t + dt) - res) / eps_t
            a = jac.T @ jac
            g = jac.T @ res
            improved = False
            for _ in range(6):
                try:
                    step = -np.linalg.solve(a + lam * np.diag(np.diag(a) + 1e-12), g)
                except np.linalg.LinAlgError:
                    return None
                rot_n = _rodrigues(step[:3]) @ rot
                t_n = t + step[3:]
                res_n = residual(rot_n, t_n)
                cost_n = float(res_n @ res_n)
                if cost_n < cost:
                    rot, t, res, lam = rot_n, t_n, res_n, max(lam / 10.0, 1e-9)
                    improved = cost - cost_n > 1e-12 * max(cost, 1e-30)
                    cost = cost_n
                    break
                lam *= 10.0
            if not improved:
                break
        if t[2] <= 0:
            return None
        u, _, vt = np.linalg.svd(rot)  # re-orthonormalise (float32 round-off in OpenCV's PnP)
        return u @ vt, t


def _square_frame(pts: np.ndarray, size: float | None = None) -> tuple[np.ndarray, np.ndarray]:
    """(R (3, 3), centre (3,)) of the marker frame best fitting 4 corners (4, 3) in ArUco order.

    With ``size``, R and centre are the rigid (Kabsch) fit of a square of that side; without, the
    frame of the plane through the corners (x along the top/bottom edges, z out of the face).
    """
    centre = pts.mean(axis=0)
    if size is not None:
        m = marker_model(size)
        u, _, vt = np.linalg.svd((pts - centre).T @ m)
        d = np.sign(np.linalg.det(u @ vt))
        return u @ np.diag([1.0, 1.0, d]) @ vt, centre
    x = (pts[1] - pts[0]) + (pts[2] - pts[3])
    y = (pts[0] - pts[3]) + (pts[1] - pts[2])
    z = np.cross(x, y)
    z /= np.linalg.norm(z)
    x = x - (x @ z) * z
    x /= np.linalg.norm(x)
    return np.column_stack([x, np.cross(z, x), z]), centre


_listeners: list[Callable[[StereoResult], None]] = []


def add_listener(fn: Callable[[StereoResult], None]) -> None:
    """Have ``fn(result)`` called with every result perception hands to a behaviour (the record,
    docs/recording.md), on the thread that hands it over: the control loop's."""
    _listeners.append(fn)


def remove_listener(fn: Callable[[StereoResult], None]) -> None:
    if fn in _listeners:
        _listeners.remove(fn)


def deliver(result: StereoResult) -> None:
    """Give ``result`` to the listeners: :meth:`StereoMarkerDetector.detect` does, and whoever runs
    ``analyse`` off the control loop (behaviors/perceive.py) does when the loop takes the result."""
    for fn in list(_listeners):
        fn(result)


def detect_markers(left: np.ndarray, right: np.ndarray, calib: StereoCalibration,
                   ids: Iterable[int] | None = None) -> list[MarkerDetection]:
    """One-shot :meth:`StereoMarkerDetector.detect` (build the detector once when calling often)."""
    return StereoMarkerDetector(calib).detect(left, right, ids)


__all__ = [
    "MarkerDetection",
    "Rejection",
    "StereoMarkerDetector",
    "StereoResult",
    "StereoSettings",
    "detect_markers",
    "marker_model",
]
