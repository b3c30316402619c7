"""Bad outputs and bad values of the ``mission`` command: an output that is an input, standard output
that cannot be written, design grids and angles out of range, an unusable control-socket folder. Each
is one clear line and an exit code, never a traceback or an "internal error" (mission/cli.py)."""

from __future__ import annotations

import errno
import os
import subprocess
import sys
from pathlib import Path

import pytest

from aerohumanoid.mission.cli import build_parser, main

ROBOT_FILE = "payload_mass: 0.1\n"


def _one_error(err: str, *words: str) -> None:
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert "Traceback" not in err and "internal error" not in err, err
    for word in words:
        assert word in lines[0], err


# ---- an output is never an input (mission/outputs.py) -------------------------------------------


def test_urdf_refuses_to_write_over_its_robot_file(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    params = tmp_path / "params.yaml"
    params.write_text(ROBOT_FILE)
    (tmp_path / "link.urdf").symlink_to(params)
    for out in (params, tmp_path / "link.urdf"):
        assert main(["urdf", "--robot", str(params), "-o", str(out)]) == 2
        _one_error(capsys.readouterr().err, "mission urdf: error: -o", "is the robot file")
        assert params.read_text() == ROBOT_FILE
    assert main(["urdf", "--robot", str(params), "-o", str(tmp_path / "robot.urdf")]) == 0
    assert (tmp_path / "robot.urdf").read_text().startswith("<?xml")


def test_design_refuses_to_plot_over_its_robot_file(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    params = tmp_path / "p.png"
    params.write_text(ROBOT_FILE)
    assert main(["design", "--robot", str(params), "--plot", str(params), "--points", "31",
                 "--clutch-points", "31"]) == 2
    _one_error(capsys.readouterr().err, "mission design: error: --plot", "is the robot file")
    assert params.read_text() == ROBOT_FILE


# ---- standard output that cannot be written ------------------------------------------------------


class _FullStream:
    """A standard output on a full disk: every write fails."""

    encoding = "utf-8"

    def write(self, text: str) -> int:
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))

    def flush(self) -> None:
        pass

    def isatty(self) -> bool:
        return False


@pytest.mark.parametrize("argv", [["schema"], ["behaviors"], ["urdf"], ["--help"]])
def test_a_failed_write_of_standard_output_is_one_line(monkeypatch: pytest.MonkeyPatch,
                                                       capsys: pytest.CaptureFixture[str], argv: list[str]) -> None:
    monkeypatch.setattr(sys, "stdout", _FullStream())
    assert main(argv) == 1
    err = capsys.readouterr().err
    assert err == "mission: error: cannot write standard output: No space left on device\n", err


def _mission(argv: list[str], stdout: int, buffered: bool) -> subprocess.CompletedProcess[str]:
    env = dict(os.environ)
    env.pop("PYTHONUNBUFFERED", None)
    if not buffered:
        env["PYTHONUNBUFFERED"] = "1"
    return subprocess.run([sys.executable, "-m", "aerohumanoid.mission.entry", *argv], stdout=stdout,
                          stderr=subprocess.PIPE, text=True, env=env, timeout=120)


HOVER = str(Path(__file__).parent.parent / "missions" / "hover.yaml")
COMMANDS = [["schema"], ["behaviors"], ["urdf"], ["validate", HOVER],
            ["design", "--json", "--points", "31", "--clutch-points", "31"]]


@pytest.mark.skipif(not Path("/dev/full").exists(), reason="no /dev/full here")
@pytest.mark.parametrize("buffered", [True, False], ids=["buffered", "unbuffered"])
@pytest.mark.parametrize("argv", COMMANDS, ids=lambda a: a[0])
def test_standard_output_on_dev_full_is_one_line_and_exit_1(argv: list[str], buffered: bool) -> None:
    fd = os.open("/dev/full", os.O_WRONLY)
    try:
        r = _mission(argv, fd, buffered)
    finally:
        os.close(fd)
    assert r.stderr == "mission: error: cannot write standard output: No space left on device\n", r.stderr
    assert r.returncode == 1


@pytest.mark.parametrize("buffered", [True, False], ids=["buffered", "unbuffered"])
@pytest.mark.parametrize("argv", [["schema"], ["behaviors"], ["validate", HOVER]], ids=lambda a: a[0])
def test_a_closed_pipe_on_standard_output_stays_quiet(argv: list[str], buffered: bool) -> None:
    """``mission schema | head``: the reader is gone before anything is written; exit 0, nothing said."""
    read, write = os.pipe()
    os.close(read)
    try:
        r = _mission(argv, write, buffered)
    finally:
        os.close(write)
    assert (r.returncode, r.stderr) == (0, "")


# ---- mission design: grids and angles in range ---------------------------------------------------


@pytest.mark.parametrize("option", ["--points", "--clutch-points"])
@pytest.mark.parametrize("value", ["100000000", "3602", "2"])
def test_design_grids_are_bounded_where_they_are_parsed(capsys: pytest.CaptureFixture[str], option: str,
                                                        value: str) -> None:
    parser = build_parser("design", only=True)
    with pytest.raises(SystemExit) as e:  # parsed only: an unbounded grid would run for hours
        parser.parse_args(["design", option, value])
    assert e.value.code == 2
    assert f"argument {option}: must be between 3 and 3601, got {value}" in capsys.readouterr().err
    assert parser.parse_args(["design", option, "3601"]) is not None


def test_design_help_gives_the_grids_bounds(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["design", "--help"]) == 0
    text = " ".join(capsys.readouterr().out.split())
    assert text.count("3 to 3601 (default 361)") == 2 and "within [-pi/2, pi/2]" in text


@pytest.mark.parametrize("value", ["1e300", "1.6", "-1.6", "inf", "nan"])
def test_design_refuses_a_flight_unit_pitch_beyond_a_quarter_turn(capsys: pytest.CaptureFixture[str],
                                                                   value: str) -> None:
    assert main(["design", f"--theta-fu={value}", "--points", "31", "--clutch-points", "31"]) == 2
    out, err = capsys.readouterr()
    assert out == "" and "argument --theta-fu: must be" in err and "internal error" not in err, err


# ---- mission ctl: a control-socket folder that cannot be used ------------------------------------


def test_ctl_with_an_unusable_socket_folder_says_no_run_is_found(tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
                                                                 capsys: pytest.CaptureFixture[str]) -> None:
    (tmp_path / "empty").mkdir()
    monkeypatch.setenv("XDG_RUNTIME_DIR", str(tmp_path / "empty"))
    none_found = main(["ctl", "status"])
    _one_error(capsys.readouterr().err, "mission ctl: error: no running mission")
    (tmp_path / "file").write_text("")
    folders = [tmp_path / "file"] + ([Path("/proc")] if Path("/proc").is_dir() else [])
    for folder in folders:
        monkeypatch.setenv("XDG_RUNTIME_DIR", str(folder))
        assert main(["ctl", "status"]) == none_found == 2
        _one_error(capsys.readouterr().err, "mission ctl: error: no running mission found",
                   f"{folder / 'aerohumanoid'}")


@pytest.mark.parametrize("argv", [["design", "--theta-fu=--"], ["run", "m.yaml", "--seed=--"],
                                  ["sweep", "m.yaml", "--runs=--"]])
def test_an_option_given_dashes_as_its_value_is_a_usage_error(argv: list[str],
                                                               capsys: pytest.CaptureFixture[str]) -> None:
    """``--opt=--``: Python's argparse hands the option an empty list without calling its type (an internal
    error later); it is the usage error that ``--opt --`` is."""
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert f"error: argument {argv[-1][:-3]}: expected one argument" in err and "internal error" not in err, err


@pytest.mark.parametrize(("exit_code", "kept"), [(1, True), (0, False)])
def test_graph_writes_dots_picture_only_once_dot_has_succeeded(tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
                                                               capsys: pytest.CaptureFixture[str], exit_code: int,
                                                               kept: bool) -> None:
    """dot was given the figure's path itself: one that failed after opening it left it truncated."""
    bin_dir = tmp_path / "bin"
    bin_dir.mkdir()
    # as Graphviz's: with -o FILE it opens (truncates) FILE first, else it writes to standard output
    (bin_dir / "dot").write_text('#!/bin/sh\nout=/dev/stdout\nwhile [ $# -gt 0 ]; do [ "$1" = -o ] && out=$2; '
                                 f'shift; done\ncat > /dev/null\nprintf NEWPNG > "$out"\nexit {exit_code}\n')
    (bin_dir / "dot").chmod(0o755)
    monkeypatch.setenv("PATH", f"{bin_dir}{os.pathsep}{os.environ['PATH']}")
    mission = tmp_path / "m.yaml"
    mission.write_text("mission: w\nsteps:\n  - wait: {seconds: 0.1}\n")
    figure = tmp_path / "old.png"
    figure.write_bytes(b"OLDPNG")
    assert main(["graph", str(mission), "-o", str(figure)]) == (2 if kept else 0)
    assert figure.read_bytes() == (b"OLDPNG" if kept else b"NEWPNG"), capsys.readouterr().err
