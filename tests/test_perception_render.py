"""Markers rendered by PyBullet (TinyRenderer, p.DIRECT) on a wall, detected by the stereo pipeline.

Measured with the default 2× supersampling (bench/bench_perception.py, 8 random views per distance):
centre error ≤ 0.36 % of range, normal ≤ 2.3° at 1–2 m; asserted with margin: 0.75 % and 4.5°.
"""

from __future__ import annotations

import numpy as np
import pybullet as p
import pytest

from aerohumanoid.perception.calibration import load_calibration
from aerohumanoid.perception.stereo import StereoMarkerDetector, marker_model
from aerohumanoid.worlds.camera import (
    RENDERER_ENV,
    attach_renderer,
    disconnecting,
    look_at,
    render_stereo,
    render_view,
    renderer_of,
)
from aerohumanoid.worlds.markers import add_marker, facing_quaternion, marker_corners_world, marker_texture

CALIB = load_calibration()
WALL_X = 2.5
MARKER_POS = np.array([WALL_X - 0.001, 0.1, 1.2])


@pytest.fixture(scope="module")
def world():
    cid = p.connect(p.DIRECT)
    half = [0.05, 2.0, 2.0]
    col = p.createCollisionShape(p.GEOM_BOX, halfExtents=half, physicsClientId=cid)
    vis = p.createVisualShape(p.GEOM_BOX, halfExtents=half, rgbaColor=[0.7, 0.7, 0.65, 1], physicsClientId=cid)
    p.createMultiBody(0, col, vis, [WALL_X + 0.05, 0, 1.5], physicsClientId=cid)
    q = facing_quaternion((-1.0, 0.0, 0.0))
    body = add_marker(cid, "DICT_4X4_50", 7, 0.10, MARKER_POS, q)
    yield cid, body, np.array(p.getMatrixFromQuaternion(q)).reshape(3, 3)
    p.disconnect(cid)


def _views(distance: float, seed: int) -> list[np.ndarray]:
    rng = np.random.default_rng(seed)
    out = []
    for _ in range(2):
        ang = rng.uniform(-0.5, 0.5)
        eye = MARKER_POS + distance * np.array([-np.cos(ang), np.sin(ang), 0.0]) + [0, 0, rng.uniform(-0.2, 0.2)]
        up = np.array([rng.uniform(-0.2, 0.2), rng.uniform(-0.2, 0.2), 1.0])
        out.append(look_at(eye, MARKER_POS + rng.uniform(-0.1, 0.1, 3), up))
    return out


def test_facing_quaternion_and_texture():
    r = np.array(p.getMatrixFromQuaternion(facing_quaternion((-1.0, 0.0, 0.0)))).reshape(3, 3)
    np.testing.assert_allclose(r[:, 2], [-1, 0, 0], atol=1e-12)  # face towards -x
    np.testing.assert_allclose(r[:, 1], [0, 0, 1], atol=1e-12)  # marker up = world up
    tex = marker_texture("DICT_4X4_50", 7, 512)
    assert tex.shape == (512, 512, 3) and tex.dtype == np.uint8
    assert tex[:64].min() == 255 and tex[64:80, 64:448].max() == 0  # white margin, black border


def test_projection_matches_the_calibration(world):
    """The rendered marker's corners land where K [R|t] puts them (sub-pixel)."""
    cid, _, rot = world
    t_world_cam = look_at(MARKER_POS + [-1.2, 0.3, 0.1], MARKER_POS)
    img = render_view(cid, t_world_cam, CALIB.k_left, CALIB.image_size, 3)
    det = StereoMarkerDetector(CALIB)
    corners, ids = det.detect_view(img)
    assert list(ids) == [7]
    t = np.linalg.inv(t_world_cam)
    pc = (marker_model(0.1) @ rot.T + MARKER_POS) @ t[:3, :3].T + t[:3, 3]
    uv = pc @ CALIB.k_left.T
    uv = uv[:, :2] / uv[:, 2:3]
    assert np.abs(corners[0] - uv).max() < 0.8  # raw cornerSubPix (biased inwards by design)
    gray = img[:, :, 1]
    assert np.abs(det._ideal(gray, corners[0], False) - uv).max() < 0.3  # edge-refined


@pytest.mark.parametrize("distance", [1.0, 1.5, 2.0])
def test_rendered_pair_accuracy(world, distance):
    cid, body, rot = world
    det = StereoMarkerDetector(CALIB)
    regions = [marker_corners_world(cid, body, "DICT_4X4_50", 0.10)]
    for t_world_left in _views(distance, seed=int(distance * 10)):
        left, right = render_stereo(cid, t_world_left, CALIB, supersample=2, regions=regions)
        (m,) = det.detect(left, right)
        t = np.linalg.inv(t_world_left)
        centre = t[:3, :3] @ MARKER_POS + t[:3, 3]
        normal = t[:3, :3] @ rot[:, 2]
        assert np.linalg.norm(m.position - centre) < 0.0075 * distance
        assert np.degrees(np.arccos(np.clip(m.normal @ normal, -1, 1))) < 4.5
        assert m.rotation[:, 0] @ (t[:3, :3] @ rot[:, 0]) > 0.99  # texture upright, not mirrored


def test_regions_render_the_same_pixels(world):
    cid, body, _ = world
    t_world_left = _views(1.5, seed=3)[0]
    regions = [marker_corners_world(cid, body, "DICT_4X4_50", 0.10)]
    full = render_stereo(cid, t_world_left, CALIB, supersample=2)
    fast = render_stereo(cid, t_world_left, CALIB, supersample=2, regions=regions)
    for a, b in zip(full, fast, strict=True):
        assert a.shape == (480, 640, 3) and a.dtype == np.uint8
        assert np.array_equal(a, b)


def test_noise_is_reproducible(world):
    cid, _, _ = world
    t = _views(1.0, seed=1)[0]
    a = render_stereo(cid, t, CALIB, supersample=1, noise_std=3.0, rng=np.random.default_rng(5))
    b = render_stereo(cid, t, CALIB, supersample=1, noise_std=3.0, rng=np.random.default_rng(5))
    assert np.array_equal(a[0], b[0]) and np.array_equal(a[1], b[1])


def test_roi_only_renders_the_same_pixels_around_the_marker(world):
    """Only the marker's box is rendered, the rest filled with its border's colour (here the uniform
    wall's); around the marker the pixels are the full render's, and the detector finds the same
    marker in the same place."""
    cid, body, _ = world
    t_world_left = _views(1.5, seed=3)[0]
    regions = [marker_corners_world(cid, body, "DICT_4X4_50", 0.10)]
    full = render_stereo(cid, t_world_left, CALIB, supersample=2)
    roi = render_stereo(cid, t_world_left, CALIB, supersample=2, regions=regions, roi_only=True)
    det = StereoMarkerDetector(CALIB)
    for a, b in zip(full, roi, strict=True):
        assert a.shape == b.shape == (480, 640, 3) and b.dtype == np.uint8
        differ = np.argwhere((a != b).any(axis=2))
        corners, ids = det.detect_view(b)
        assert list(ids) == [7]
        (u0, v0), (u1, v1) = corners[0].min(axis=0), corners[0].max(axis=0)
        inside = ((differ[:, 1] >= u0 - 4) & (differ[:, 1] <= u1 + 4) & (differ[:, 0] >= v0 - 4)
                  & (differ[:, 0] <= v1 + 4))
        assert not inside.any()  # every pixel near the marker is the full render's
    (m_full,), (m_roi,) = det.detect(*full), det.detect(*roi)
    np.testing.assert_allclose(m_roi.position, m_full.position, atol=1e-9)


# ------------------------------------------------------------------ the renderer switch (worlds/camera.py)

def _egl_available() -> bool:
    cid = p.connect(p.DIRECT)
    try:
        return attach_renderer(cid, "auto", whole_frames=True).name == "egl"
    finally:
        with disconnecting(cid):
            p.disconnect(cid)


EGL = _egl_available()
needs_egl = pytest.mark.skipif(not EGL, reason="this machine offers no EGL renderer (libEGL / Mesa)")


def test_renderer_choice(monkeypatch):
    monkeypatch.delenv(RENDERER_ENV, raising=False)
    cid = p.connect(p.DIRECT)
    try:
        assert attach_renderer(cid).name == "tiny"  # auto, marker regions only: TinyRenderer is cheaper
        assert renderer_of(cid).name == "tiny"
        monkeypatch.setenv(RENDERER_ENV, "tiny")
        assert attach_renderer(cid, whole_frames=True).detail == f"forced by {RENDERER_ENV}"
        monkeypatch.setenv(RENDERER_ENV, "vulkan")
        with pytest.raises(ValueError, match="egl, tiny or auto"):
            attach_renderer(cid)
    finally:
        p.disconnect(cid)


def test_no_egl_plugin_falls_back_to_tinyrenderer_and_forced_egl_says_why(monkeypatch):
    import aerohumanoid.worlds.camera as camera

    monkeypatch.setattr(camera.importlib.util, "find_spec", lambda name: None)
    monkeypatch.setattr(camera.p, "loadPlugin", lambda *a, **k: -1)
    cid = p.connect(p.DIRECT)
    try:
        info = attach_renderer(cid, "auto", whole_frames=True)
        assert info.name == "tiny" and "falling back" in info.line()
        with pytest.raises(RuntimeError, match="EGL renderer was asked for"):
            attach_renderer(cid, "egl")
    finally:
        p.disconnect(cid)


@needs_egl
def test_egl_projection_matches_the_calibration():
    """With EGL (OpenGL samples pixel centres, projection_matrix shifts by half a pixel) the marker's
    corners land where K [R|t] puts them, as with TinyRenderer (test_projection_matches_the_calibration)."""
    cid = p.connect(p.DIRECT)
    try:
        assert attach_renderer(cid, "egl").name == "egl"
        pos = np.array([WALL_X - 0.005, 0.1, 1.2])  # 5 mm off the wall: EGL's 16-bit depth z-fights at 1 mm
        half = [0.05, 2.0, 2.0]
        vis = p.createVisualShape(p.GEOM_BOX, halfExtents=half, rgbaColor=[0.7, 0.7, 0.65, 1], physicsClientId=cid)
        p.createMultiBody(0, -1, vis, [WALL_X + 0.05, 0, 1.5], physicsClientId=cid)
        q = facing_quaternion((-1.0, 0.0, 0.0))
        add_marker(cid, "DICT_4X4_50", 7, 0.10, pos, q)
        rot = np.array(p.getMatrixFromQuaternion(q)).reshape(3, 3)
        t_world_cam = look_at(pos + [-1.2, 0.3, 0.1], pos)
        det = StereoMarkerDetector(CALIB)
        t = np.linalg.inv(t_world_cam)
        pc = (marker_model(0.1) @ rot.T + pos) @ t[:3, :3].T + t[:3, 3]
        uv = pc @ CALIB.k_left.T
        uv = uv[:, :2] / uv[:, 2:3]
        for s in (1, 2):
            img = render_view(cid, t_world_cam, CALIB.k_left, CALIB.image_size, s)
            corners, ids = det.detect_view(img)
            assert list(ids) == [7]
            refined = det._ideal(img[:, :, 1], corners[0], False)
            assert np.abs(refined - uv).max() < 0.3
            assert np.abs((refined - uv).mean(axis=0)).max() < 0.15  # no half-pixel shift
    finally:
        with disconnecting(cid):
            p.disconnect(cid)


@needs_egl
def test_a_world_with_the_egl_renderer_builds_renders_and_closes_quietly(capfd):
    from aerohumanoid.control.params import load_robot_params
    from aerohumanoid.worlds.world import create

    robot = create("flat", {}, load_robot_params(), camera=CALIB, whole_frames=True)  # auto: EGL (floor visual)
    try:
        assert renderer_of(robot.client).name == "egl"
        left, right = robot.stereo_images()
        assert left.shape == (480, 640, 3) and left.std() > 1.0  # a floor and a horizon, not a blank image
        assert robot.report_sections()["camera"]["renderer"] == "egl"
    finally:
        robot.close()
    out = capfd.readouterr()
    assert "EGL" not in out.out and "ven =" not in out.out and "EGL" not in out.err


def test_sensor_noise_is_gaussian_of_the_asked_spread():
    from aerohumanoid.worlds.camera import _noisy

    img = np.full((480, 640, 3), 128, np.uint8)
    out = _noisy(img, 2.0, np.random.default_rng(1)).astype(float)
    assert abs(out.std() - 2.0) < 0.05  # truncation to uint8 keeps the spread
    assert abs(out.mean() - 127.5) < 0.05  # and shifts the mean down by half a grey level, as before
    assert _noisy(np.zeros((4, 4, 3), np.uint8), 5.0, np.random.default_rng(0)).min() == 0  # clipped


@pytest.mark.parametrize("std", [1.0, 2.0])
def test_sensor_noise_adds_whole_grey_levels_with_the_gaussians_odds(std):
    """Truncating grey + N(0, std²) to uint8 adds floor(n): each level k as often as Φ((k+1)/std) − Φ(k/std)."""
    import math

    from aerohumanoid.worlds.camera import _noisy

    img = np.full((480, 640, 3), 128, np.uint8)
    change = _noisy(img, std, np.random.default_rng(2)).astype(int) - 128
    n = change.size
    for k in range(-3, 3):
        p_k = 0.5 * (math.erf((k + 1) / (std * math.sqrt(2.0))) - math.erf(k / (std * math.sqrt(2.0))))
        assert abs((change == k).sum() - n * p_k) < 5.0 * math.sqrt(n * p_k * (1.0 - p_k)) + 1.0, k


def test_a_world_with_markers_leaves_no_files_even_when_its_process_skips_atexit(tmp_path):
    """A sweep's forkserver worker ends in ``os._exit``: the marker, board and floor textures must be gone
    by then (they were kept for the process's life and removed at exit, one folder left per worker)."""
    import os
    import subprocess
    import sys
    import textwrap

    code = textwrap.dedent("""
        import os
        import numpy as np
        import pybullet as p
        from aerohumanoid.worlds.calib_views import add_board, chessboard_image
        from aerohumanoid.worlds.markers import add_marker, checker_floor
        cid = p.connect(p.DIRECT)
        add_marker(cid, "DICT_4X4_50", 7, 0.10, (1.0, 0.0, 1.0))
        add_board(cid, chessboard_image((4, 3)), 0.2, 0.15)
        checker_floor(cid, 5.0, ((200, 200, 200), (100, 100, 100)))
        print(sorted(os.listdir(os.environ["TMPDIR"])), flush=True)
        os._exit(0)
    """)
    run = subprocess.run([sys.executable, "-c", code], env={**os.environ, "TMPDIR": str(tmp_path)},
                         capture_output=True, text=True, timeout=120, check=False)
    assert run.returncode == 0, run.stderr
    assert run.stdout.strip().splitlines()[-1] == "[]"
    assert list(tmp_path.iterdir()) == []
