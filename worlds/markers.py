"""ArUco markers in PyBullet: a textured square (marker + white margin) as a static body.

The marker is a visual-only quad from a small OBJ file with explicit texture coordinates (a box's
UV layout in PyBullet does not put a texture square on one face), written with its PNG texture to a
scratch directory (:func:`scratch`) that is removed as soon as PyBullet has read them.

Marker frame (OpenCV ArUco): origin at the centre of the printed face, x to the marker's right,
y up, z out of the face (towards a viewer who can read it). ``size`` is the side of the black
square, as in the calibration's ``marker_size``; the white margin adds ``quiet_zone`` cells around.
"""

from __future__ import annotations

import tempfile
from collections.abc import Iterator, Sequence
from contextlib import contextmanager
from pathlib import Path

import cv2
import numpy as np
import pybullet as p


@contextmanager
def scratch() -> Iterator[Path]:
    """A directory for the files PyBullet reads once, when a shape or texture is made from them (it
    keeps what it read, not the file), removed on leaving. Kept for the process's life, a folder per
    process was left behind by every process that ends without running ``atexit``: a sweep's
    forkserver worker (``os._exit``) or a killed one."""
    with tempfile.TemporaryDirectory(prefix="aerohumanoid_") as d:
        yield Path(d)


def _dictionary(dictionary: str) -> cv2.aruco.Dictionary:
    value = getattr(cv2.aruco, dictionary, None) if dictionary.startswith("DICT_") else None
    if not isinstance(value, int):
        raise KeyError(f"unknown ArUco dictionary {dictionary!r}")
    return cv2.aruco.getPredefinedDictionary(value)


def marker_texture(dictionary: str, marker_id: int, pixels: int = 512, quiet_zone: int = 1) -> np.ndarray:
    """(S, S, 3) uint8 RGB: marker ``marker_id`` with a white margin of ``quiet_zone`` cells.

    ``pixels`` is the wanted side; it is rounded down to a whole number of px per cell, so
    S = (pixels // cells) × cells with cells = bits + 2 + 2 quiet_zone.
    """
    d = _dictionary(dictionary)
    n = d.markerSize + 2
    cells = n + 2 * quiet_zone
    cell = pixels // cells
    if cell < 1:
        raise ValueError(f"pixels must be at least {cells} for {dictionary}")
    img = cv2.aruco.generateImageMarker(d, int(marker_id), n * cell, borderBits=1)
    q = quiet_zone * cell
    img = cv2.copyMakeBorder(img, q, q, q, q, cv2.BORDER_CONSTANT, value=255)
    return cv2.cvtColor(img, cv2.COLOR_GRAY2RGB)


def plate_side(dictionary: str, size: float, quiet_zone: int = 1) -> float:
    """m, side of the textured square for a black square of side ``size`` m."""
    n = _dictionary(dictionary).markerSize + 2
    return size * (n + 2 * quiet_zone) / n


def facing_quaternion(normal: Sequence[float], up: Sequence[float] = (0.0, 0.0, 1.0)) -> tuple[float, ...]:
    """(x, y, z, w) orientation of a marker whose face points along ``normal`` (world) with its
    y axis as close to ``up`` as possible; e.g. a marker on a wall facing −x: ``normal=(-1, 0, 0)``."""
    z = np.asarray(normal, dtype=float)
    z /= np.linalg.norm(z)
    u = np.asarray(up, dtype=float)
    y = u - (u @ z) * z
    if np.linalg.norm(y) < 1e-9:
        raise ValueError("up is parallel to the normal")
    y /= np.linalg.norm(y)
    x = np.cross(y, z)
    r = np.column_stack([x, y, z])
    # rotation matrix -> quaternion (x, y, z, w), Shepperd's method
    tr = np.trace(r)
    if tr > 0:
        s = 2.0 * np.sqrt(tr + 1.0)
        q = [(r[2, 1] - r[1, 2]) / s, (r[0, 2] - r[2, 0]) / s, (r[1, 0] - r[0, 1]) / s, 0.25 * s]
    else:
        i = int(np.argmax(np.diag(r)))
        j, k = (i + 1) % 3, (i + 2) % 3
        s = 2.0 * np.sqrt(1.0 + r[i, i] - r[j, j] - r[k, k])
        q = [0.0, 0.0, 0.0, (r[k, j] - r[j, k]) / s]
        q[i] = 0.25 * s
        q[j] = (r[j, i] + r[i, j]) / s
        q[k] = (r[k, i] + r[i, k]) / s
    return tuple(float(v) for v in q)


QUAD_OBJ = """# unit square in the x-y plane facing +z, texture upright (v up)
v -0.5 -0.5 0
v 0.5 -0.5 0
v 0.5 0.5 0
v -0.5 0.5 0
vt 0 0
vt 1 0
vt 1 1
vt 0 1
vn 0 0 1
f 1/1/1 2/2/1 3/3/1
f 1/1/1 3/3/1 4/4/1
"""


def textured_quad(client_id: int, image: np.ndarray, width: float, height: float, position: Sequence[float],
                  orientation_quat: Sequence[float] = (0.0, 0.0, 0.0, 1.0)) -> int:
    """Body id of a static, visual-only quad ``width`` × ``height`` m facing its +z, printed with ``image``
    ((H, W, 3) uint8 RGB, upright), its centre at ``position`` (3,) m in the world."""
    with scratch() as d:
        obj, png = d / "quad.obj", d / "texture.png"
        obj.write_text(QUAD_OBJ, encoding="ascii")
        cv2.imwrite(str(png), cv2.cvtColor(image, cv2.COLOR_RGB2BGR))
        vis = p.createVisualShape(p.GEOM_MESH, fileName=str(obj), meshScale=[width, height, 1.0],
                                  rgbaColor=[1, 1, 1, 1], physicsClientId=client_id)
        body = p.createMultiBody(baseMass=0.0, baseCollisionShapeIndex=-1, baseVisualShapeIndex=vis,
                                 basePosition=list(position), baseOrientation=list(orientation_quat),
                                 physicsClientId=client_id)
        tex = p.loadTexture(str(png), physicsClientId=client_id)
    p.changeVisualShape(body, -1, textureUniqueId=tex, rgbaColor=[1, 1, 1, 1], physicsClientId=client_id)
    return body


def add_marker(client_id: int, dictionary: str, marker_id: int, size: float, position: Sequence[float],
               orientation_quat: Sequence[float] = (0.0, 0.0, 0.0, 1.0), *, pixels: int = 512,
               quiet_zone: int = 1) -> int:
    """Body id of a static, visual-only marker added to the PyBullet client ``client_id``.

    ``size`` m: side of the black square; ``position`` (3,) m: centre of the printed face, world
    frame; ``orientation_quat`` (x, y, z, w): the marker frame in the world (see
    :func:`facing_quaternion`). To stick it on a wall, put the face ~1 mm in front of the wall's
    surface (it has no collision shape, so it never disturbs contact with the wall).
    """
    side = plate_side(dictionary, size, quiet_zone)
    body = textured_quad(client_id, marker_texture(dictionary, marker_id, pixels, quiet_zone), side, side,
                         position, orientation_quat)
    p.addUserData(body, _USER_KEY, f"{dictionary} {int(marker_id)} {float(size)!r}", physicsClientId=client_id)
    return body


def checker_floor(client_id: int, half: float, colours: tuple[tuple[int, int, int], tuple[int, int, int]]
                  ) -> tuple[int, int]:
    """(visual shape, texture) of a square z = 0 of half side ``half`` m in 1 m checker squares of
    ``colours`` (RGB, (x + y even, odd)): one textured quad whose texture repeats every 2 m."""
    even, odd = (np.array(c, np.uint8) for c in colours)
    texels = np.where(((np.indices((2, 2)).sum(0) % 2) == 0)[..., None], even, odd)  # row = v, col = u
    h = float(half)  # the texture spans 2 m: uv runs 0 … h over the quad's 2 h
    vis = p.createVisualShape(p.GEOM_MESH, vertices=[[-h, -h, 0.0], [h, -h, 0.0], [h, h, 0.0], [-h, h, 0.0]],
                              indices=[0, 1, 2, 0, 2, 3], uvs=[[0.0, 0.0], [h, 0.0], [h, h], [0.0, h]],
                              normals=[[0.0, 0.0, 1.0]] * 4, rgbaColor=[1, 1, 1, 1], physicsClientId=client_id)
    with scratch() as d:
        cv2.imwrite(str(d / "checker.png"), np.ascontiguousarray(texels[:, :, ::-1]))
        return vis, p.loadTexture(str(d / "checker.png"), physicsClientId=client_id)


_USER_KEY = "aruco_marker"
"""PyBullet user data of a marker body: '<dictionary> <id> <size m>' (see :func:`marker_info`)."""


def marker_info(client_id: int, body: int) -> tuple[int, str, float] | None:
    """(ArUco id, dictionary, size m) of a body made by :func:`add_marker`, or None for any other body."""
    uid = p.getUserDataId(body, _USER_KEY, physicsClientId=client_id)
    if uid < 0:
        return None
    raw = p.getUserData(uid, physicsClientId=client_id)
    dictionary, marker_id, size = (raw.decode() if isinstance(raw, bytes) else str(raw)).split()
    return int(marker_id), dictionary, float(size)



def marker_corners_world(client_id: int, body: int, dictionary: str, size: float, quiet_zone: int = 1
                         ) -> np.ndarray:
    """(4, 3) m, world corners of a marker body's whole plate (for ``render_stereo(regions=...)``)."""
    pos, orn = p.getBasePositionAndOrientation(body, physicsClientId=client_id)
    r = np.array(p.getMatrixFromQuaternion(orn)).reshape(3, 3)
    h = plate_side(dictionary, size, quiet_zone) / 2.0
    local = np.array([[-h, h, 0.0], [h, h, 0.0], [h, -h, 0.0], [-h, -h, 0.0]])
    return local @ r.T + np.asarray(pos)


__all__ = ["add_marker", "checker_floor", "facing_quaternion", "marker_corners_world", "marker_info", "marker_texture",
           "plate_side", "scratch", "textured_quad"]
