"""``mission sitl`` and ``mission stop`` refuse bad input with one line and an exit code, before anything
starts or is written (docs/robot.md, "The SITL"). Fast: a SITL that starts serves ``--duration 0``."""

from __future__ import annotations

import os
import socket
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pybullet as p
import pytest

from aerohumanoid.mission.cli import build_parser, main
from aerohumanoid.robot.config import load_robot_file

LISTEN = ["--listen", "udp:127.0.0.1:0"]


def sitl(*args: str) -> int:
    return main(["sitl", *LISTEN, "--duration", "0", *args])


def one_error(capsys: pytest.CaptureFixture[str]) -> str:
    """The one stderr line a refusal prints (argparse's usage lines before it aside)."""
    err = capsys.readouterr().err
    assert "Traceback" not in err and "internal error" not in err, err
    lines = [line for line in err.splitlines() if "error:" in line]
    assert len(lines) == 1, err
    return lines[0]


@pytest.fixture
def worlds(monkeypatch: pytest.MonkeyPatch) -> Iterator[list[Any]]:
    """Every world the SITL builds, to see it closed again."""
    import aerohumanoid.worlds as w

    built: list[Any] = []
    real = w.create

    def create(*args: Any, **kwargs: Any) -> Any:
        built.append(real(*args, **kwargs))
        return built[-1]

    monkeypatch.setattr(w, "create", create)
    yield built


def closed(robot: Any) -> bool:
    return not p.isConnected(physicsClientId=robot.client)


# ---- 1. outputs


@pytest.mark.parametrize("profile, truth, said", [
    ("same.yaml", "same.yaml", "--truth and --profile are the same file"),
    ("q.yaml", "q.yaml.tmp", "--truth and --profile's temporary file are the same file"),
    ("t.csv.json", "t.csv", "--truth's summary and --profile are the same file"),
    ("p.yaml", "link.csv", "--truth and --profile are the same file"),  # link.csv -> p.yaml
])
def test_outputs_that_are_one_file_are_refused_before_the_start(tmp_path, capsys, worlds, profile, truth, said):
    os.symlink(tmp_path / "p.yaml", tmp_path / "link.csv")
    before = sorted(os.listdir(tmp_path))
    assert sitl("--profile", str(tmp_path / profile), "--truth", str(tmp_path / truth)) == 2
    assert said in one_error(capsys)
    assert sorted(os.listdir(tmp_path)) == before and not worlds  # nothing written, nothing built


def test_a_hard_link_of_the_profile_is_not_the_truth(tmp_path, capsys):
    (tmp_path / "p.yaml").write_text("old\n")
    os.link(tmp_path / "p.yaml", tmp_path / "t.csv")
    assert sitl("--profile", str(tmp_path / "p.yaml"), "--truth", str(tmp_path / "t.csv")) == 2
    assert "are the same file" in one_error(capsys)
    assert (tmp_path / "p.yaml").read_text() == "old\n"


@pytest.mark.parametrize("option", ["--profile", "--truth"])
def test_an_output_that_is_a_directory_is_refused(tmp_path, capsys, worlds, option):
    (tmp_path / "adir").mkdir()
    assert sitl(option, str(tmp_path / "adir")) == 2
    assert f"cannot write {option} {tmp_path / 'adir'}: it is a directory" in one_error(capsys)
    assert os.listdir(tmp_path) == ["adir"] and not worlds  # no stray adir.tmp


def test_outputs_in_a_missing_folder_are_written_there(tmp_path, capsys):
    profile, truth = tmp_path / "nodir" / "p.yaml", tmp_path / "other" / "t.csv"
    assert sitl("--profile", str(profile), "--truth", str(truth)) == 0
    assert load_robot_file(profile).flight_unit.link.startswith("udpout:127.0.0.1:")  # a robot file
    assert truth.read_text().startswith("t,wall,") and Path(f"{truth}.json").exists()
    assert not Path(f"{profile}.tmp").exists()


# ---- 2, 3, 4, 8: numbers checked where they are parsed


@pytest.mark.parametrize("option, value, said", [
    ("--camera-fps", "1e-300", "must be from 0.2 to 30 fps"),
    ("--camera-fps", "0", "must be from 0.2 to 30 fps"),
    ("--camera-fps", "1000", "must be from 0.2 to 30 fps"),
    ("--camera-fps", "nan", "must be from 0.2 to 30 fps"),
    ("--battery", "nan", "must be a battery voltage from 0 to 60 V"),
    ("--battery", "inf", "must be a battery voltage from 0 to 60 V"),
    ("--battery", "-5", "must be a battery voltage from 0 to 60 V"),
    ("--battery", "1e9", "must be a battery voltage from 0 to 60 V"),
    ("--battery", "65.535", "must be a battery voltage from 0 to 60 V"),
    ("--battery", "full", "not a number: 'full'"),
    ("--seed", "-1", "must be between 0 and 2**32 - 1, got -1"),
    ("--seed", str(2**32), f"must be between 0 and 2**32 - 1, got {2**32}"),
    ("--duration", "-1", "must be a finite number of seconds, 0 or more"),
    ("--duration", "nan", "must be a finite number of seconds, 0 or more"),
])
def test_a_number_out_of_range_is_a_usage_error(tmp_path, capsys, worlds, option, value, said):
    profile = tmp_path / "p.yaml"
    assert sitl("--profile", str(profile), option, value) == 2  # the later --duration is the one taken
    line = one_error(capsys)
    assert f"argument {option}: {said}" in line
    assert not profile.exists() and not worlds


def test_the_seed_is_mission_runs_rule():
    run = build_parser("run", only=True)
    for seed in ("-1", str(2**32)):
        with pytest.raises(SystemExit):
            run.parse_args(["run", "m.yaml", "--seed", seed])
    with pytest.raises(SystemExit):  # forever is no duration: give none
        build_parser("sitl", only=True).parse_args(["sitl", "--duration", "inf"])
    args = build_parser("sitl", only=True).parse_args(["sitl", "--seed", str(2**32 - 1), "--battery", "0",
                                                        "--camera-fps", "0.2", "--duration", "0"])
    assert (args.seed, args.battery, args.camera_fps, args.duration) == (2**32 - 1, 0.0, 0.2, 0.0)


def test_the_slowest_camera_sends_a_pair_within_its_max_age():
    from aerohumanoid.worlds.sitl.limits import CAMERA_FPS_MIN
    from aerohumanoid.worlds.sitl.server import CAMERA_MAX_AGE

    assert 1.0 / CAMERA_FPS_MIN <= CAMERA_MAX_AGE


def test_a_drained_battery_is_still_a_voltage_on_the_wire():
    from aerohumanoid.control.params import load_robot_params
    from aerohumanoid.robot.config import Safety
    from aerohumanoid.robot.wire import FLIGHT_UNIT_SYSID, RUNNER_SYSID
    from aerohumanoid.worlds import create
    from aerohumanoid.worlds.sitl.firmware import Firmware
    from aerohumanoid.worlds.sitl.mavserver import MavServer

    robot = create("flat", None, load_robot_params())
    mav = MavServer("127.0.0.1", 0, system_id=FLIGHT_UNIT_SYSID, runner_system_id=RUNNER_SYSID)
    try:
        fw = Firmware(robot, mav, Safety(), battery=0.0)
        for volts in (-1.0, 70.0):  # drained below empty; over what uint16 mV carries
            fw.battery, fw._last_status = volts, -1e9
            fw.after_step(time.monotonic())  # SYS_STATUS packs
    finally:
        mav.close()
        robot.close()


# ---- 5. addresses


def test_an_address_that_cannot_be_listened_on_is_one_line_and_exit_1(tmp_path, capsys, worlds):
    busy = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    busy.bind(("127.0.0.1", 0))
    port = busy.getsockname()[1]
    profile, truth = tmp_path / "p.yaml", tmp_path / "t.csv"
    try:
        for address in ("udp:no.such.host.invalid:0", "udp:8.8.8.8:0", f"udp:127.0.0.1:{port}"):
            assert main(["sitl", "--listen", address, "--profile", str(profile), "--truth", str(truth),
                         "--duration", "0"]) == 1
            assert one_error(capsys).startswith(f"mission: error: cannot listen on {address}: ")
    finally:
        busy.close()
    assert os.listdir(tmp_path) == []  # neither the profile nor the truth (nor its summary)
    assert len(worlds) == 3 and all(closed(w) for w in worlds)


# ---- 6. world parameters


@pytest.mark.parametrize("param, said", [
    ('plate.mass="0.05"', "--world-param plate.mass: expected a number, got text '0.05'"),
    ("wall=1", "--world-param wall: expected true or false, got 1"),
    ("wall=yes", "--world-param wall: expected true or false, got 'yes'"),
])
def test_world_params_are_as_strict_as_a_missions(tmp_path, capsys, worlds, param, said):
    assert sitl("--world", "wall", "--world-param", param) == 2
    assert said in one_error(capsys) and not worlds
    key, _, value = param.partition("=")
    mission = tmp_path / "m.yaml"
    mission.write_text(f"mission: m\nworld: wall\nworld_params: {{{key.replace('.', ': {')}: {value}"
                       f"{'}' * key.count('.')}}}\nsteps:\n  - transform: {{to: air, height: 1.0}}\n")
    assert main(["validate", str(mission)]) == 2  # the same value in a mission
    assert said.split(": ", 1)[1] in capsys.readouterr().err


def test_a_world_param_of_the_right_type_is_taken(tmp_path):
    truth = tmp_path / "t.csv"
    assert sitl("--world", "wall", "--world-param", "plate.mass=0.05", "--world-param", "wall=false",
                "--truth", str(truth)) == 0


# ---- 7. fault injection names


@pytest.mark.parametrize("option, name, said", [
    ("--dead-servo", "no_such_joint", "world 'wall' has no such servo (its servos: neck, head, "),
    ("--untracked", "no_such_body", "world 'wall' has no such tracked body (its tracked bodies: aerohumanoid, plate)"),
])
def test_a_fault_on_a_part_the_world_lacks_is_refused(tmp_path, capsys, worlds, option, name, said):
    profile = tmp_path / "p.yaml"
    assert sitl("--world", "wall", option, name, "--profile", str(profile)) == 2
    line = one_error(capsys)
    assert f"{option} {name}: {said}" in line and (option != "--dead-servo" or "l_shin" in line)
    assert not profile.exists() and len(worlds) == 1 and closed(worlds[0])


def test_a_fault_on_a_part_the_world_has_is_taken(tmp_path):
    assert sitl("--world", "wall", "--dead-servo", "l_shin", "--untracked", "plate",
                "--untracked", "aerohumanoid") == 0


# ---- 9. mission stop


ROBOT = """\
flight_unit: {{link: "{link}", heartbeat_timeout: 0.2}}
servos: {{driver: sitl, port: "tcp://127.0.0.1:1", joints: {{l_shin: {{id: 7}}}}}}
mocap: {{driver: sitl, hostname: "tcp://127.0.0.1:1", robot_body: aerohumanoid, objects: {{}}}}
"""


@pytest.mark.parametrize("link, said", [
    ("udpout:127.0.0.1:99999", "port 99999 is out of range (0 to 65535)"),
    ("udpout:no.such.host.invalid:5", "the name 'no.such.host.invalid' does not resolve"),
])
def test_stop_says_why_it_cannot_reach_the_unit(tmp_path, capsys, link, said):
    robot = tmp_path / "robot.yaml"
    robot.write_text(ROBOT.format(link=link))
    start = time.monotonic()
    assert main(["stop", "--robot", str(robot)]) == 1
    assert one_error(capsys).startswith(f"mission: error: cannot reach the flight unit at {link}: {said}")
    assert time.monotonic() - start < 5.0


@pytest.mark.parametrize("link, said", [
    ("udpout:127.0.0.1:99999", "port 99999 is out of range (0 to 65535)"),
    ("udpout:no.such.host.invalid:5", "the name 'no.such.host.invalid' does not resolve"),
])
def test_run_says_why_it_cannot_reach_the_robot(tmp_path, capsys, link, said):
    """``mission run --robot``: an address that cannot be used is said as such, not as a unit that sent
    no HEARTBEAT (after its timeout)."""
    robot, mission = tmp_path / "robot.yaml", tmp_path / "m.yaml"
    robot.write_text(ROBOT.format(link=link))
    mission.write_text("mission: m\nsteps:\n  - wait: {seconds: 1}\n")
    assert main(["run", str(mission), "--robot", str(robot), "--report", str(tmp_path / "r.json"),
                 "--log", str(tmp_path / "r.csv")]) == 1
    assert one_error(capsys).startswith(f"mission: error: cannot reach the robot at {link}: {said}")


def test_the_profile_is_not_probed_where_its_appearing_says_the_sitl_is_ready(tmp_path, monkeypatch):
    """A client waits for the profile to exist, then reads it: a probe writing a test line there before
    the start was read as the profile (tests/sitl_helpers.py saw 'aerohumanoid write test' lines). Its
    temporary file, renamed over it, is probed instead; the truth still is."""
    from aerohumanoid.mission import outputs
    from aerohumanoid.mission.robot_cli import sitl_outputs

    probed: list[Path] = []
    real = outputs.probe
    monkeypatch.setattr(outputs, "probe", lambda p: probed.append(Path(p)) or real(p))
    profile, truth = tmp_path / "robot.yaml", tmp_path / "truth.csv"
    assert sitl_outputs(str(profile), str(truth)) is None
    assert profile not in probed and truth in probed and any(p.name.startswith("robot.yaml") for p in probed)
    assert not profile.exists()
