"""Sub-pixel refinement of a square marker's corners by fitting lines to its four edges.

``cv2.cornerSubPix`` (ArUco's ``CORNER_REFINE_SUBPIX``) is made for saddle points; on the convex
corner of a marker's black square, blurred by the pixel footprint, it is pulled 0.2–0.8 px inwards
(measured on area-sampled synthetic images, 25–100 px markers), which makes the marker look small
and far: +1.5 % range at 2 m. The edges themselves are straight and long, so their positions are
measured far more precisely: sample the grey-level profile across each edge, take the gradient's
centroid as the edge point, undistort those points, fit a line per edge and intersect neighbours.
The corners come out in *ideal* (undistorted) pixel coordinates, where the square's edges are
straight even with lens distortion.
"""

from __future__ import annotations

import cv2
import numpy as np

from aerohumanoid.perception.calibration import undistort_points


def _bilinear(gray: np.ndarray, x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """Grey levels at float pixel positions (any equal shapes), border replicated."""
    shape = x.shape
    mx = x.reshape(1, -1).astype(np.float32)
    my = y.reshape(1, -1).astype(np.float32)
    out = cv2.remap(gray, mx, my, cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)
    return out.reshape(shape).astype(np.float64)


def _fit_line(pts: np.ndarray) -> tuple[np.ndarray, float] | None:
    """(unit normal (2,), offset) of the total-least-squares line n·p = c through (N, 2) points."""
    if len(pts) < 3:
        return None
    c = pts.mean(axis=0)
    _, _, vt = np.linalg.svd(pts - c, full_matrices=False)
    n = vt[1]
    return n, float(n @ c)


def refine_square_corners(gray: np.ndarray, corners: np.ndarray, k: np.ndarray,
                          dist: np.ndarray | None, cells: int = 6) -> np.ndarray | None:
    """(4, 2) ideal px: the corners of a dark square, refined from its edges.

    ``gray`` (h, w) uint8 image as taken (distorted); ``corners`` (4, 2) px in that image, in ArUco
    order (clockwise in the image); ``k`` (3, 3) and ``dist`` the camera's intrinsics; ``cells``
    the marker's width in cells (bits + 2), which bounds the search across an edge so that it does
    not reach the inner pattern or the margin's outer edge. None when an edge cannot be measured.
    """
    c = np.asarray(corners, dtype=np.float64).reshape(4, 2)
    side = float(np.mean(np.linalg.norm(c - np.roll(c, -1, axis=0), axis=1)))
    cell = side / cells
    reach = float(np.clip(0.45 * cell, 1.0, 4.0))  # px either side of the edge
    offsets = np.linspace(-reach, reach, max(int(round(2 * reach / 0.25)) + 1, 5))
    n_samples = int(np.clip(side * 0.8, 8, 64))
    frac = np.linspace(0.12, 0.88, n_samples)  # stay off the corners, where edges meet
    centroid = c.mean(axis=0)
    edges_pts = []
    for i in range(4):
        a, b = c[i], c[(i + 1) % 4]
        d = (b - a) / max(np.linalg.norm(b - a), 1e-9)
        n = np.array([-d[1], d[0]])
        if n @ ((a + b) / 2 - centroid) < 0:  # outward normal: from the black inside to the white
            n = -n
        base = a[None, :] + frac[:, None] * (b - a)[None, :]  # (S, 2)
        px = base[:, None, 0] + offsets[None, :] * n[0]  # (S, O)
        py = base[:, None, 1] + offsets[None, :] * n[1]
        prof = _bilinear(gray, px, py)
        grad = np.diff(prof, axis=1)  # dark -> light: positive along the outward normal
        grad = np.clip(grad, 0.0, None)
        mid = (offsets[1:] + offsets[:-1]) / 2
        wsum = grad.sum(axis=1)
        ok = wsum > 1e-6 * max(float(wsum.max(initial=0.0)), 1e-12)
        contrast = prof[:, -1] - prof[:, 0]
        ok &= contrast > 0.3 * max(float(np.median(contrast)), 1.0)
        if ok.sum() < 3:
            return None
        shift = (grad[ok] * mid).sum(axis=1) / wsum[ok]
        pts = base[ok] + shift[:, None] * n[None, :]
        edges_pts.append(pts)
    lines = []
    for pts in edges_pts:
        pts = undistort_points(pts, k, dist)
        line = _fit_line(pts)
        if line is None:
            return None
        n, off = line
        r = np.abs(pts @ n - off)  # one robust pass: drop points disturbed by noise or clutter
        keep = r <= max(3.0 * float(np.median(r)), 0.05)
        line = _fit_line(pts[keep])
        if line is None:
            return None
        lines.append(line)
    out = np.empty((4, 2))
    for i in range(4):  # corner i joins edge i-1 (from corner i-1) and edge i (to corner i+1)
        (n1, c1), (n2, c2) = lines[(i - 1) % 4], lines[i]
        a = np.array([n1, n2])
        if abs(np.linalg.det(a)) < 1e-6:
            return None
        out[i] = np.linalg.solve(a, [c1, c2])
    return out


__all__ = ["refine_square_corners"]
