"""Simulated head stereo camera: PyBullet renders whose geometry matches a stereo calibration.

Each camera's OpenGL view and projection matrices are built from its OpenCV pose and intrinsics, so
that a world point projects to the pixel that ``K [R | t]`` predicts (pixel centres at integer
coordinates, as in OpenCV). TinyRenderer (headless, deterministic) does not
antialias: edges snap to whole pixels, which would quantise the corners and hence the disparity
(15 px at 2 m for a 6 cm baseline: one snapped pixel is ~7 % of range). So the pair is rendered at
``supersample``× the resolution and area-averaged down (cv2.INTER_AREA), like a sensor integrating
over each pixel. Measured (bench/bench_perception.py, 10 cm marker at 1–2 m, random views): 1× loses
detections and errs 7° in the normal at 2 m; 2× gives ≤ 0.12 % of range and ≤ 1.5°; 3× ≤ 0.08 % and
≤ 0.6°. 2 is the default. A full 640×480 frame costs ~55 ms × supersample² per view with
TinyRenderer; ``regions=`` supersamples only around given world points (e.g. the markers) for the
cost of a 1× frame, with identical pixels there, and ``roi_only`` renders nothing but those boxes
(per 640×480 pair at 2×, CPU under load: whole frame ~480 ms, 1× frame + marker ~117 ms, marker
region alone ~30 ms; the same detection figures).

Two renderers (:func:`attach_renderer`, called by ``worlds.create`` right after ``p.connect``):
TinyRenderer, and PyBullet's EGL renderer (the ``eglRenderer`` plugin, OpenGL; Mesa's llvmpipe on a
machine without a GPU) where the machine offers it. ``AEROHUMANOID_RENDERER=egl|tiny|auto`` (or
``create(..., renderer=...)``) chooses; auto takes the cheaper for the job (:func:`attach_renderer`).
The plugin draws only bodies created after it is loaded, and then renders every ``getCameraImage``
of that client, so the choice is made per client at connect time; :func:`renderer_of` says which.
What EGL needs here, each measured (bench/bench_perception.py, tests/test_perception_render.py):

* OpenGL samples pixel (i, j) at its centre (i + ½, j + ½), TinyRenderer at (i, j): without a shift
  of half a pixel the corners are 0.56 px off; :func:`projection_matrix` shifts the principal point.
* Its depth buffer has 16 bits: a marker 1 mm in front of a wall z-fights with it beyond ~1.2 m
  (hatched, undetected); :data:`EGL_NEAR` moves the near plane to 0.1 m.
* It crashes on a collision-only plane (the floor gets a visual slab, worlds/world.py), and after
  ``unloadPlugin`` + ``disconnect`` the next client's plugin crashes: it is never unloaded by hand.
* It prints to the process's stdout (C printf) on every render and at disconnect; those lines are
  swallowed (:func:`_quiet_stdout`, :func:`disconnecting`).

Measured, CPU ms per 640×480 stereo pair (2 shared cores under load): a whole frame at 2× costs
~160 with EGL against ~490 with TinyRenderer (bench scene) and ~250 against ~740 with the robot in
view; but the missions render only the marker's box, where TinyRenderer costs ~25–40 and EGL ~115
(its fixed cost per image, ~55 ms with the robot's links in the scene) plus ~0.45 s of start-up per
client. EGL's filtered textures are also more accurate: at 1× it errs ≤ 0.04 % of range and ≤ 0.3°
at 0.5–2 m (TinyRenderer at 2×: ≤ 0.36 % and ≤ 2.3°), so it renders at :data:`EGL_SUPERSAMPLE`.

Frames: ``T_world_left`` (4, 4) is the left camera's pose in the world in OpenCV convention
(x right, y down, z forward along the optical axis); the right camera is at
``T_world_left @ inv([R | T])`` with the calibration's x_r = R x_l + T.
"""

from __future__ import annotations

import contextlib
import functools
import importlib.util
import math
import os
import sys
from collections.abc import Iterator
from dataclasses import dataclass
from typing import Literal, Protocol

import numpy as np
import pybullet as p

DEFAULT_SUPERSAMPLE = 2
"""Render factor used by default with TinyRenderer (see the module docstring and the benchmark)."""
EGL_SUPERSAMPLE = 1
"""Render factor used by default with EGL: OpenGL filters the marker's texture, so its edges are
already sub-pixel at 1× (bench/bench_perception.py: at 1× EGL errs ≤ 0.04 % of range and ≤ 0.3°
at 0.5–2 m, better than TinyRenderer at 2×)."""

ROI_PAD = 12
"""px, at least this much of the scene around each region when only the regions are rendered."""
DEFAULT_FILL = (128, 128, 128)
"""RGB of a frame rendered with ``roi_only`` where no region is in view."""

RENDERER_ENV = "AEROHUMANOID_RENDERER"
"""Environment variable that forces the renderer: ``egl``, ``tiny`` or ``auto`` (the default)."""
RendererName = Literal["egl", "tiny"]


@dataclass(frozen=True)
class Renderer:
    """The renderer of one PyBullet client."""

    name: RendererName
    detail: str
    """Why this one (or what the EGL plugin reported), for the console and the report."""
    plugin: int = -1
    """PyBullet plugin id of the EGL renderer (−1: TinyRenderer)."""

    def line(self) -> str:
        """One line for the console: which renderer draws the head camera, and why."""
        label = "EGL (OpenGL)" if self.name == "egl" else "TinyRenderer"
        return f"head camera renderer: {label}, {self.detail}"


EGL_NEAR = 0.1
"""m, nearest clip distance with EGL: its depth buffer has 16 bits, so at the default 0.02 m a marker
1 mm in front of a wall z-fights with it beyond ~1.2 m (depth step ≈ z² / (near · 2¹⁶)); at 0.1 m the
step is 0.6 mm at 2 m. Nothing the head camera must see is that close to it."""

_RENDERERS: dict[int, Renderer] = {}
_TINY = Renderer("tiny", "the default")
_EGL_FAILED: list[str] = []


@contextlib.contextmanager
def _quiet_stdout(fds: tuple[int, ...] = (1,)) -> Iterator[None]:
    """Swallow what C code prints to file descriptors ``fds`` meanwhile (the EGL plugin's printf lines:
    stdout on every render, stderr while loading); Python's own buffered output is flushed first. A
    process without such descriptors is left alone."""
    try:
        sys.stdout.flush()
        sys.stderr.flush()
        saved = [os.dup(fd) for fd in fds]
    except (OSError, ValueError, AttributeError):
        yield
        return
    null = os.open(os.devnull, os.O_WRONLY)
    try:
        for fd in fds:
            os.dup2(null, fd)
        yield
    finally:
        for fd, old in zip(fds, saved, strict=True):
            os.dup2(old, fd)
            os.close(old)
        os.close(null)


def _egl_plugin(client_id: int) -> tuple[int, str]:
    """(plugin id or −1, what happened): load PyBullet's EGL renderer into ``client_id`` and check it
    renders. The pip wheel ships it as the ``eglRenderer`` extension module (entry point
    ``_eglRendererPlugin``); a PyBullet built from source may have it built in (``eglRendererPlugin``)."""
    if _EGL_FAILED:
        return -1, _EGL_FAILED[0] + " (earlier in this process)"
    spec = importlib.util.find_spec("eglRenderer")
    origin = spec.origin if spec is not None else None
    with _quiet_stdout((1, 2)):
        plugin = (p.loadPlugin(origin, "_eglRendererPlugin", physicsClientId=client_id) if origin
                  else p.loadPlugin("eglRendererPlugin", physicsClientId=client_id))
        if plugin < 0:
            return -1, "the EGL plugin did not load (no EGL/OpenGL library or device)"
        try:  # a plugin whose context cannot draw fails here, not in the middle of a mission
            out = p.getCameraImage(4, 4, renderer=p.ER_BULLET_HARDWARE_OPENGL, flags=p.ER_NO_SEGMENTATION_MASK,
                                   physicsClientId=client_id)
            ok = np.asarray(out[2]).size == 4 * 4 * 4
        except Exception:  # pybullet raises its plain error type  # noqa: BLE001
            ok = False
        if not ok:  # unloaded so that TinyRenderer draws this client; no later client tries EGL again
            p.unloadPlugin(plugin, physicsClientId=client_id)  # (a later loadPlugin could crash)
            _EGL_FAILED.append("the EGL plugin loaded but could not render")
            return -1, _EGL_FAILED[0]
    return plugin, "EGL plugin loaded"


def attach_renderer(client_id: int, want: str | None = None, whole_frames: bool = False) -> Renderer:
    """Choose the renderer of a fresh PyBullet client (call it right after ``p.connect``, before any
    body exists): ``want`` ``"egl"``, ``"tiny"`` or ``"auto"`` (None: ``$AEROHUMANOID_RENDERER``, else
    auto). A forced ``"egl"`` that cannot load is a RuntimeError.

    Auto picks the cheaper one for the job (bench/bench_perception.py): EGL, when its plugin loads and
    renders, for a client that draws ``whole_frames`` (a 640×480 pair at 2×: ~3× cheaper than
    TinyRenderer); TinyRenderer for one that draws only the small boxes around the markers
    (``roi_only``), where EGL's fixed cost per image (~15–40 ms, the whole scene is drawn) and its
    start-up (~0.45 s CPU per client: plugin and shader compilation) make it dearer. Returns what was
    chosen (also :func:`renderer_of`)."""
    choice = (want or os.environ.get(RENDERER_ENV) or "auto").strip().lower()
    if choice not in ("auto", "egl", "tiny"):
        raise ValueError(f"renderer must be egl, tiny or auto, not {choice!r} (from {RENDERER_ENV})"
                         if want is None else f"renderer must be egl, tiny or auto, not {choice!r}")
    if choice == "tiny":
        info = Renderer("tiny", "forced" + (f" by {RENDERER_ENV}" if want is None else ""))
    elif choice == "auto" and not whole_frames:
        info = Renderer("tiny", "auto: only marker regions are drawn, cheaper than EGL")
    else:
        plugin, why = _egl_plugin(client_id)
        if plugin < 0 and choice == "egl":
            raise RuntimeError(f"the EGL renderer was asked for but {why.removeprefix('the ')}")
        info = Renderer("egl", why, plugin) if plugin >= 0 else Renderer("tiny", f"{why}; falling back")
    _RENDERERS[client_id] = info
    return info


def egl_status() -> str:
    """One line: whether this machine offers the EGL renderer (a throw-away client tries it)."""
    cid = p.connect(p.DIRECT)
    try:
        info = attach_renderer(cid, "auto", whole_frames=True)
        return f"EGL renderer: {'available' if info.name == 'egl' else 'not available'} ({info.detail})"
    finally:
        with disconnecting(cid):
            p.disconnect(physicsClientId=cid)


def renderer_of(client_id: int) -> Renderer:
    """The renderer of a client (TinyRenderer for one that :func:`attach_renderer` never saw)."""
    return _RENDERERS.get(client_id, _TINY)


@contextlib.contextmanager
def disconnecting(client_id: int) -> Iterator[None]:
    """Around ``p.disconnect`` of a client: the EGL plugin's goodbye line is swallowed and the client
    forgotten. (The plugin is never unloaded by hand: ``unloadPlugin`` then ``disconnect`` crashes the
    next client's plugin in the same process, PyBullet 3.2.)"""
    info = _RENDERERS.pop(client_id, None)
    with _quiet_stdout() if info is not None and info.plugin >= 0 else contextlib.nullcontext():
        yield


_GL_FROM_CV = np.diag([1.0, -1.0, -1.0, 1.0])  # OpenGL eye axes (x right, y up, z back) from OpenCV's


class StereoCameraModel(Protocol):
    """What the renderer needs of a calibration (``perception.StereoCalibration`` has it)."""

    @property
    def image_size(self) -> tuple[int, int]: ...  # (w, h) px
    @property
    def k_left(self) -> np.ndarray: ...  # (3, 3) px
    @property
    def k_right(self) -> np.ndarray: ...  # (3, 3) px
    @property
    def r(self) -> np.ndarray: ...  # (3, 3) right from left
    @property
    def t(self) -> np.ndarray: ...  # (3,) m right from left


def view_matrix(T_world_cam: np.ndarray) -> list[float]:  # noqa: N803
    """PyBullet view matrix (16 floats, column-major) of a camera posed ``T_world_cam`` (4, 4),
    OpenCV axes."""
    t_cam_world = np.linalg.inv(np.asarray(T_world_cam, dtype=float))
    return (_GL_FROM_CV @ t_cam_world).T.ravel().tolist()


def projection_matrix(k: np.ndarray, image_size: tuple[int, int], near: float = 0.02,
                      far: float = 20.0, pixel_centres: bool = False) -> list[float]:
    """PyBullet projection matrix (16 floats, column-major) reproducing the intrinsics ``k`` (3, 3)
    px at ``image_size`` (w, h); ``near``/``far`` clip distances in m.

    Matched to TinyRenderer's rasteriser (bullet3 examples/TinyRenderer/our_gl.cpp), which samples
    pixel (i, j) at window coordinates exactly (i, j), not at their centres (i + 0.5, j + 0.5) as
    OpenGL does; PyBullet then returns window row j as image row h − 1 − j. So OpenCV's pixel
    centre u (x) maps to window x = u and v (y) to window y = h − 1 − v. ``pixel_centres``: for
    OpenGL (the EGL renderer), which samples at window (i + ½, j + ½): u maps to x = u + ½ and v to
    y = h − ½ − v, i.e. the principal point moves by (+½, −½) px.
    """
    w, h = image_size
    fx, fy, s, cx, cy = k[0, 0], k[1, 1], k[0, 1], k[0, 2], k[1, 2]
    if pixel_centres:
        cx, cy = cx + 0.5, cy - 0.5
    m = np.array([
        [2.0 * fx / w, -2.0 * s / w, 1.0 - 2.0 * cx / w, 0.0],
        [0.0, 2.0 * fy / h, 2.0 * (cy + 1.0) / h - 1.0, 0.0],
        [0.0, 0.0, -(far + near) / (far - near), -2.0 * far * near / (far - near)],
        [0.0, 0.0, -1.0, 0.0],
    ])
    return m.T.ravel().tolist()


def _scaled_k(k: np.ndarray, factor: int) -> np.ndarray:
    ks = np.asarray(k, dtype=float).copy()
    ks[:2, :] *= factor
    ks[0, 2] = (k[0, 2] + 0.5) * factor - 0.5
    ks[1, 2] = (k[1, 2] + 0.5) * factor - 0.5
    ks[2] = [0.0, 0.0, 1.0]
    return ks


def render_view(client_id: int, T_world_cam: np.ndarray, k: np.ndarray, image_size: tuple[int, int],  # noqa: N803
                supersample: int = DEFAULT_SUPERSAMPLE, near: float = 0.02, far: float = 20.0) -> np.ndarray:
    """(h, w, 3) uint8 RGB image of one pinhole camera (``k`` (3, 3) px at ``image_size`` (w, h))."""
    s = int(supersample)
    if s < 1:
        raise ValueError("supersample must be >= 1")
    w, h = image_size
    egl = renderer_of(client_id).name == "egl"
    with _quiet_stdout() if egl else contextlib.nullcontext():
        out = p.getCameraImage(
            w * s, h * s, viewMatrix=view_matrix(T_world_cam),
            projectionMatrix=projection_matrix(_scaled_k(k, s), (w * s, h * s), max(near, EGL_NEAR) if egl else near,
                                               far, pixel_centres=egl),
            renderer=p.ER_BULLET_HARDWARE_OPENGL if egl else p.ER_TINY_RENDERER, shadow=0,
            flags=p.ER_NO_SEGMENTATION_MASK, physicsClientId=client_id)
    rgba = np.asarray(out[2], dtype=np.uint8).reshape(h * s, w * s, 4)
    rgb = np.ascontiguousarray(rgba[:, :, :3])
    if s == 1:
        return rgb
    import cv2  # here: a world without a camera never loads OpenCV (docs/architecture.md, "Start-up")

    return cv2.resize(rgb, (w, h), interpolation=cv2.INTER_AREA)


def _region_box(T_world_cam: np.ndarray, k: np.ndarray, image_size: tuple[int, int],  # noqa: N803
                points: np.ndarray, pad: int) -> tuple[int, int, int, int] | None:
    """(u0, v0, u1, v1) px, half-open pixel box around the projection of world points (N, 3)."""
    t = np.linalg.inv(T_world_cam)
    pc = np.asarray(points, dtype=float).reshape(-1, 3) @ t[:3, :3].T + t[:3, 3]
    pc = pc[pc[:, 2] > 1e-3]
    if len(pc) == 0:
        return None
    uv = pc @ k.T
    uv = uv[:, :2] / uv[:, 2:3]
    w, h = image_size
    u0, v0 = np.floor(uv.min(axis=0)).astype(int) - pad
    u1, v1 = np.ceil(uv.max(axis=0)).astype(int) + pad + 1
    u0, v0, u1, v1 = max(u0, 0), max(v0, 0), min(u1, w), min(v1, h)
    if u1 <= u0 or v1 <= v0:
        return None
    return int(u0), int(v0), int(u1), int(v1)


def render_view_regions(client_id: int, T_world_cam: np.ndarray, k: np.ndarray,  # noqa: N803
                        image_size: tuple[int, int], regions: list[np.ndarray], supersample: int,
                        pad: int = 4, roi_only: bool = False) -> np.ndarray:
    """(h, w, 3) uint8 RGB: the frame at 1×, and at ``supersample``× inside the pixel boxes around
    each region (world points (N, 3), e.g. a marker's corners, padded by ``pad`` px).

    Inside a box the pixels equal those of a full ``supersample``× render (same sample grid: the
    inset's principal point is shifted by the box origin, an off-axis projection), at a fraction of
    the cost. ``roi_only``: render nothing but the boxes (padded by ``ROI_PAD`` px at least); the rest
    of the frame is the median colour of the boxes' borders, so the detector sees the same pixels
    around each marker and nothing elsewhere (~10× cheaper than the 1× frame, bench/bench_perception.py).
    """
    s = int(supersample)
    w, h = image_size
    if roi_only:
        pad = max(pad, ROI_PAD)
    else:
        img = render_view(client_id, T_world_cam, k, image_size, 1)
        if s == 1:
            return img
    insets = []
    for pts in regions:
        box = _region_box(T_world_cam, k, image_size, pts, pad)
        if box is None:
            continue
        u0, v0, u1, v1 = box
        ki = np.asarray(k, dtype=float).copy()
        ki[0, 2] -= u0
        ki[1, 2] -= v0
        insets.append((box, render_view(client_id, T_world_cam, ki, (u1 - u0, v1 - v0), s)))
    if roi_only:  # fill first, then paste: the same frame as masking the boxes out, without a mask
        img = np.empty((h, w, 3), np.uint8)
        borders = [np.concatenate([im[0], im[-1], im[:, 0], im[:, -1]]) for _, im in insets]
        img[:] = np.median(np.concatenate(borders), axis=0).astype(np.uint8) if borders else DEFAULT_FILL
    for (u0, v0, u1, v1), inset in insets:
        img[v0:v1, u0:u1] = inset
    return img


def render_stereo(client_id: int, T_world_left: np.ndarray, calib: StereoCameraModel,  # noqa: N803
                  supersample: int | None = None, noise_std: float = 0.0,
                  rng: np.random.Generator | None = None,
                  regions: list[np.ndarray] | None = None, roi_only: bool = False) -> tuple[np.ndarray, np.ndarray]:
    """(left, right) (h, w, 3) uint8 RGB images of the stereo camera with its left camera at
    ``T_world_left`` (4, 4) (OpenCV axes, world frame).

    ``noise_std``: grey levels of Gaussian sensor noise added after downsampling (``rng`` draws it;
    None: a fresh default generator). ``supersample`` None: the renderer's default (TinyRenderer
    :data:`DEFAULT_SUPERSAMPLE`, EGL :data:`EGL_SUPERSAMPLE`). ``regions``: None supersamples the whole frame; a list of
    world point sets (N, 3) (e.g. each marker's corners) supersamples only around them and renders
    the rest at 1× — same pixels there, ~5× faster for a marker or two (see the benchmark);
    ``roi_only`` renders the regions alone (see :func:`render_view_regions`).
    """
    if supersample is None:
        supersample = EGL_SUPERSAMPLE if renderer_of(client_id).name == "egl" else DEFAULT_SUPERSAMPLE
    t_world_left = np.asarray(T_world_left, dtype=float)
    t_right_left = np.eye(4)
    t_right_left[:3, :3] = calib.r
    t_right_left[:3, 3] = calib.t
    t_world_right = t_world_left @ np.linalg.inv(t_right_left)
    size = tuple(calib.image_size)
    if regions is None:
        left = render_view(client_id, t_world_left, calib.k_left, size, supersample)
        right = render_view(client_id, t_world_right, calib.k_right, size, supersample)
    else:
        left = render_view_regions(client_id, t_world_left, calib.k_left, size, regions, supersample,
                                   roi_only=roi_only)
        right = render_view_regions(client_id, t_world_right, calib.k_right, size, regions, supersample,
                                    roi_only=roi_only)
    if noise_std > 0.0:
        gen = rng if rng is not None else np.random.default_rng()
        left, right = (_noisy(im, noise_std, gen) for im in (left, right))
    return left, right


def _noisy(img: np.ndarray, std: float, gen: np.random.Generator) -> np.ndarray:
    """``img`` (uint8) plus Gaussian noise of ``std`` grey levels, clipped and truncated to uint8.

    Truncating ``img + n`` (``img`` whole) adds ``floor(n)``, so a pixel's change is a whole number of
    grey levels, ``k`` with probability Φ((k + 1)/std) − Φ(k/std): it is drawn as such, one 16-bit draw
    per pixel looked up in :func:`_noise_levels`, each level's probability to 2⁻¹⁶ (a 640×480 RGB frame:
    ~3 ms, where drawing the normals and truncating took ~11)."""
    levels = _noise_levels(float(std))
    out = levels[gen.integers(0, 1 << 16, img.shape, dtype=np.uint16)]
    out += img
    np.clip(out, 0, 255, out=out)
    return out.astype(np.uint8)


@functools.lru_cache(maxsize=8)
def _noise_levels(std: float) -> np.ndarray:
    """(65536,) int16: ``floor(n)`` for n ~ N(0, std²) at the 65536 quantiles of a 16-bit draw, i.e. level
    ``k`` repeated round(2¹⁶ Φ((k + 1)/std)) − round(2¹⁶ Φ(k/std)) times."""
    top = int(math.ceil(8.0 * std)) + 1  # beyond 8 std no level has a 2⁻¹⁶ share
    ks = np.arange(-top, top + 1)
    below = np.array([0.5 * (1.0 + math.erf((k + 1) / (std * math.sqrt(2.0)))) for k in ks])  # P(n < k + 1)
    counts = np.diff(np.concatenate([[0.0], np.round(below * (1 << 16))])).astype(np.int64)
    counts[-1] += (1 << 16) - counts.sum()
    return np.repeat(ks.astype(np.int16), counts)


def look_at(eye: np.ndarray, target: np.ndarray, up: tuple[float, float, float] = (0.0, 0.0, 1.0)
            ) -> np.ndarray:
    """(4, 4) T_world_cam (OpenCV axes) of a camera at ``eye`` (3,) looking at ``target`` (3,), with
    image 'up' towards ``up`` (world)."""
    z = np.asarray(target, dtype=float) - np.asarray(eye, dtype=float)
    z /= np.linalg.norm(z)
    x = np.cross(z, np.asarray(up, dtype=float))  # right = forward × up (so that y = z × x points down)
    if np.linalg.norm(x) < 1e-9:
        raise ValueError("up is parallel to the viewing direction")
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    m = np.eye(4)
    m[:3, :3] = np.column_stack([x, y, z])
    m[:3, 3] = eye
    return m


__all__ = ["DEFAULT_SUPERSAMPLE", "EGL_NEAR", "EGL_SUPERSAMPLE", "RENDERER_ENV", "Renderer", "StereoCameraModel",
           "attach_renderer", "disconnecting", "egl_status", "look_at", "projection_matrix", "render_stereo",
           "render_view", "render_view_regions", "renderer_of", "view_matrix"]
