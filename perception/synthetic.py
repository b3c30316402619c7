"""Synthetic stereo images of a planar marker with known pose (for tests and benchmarks).

The marker image is mapped into each view by the homography of its plane (cv2.projectPoints of its
outer corners + warpPerspective) at ``supersample``× resolution, lens distortion is applied there by
remapping, and the result is area-averaged down to the camera's resolution (which antialiases the
edges the way a real sensor integrates light over a pixel). Pure numpy/OpenCV.

Frames as in :mod:`aerohumanoid.perception.stereo`: the marker frame has x right, y up, z out of the
printed face; ``T_cam_marker`` (4, 4) maps marker-frame points (m) into the camera frame.
"""

from __future__ import annotations

import cv2
import numpy as np

from aerohumanoid.perception.calibration import StereoCalibration, aruco_dictionary, undistort_points

_MAP_CACHE: dict[tuple, tuple[np.ndarray, np.ndarray]] = {}


def marker_image(dictionary: str, marker_id: int, cell_pixels: int = 32, quiet_zone: int = 1) -> np.ndarray:
    """(S, S) uint8: the ArUco marker with a white margin of ``quiet_zone`` cells all round.

    ``cell_pixels`` px per marker cell; S = cell_pixels × (bits + 2 + 2 quiet_zone).
    """
    d = aruco_dictionary(dictionary)
    n = d.markerSize + 2
    img = cv2.aruco.generateImageMarker(d, int(marker_id), n * cell_pixels, borderBits=1)
    q = quiet_zone * cell_pixels
    return cv2.copyMakeBorder(img, q, q, q, q, cv2.BORDER_CONSTANT, value=255)


def plate_side(dictionary: str, marker_size: float, quiet_zone: int = 1) -> float:
    """m, side of the printed plate (marker + white margin) for a black square of ``marker_size``."""
    n = aruco_dictionary(dictionary).markerSize + 2
    return marker_size * (n + 2 * quiet_zone) / n


def pose(rotation: np.ndarray, translation: np.ndarray) -> np.ndarray:
    """(4, 4) homogeneous transform from a (3, 3) rotation and a (3,) translation."""
    m = np.eye(4)
    m[:3, :3] = rotation
    m[:3, 3] = np.asarray(translation, dtype=float).ravel()
    return m


def facing_pose(position: np.ndarray, yaw: float = 0.0, pitch: float = 0.0, roll: float = 0.0) -> np.ndarray:
    """(4, 4) T_cam_marker: marker at ``position`` (3,) m facing the camera, then tilted.

    ``yaw`` (about the camera's y axis), ``pitch`` (about x), ``roll`` (about the optical axis), rad,
    applied to the frontal orientation (marker x = camera x, marker y = −camera y).
    """
    frontal = np.diag([1.0, -1.0, -1.0])
    r = (cv2.Rodrigues(np.array([0.0, yaw, 0.0]))[0] @ cv2.Rodrigues(np.array([pitch, 0.0, 0.0]))[0]
         @ cv2.Rodrigues(np.array([0.0, 0.0, roll]))[0])
    return pose(r @ frontal, position)


def _distortion_map(k: np.ndarray, dist: np.ndarray, size: tuple[int, int]) -> tuple[np.ndarray, np.ndarray]:
    key = (k.tobytes(), dist.tobytes(), size)
    if key not in _MAP_CACHE:
        w, h = size
        u, v = np.meshgrid(np.arange(w, dtype=np.float32), np.arange(h, dtype=np.float32))
        pts = np.stack([u.ravel(), v.ravel()], axis=1)
        ideal = undistort_points(pts, k, dist).reshape(h, w, 2).astype(np.float32)
        _MAP_CACHE[key] = (ideal[..., 0].copy(), ideal[..., 1].copy())
    return _MAP_CACHE[key]


def render_view(marker: np.ndarray, side: float, T_cam_marker: np.ndarray, k: np.ndarray,  # noqa: N803
                dist: np.ndarray | None, image_size: tuple[int, int], supersample: int = 4,
                background: int = 150) -> np.ndarray:
    """(h, w) uint8: one camera's view of a square image ``marker`` printed ``side`` m wide.

    ``k`` (3, 3) px and ``dist`` (OpenCV coefficients or None) describe the camera at
    ``image_size`` = (w, h); the plate must lie in front of the camera.
    """
    s = int(supersample)
    w, h = image_size
    ks = k.astype(float).copy()
    ks[:2, :] *= s
    ks[0, 2] = (k[0, 2] + 0.5) * s - 0.5
    ks[1, 2] = (k[1, 2] + 0.5) * s - 0.5
    half = side / 2.0
    obj = np.array([[-half, half, 0.0], [half, half, 0.0], [half, -half, 0.0], [-half, -half, 0.0]])
    cam = obj @ T_cam_marker[:3, :3].T + T_cam_marker[:3, 3]
    if np.any(cam[:, 2] <= 1e-3):
        raise ValueError("the marker plate is not in front of the camera")
    dst = cam[:, :2] / cam[:, 2:3] * [ks[0, 0], ks[1, 1]] + ks[:2, 2]
    m = marker.shape[0]
    src = np.array([[-0.5, -0.5], [m - 0.5, -0.5], [m - 0.5, m - 0.5], [-0.5, m - 0.5]], dtype=np.float32)
    hom = cv2.getPerspectiveTransform(src, dst.astype(np.float32))
    canvas = np.full((h * s, w * s), background, dtype=np.uint8)
    cv2.warpPerspective(marker, hom, (w * s, h * s), dst=canvas, flags=cv2.INTER_LINEAR,
                        borderMode=cv2.BORDER_TRANSPARENT)
    if dist is not None and np.any(dist):
        mx, my = _distortion_map(ks, np.asarray(dist, dtype=float), (w * s, h * s))
        canvas = cv2.remap(canvas, mx, my, cv2.INTER_LINEAR, borderMode=cv2.BORDER_CONSTANT,
                           borderValue=background)
    if s == 1:
        return canvas
    return cv2.resize(canvas, (w, h), interpolation=cv2.INTER_AREA)


def render_stereo_pair(calib: StereoCalibration, T_left_marker: np.ndarray, marker_id: int,  # noqa: N803
                       marker_size: float, supersample: int = 4, noise_std: float = 0.0,
                       rng: np.random.Generator | None = None, background: int = 150,
                       right_marker_id: int | None = None) -> tuple[np.ndarray, np.ndarray]:
    """(left, right) (h, w) uint8 views of marker ``marker_id`` (black square ``marker_size`` m)
    with the pose ``T_left_marker`` (4, 4) in the left camera frame.

    ``noise_std``: grey levels of Gaussian pixel noise; ``right_marker_id`` shows a different
    marker to the right camera (to test mismatches).
    """
    side = plate_side(calib.dictionary, marker_size)
    img_l = marker_image(calib.dictionary, marker_id)
    img_r = img_l if right_marker_id is None else marker_image(calib.dictionary, right_marker_id)
    left = render_view(img_l, side, T_left_marker, calib.k_left, calib.d_left, calib.image_size,
                       supersample, background)
    right = render_view(img_r, side, calib.T_right_left @ T_left_marker, calib.k_right, calib.d_right,
                        calib.image_size, supersample, background)
    if noise_std > 0:
        rng = rng if rng is not None else np.random.default_rng(0)
        left, right = (np.clip(im + rng.normal(0.0, noise_std, im.shape), 0, 255).astype(np.uint8)
                       for im in (left, right))
    return left, right


__all__ = ["facing_pose", "marker_image", "plate_side", "pose", "render_stereo_pair", "render_view"]
