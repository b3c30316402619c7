"""The examples the docs open with, taken from the pages as they stand: a reader copies them first, so
they must be what the code accepts (fast; nothing runs)."""

from __future__ import annotations

from pathlib import Path

from aerohumanoid.control.params import load_robot_params
from aerohumanoid.mission.cli import main
from aerohumanoid.robot.config import load_robot_file, servo_joints, servo_map_errors

DOCS = Path(__file__).resolve().parents[1] / "docs"


def _first_yaml(page: str, after: str) -> str:
    """The first ```yaml block of ``page`` after the line ``after``."""
    text = (DOCS / page).read_text(encoding="utf-8")
    start = text.index("```yaml\n", text.index(after)) + len("```yaml\n")
    return text[start:text.index("```", start)]


def test_the_mission_example_of_missions_md_validates(tmp_path, capsys):
    f = tmp_path / "example.yaml"
    f.write_text(_first_yaml("missions.md", "# Writing missions"), encoding="utf-8")
    assert main(["validate", str(f)]) == 0, capsys.readouterr().err
    assert "ok (5 steps, mission 'place_on_wall')" in capsys.readouterr().out


def test_the_robot_file_example_of_robot_md_loads_and_maps_joints_the_model_has(tmp_path):
    f = tmp_path / "robot.yaml"
    f.write_text(_first_yaml("robot.md", "## The robot file"), encoding="utf-8")
    cfg = load_robot_file(f)
    assert cfg.servos.joints  # the example maps at least one joint, by a name the model has
    assert servo_map_errors(cfg, servo_joints(load_robot_params())) == []
