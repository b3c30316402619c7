"""The shipped worlds' parameters are checked like every other input, at validate time, at their line
and column: no NaN or infinite numbers, no booleans for numbers, no negative or zero sizes, marker ids
only from the camera's ArUco dictionary (its size from OpenCV, not a copied number). A world built for
a camera whose dictionary lacks the id says so instead of failing inside OpenCV."""

from __future__ import annotations

from pathlib import Path

import cv2
import pytest

from aerohumanoid.mission.errors import MissionInvalid
from aerohumanoid.mission.language import load_mission
from aerohumanoid.perception import load_calibration
from aerohumanoid.worlds.shipped import camera_dictionary, marker_count

MISSIONS = Path(__file__).resolve().parents[1] / "missions"


def errors(text: str) -> list[str]:
    """``LINE:COL: message`` of every error of a mission file's text."""
    try:
        load_mission("m.yaml", text=text)
    except MissionInvalid as e:
        return [f"{x.line}:{x.col}: {x.message}" for x in e.errors]
    return []


def world(name: str, params: str) -> str:
    return f"mission: m\nworld: {name}\nworld_params: {params}\nsteps:\n  - wait: {{seconds: 1}}\n"


def test_the_marker_dictionary_is_the_cameras() -> None:
    name = load_calibration().dictionary
    assert camera_dictionary() == name
    d = cv2.aruco.getPredefinedDictionary(getattr(cv2.aruco, name))
    assert marker_count(name) == d.bytesList.shape[0] == 50  # DICT_4X4_50: ids 0..49
    assert marker_count("DICT_APRILTAG_16h5") == 30


@pytest.mark.parametrize("name, params, where, message", [
    # NaN and infinity
    # booleans as numbers
    ("barrier", "{position: [true, 0.0]}", "3:27", "'position[0]': expected a number, got a boolean (true)"),
    ("barrier", "{height: false}", "3:24", "'height': expected a number, got a boolean (false)"),
    ("wall", "{marker: {id: true}}", "3:29", "'marker.id': expected a number, got a boolean (true)"),
    ("wall", "{plate: {size: [0.16, 0.14, true]}}", "3:43", "'plate.size[2]': expected a number, got a boolean"),
    # negative and zero sizes
    ("barrier", "{width: -2.0}", "3:23", "'width': Input should be greater than 0 (got -2.0)"),
    ("barrier", "{thickness: 0}", "3:27", "'thickness': Input should be greater than 0 (got 0)"),
    ("wall", "{plate: {size: [0.16, -0.14, 0.06]}}", "3:37", "'plate.size[1]': Input should be greater than 0"),
    ("transport", "{box: {size: [0.12, 0.14, 0.0]}}", "3:41", "'box.size[2]': Input should be greater than 0"),
    ("wall", "{marker: {size: 0.0}}", "3:31", "'marker.size': Input should be greater than 0.02 (got 0.0)"),
    # objects larger than a robot file may track (the SITL's profile of the world would not load)
    ("transport", "{box: {size: [0.12, 0.14, 2.5]}}", "3:41", "'box.size[2]': Input should be less than or equal to 2"),
    ("wall", "{plate: {size: [3, 0.14, 0.06]}}", "3:31", "'plate.size[0]': Input should be less than or equal to 2"),
    # marker ids outside the dictionary
    ("wall", "{marker: {id: 60}}", "3:29", "'marker.id': marker id 60 is not in the camera's dictionary DICT_4X4_50 "
                                           "(ids 0 to 49)"),
    ("wall", "{marker: {id: -1}}", "3:29", "'marker.id': Input should be greater than or equal to 0 (got -1)"),
    ("wall", "{marker: {id: 2.5}}", "3:29", "'marker.id': Input should be a valid integer"),
])
def test_bad_world_params_are_located_errors(name: str, params: str, where: str, message: str) -> None:
    (err,) = errors(world(name, params))
    assert err.startswith(f"{where}: world_params: {message}"), err


@pytest.mark.parametrize("name,params,where,message", [
    ("barrier", "{position: [.nan, 0.0]}", "3:27", ".nan is not a finite number"),
    ("barrier", "{position: [1.0, -.inf]}", "3:32", "-.inf is not a finite number"),
    ("wall", "{marker: {position: [1.5, .inf, 1.2]}}", "3:41", ".inf is not a finite number"),
    ("transport", "{box: {mass: .nan}}", "3:28", ".nan is not a finite number"),
])
def test_non_finite_world_params_are_refused_by_the_number_rule(name: str, params: str, where: str,
                                                                message: str) -> None:
    (err,) = errors(world(name, params))  # the mission language refuses them before any model sees them
    assert err.startswith(f"{where}: {message}"), err


def test_an_object_a_world_allows_is_one_a_robot_file_may_track() -> None:
    """The SITL writes a world's objects into its robot file (``mocap.objects``): every size the world
    takes must load there (it did not: a 2.5 m box made a profile that failed to load)."""
    from aerohumanoid.robot.config import OBJECT_SIZE_MAX
    from aerohumanoid.worlds.shipped import OBJECT_EXTENT_MAX

    assert OBJECT_EXTENT_MAX == OBJECT_SIZE_MAX
    assert errors(world("transport", "{box: {size: [0.12, 0.14, 2.0]}}")) == []


def test_good_world_params_pass() -> None:
    assert errors(world("wall", "{marker: {id: 49, size: 0.1, position: [1, 0, 1]}, wall: false}")) == []
    assert errors(world("barrier", "{position: [2, 0], height: 0.4, thickness: 0.1, width: 2}")) == []
    assert errors(world("transport", "{box: {position: [0.19, 0], size: [0.12, 0.14, 0.22], mass: 0.1}}")) == []


def test_a_marker_id_set_from_the_command_line_is_checked_where_it_is_used() -> None:
    """``--set wall_marker=60`` used to die in OpenCV's assertion when the world was built."""
    with pytest.raises(MissionInvalid) as e:
        load_mission(MISSIONS / "place_on_wall.yaml", {"wall_marker": "60"})
    (err,) = e.value.errors
    assert (err.line, err.col) == (9, 16)  # the "${wall_marker}" in world_params.marker.id
    assert "marker id 60 is not in the camera's dictionary DICT_4X4_50" in err.message
    with pytest.raises(MissionInvalid) as e:
        load_mission(MISSIONS / "place_on_wall.yaml", {"marker_x": ".nan", "wall_marker": "true"})
    got = sorted(x.message for x in e.value.errors)  # the mission language's number rule refuses .nan first
    assert len(got) == 2 and ".nan is not a finite number" in got[0] and "'marker.id'" in got[1], got


def test_a_camera_without_the_id_refuses_to_build_the_world() -> None:
    """The world prints its marker from the camera's dictionary: one that lacks the id is a clear error
    at world creation (DICT_APRILTAG_16h5 has 30 markers), and no PyBullet connection is left behind."""
    import pybullet as p

    from aerohumanoid.control.params import load_robot_params
    from aerohumanoid.worlds.world import create

    camera = load_calibration().model_copy(update={"dictionary": "DICT_APRILTAG_16h5"})
    before = [i for i in range(16) if p.isConnected(i)]
    with pytest.raises(ValueError, match=r"marker id 40 is not in the camera's dictionary DICT_APRILTAG_16h5 "
                                         r"\(ids 0 to 29\)"):
        create("wall", {"marker": {"id": 40}}, load_robot_params(), camera=camera)
    assert [i for i in range(16) if p.isConnected(i)] == before


def test_mission_sitl_refuses_a_bad_world_in_one_line_before_loading_pybullet() -> None:
    """Its world and parameters are checked before the SITL's imports: one line, nothing from PyBullet."""
    import subprocess
    import sys

    for args in (["--world", "moon"], ["--world", "transport", "--world-param", "box.size=[0.1, 0.1, 3]"]):
        done = subprocess.run([sys.executable, "-m", "aerohumanoid.mission.cli", "sitl", *args, "--duration", "0"],
                              capture_output=True, text=True, timeout=60)
        assert done.returncode == 2 and done.stdout == "", done
        (line,) = done.stderr.splitlines()
        assert line.startswith("mission: error: ") and ("moon" in line or "box.size.2" in line), line
