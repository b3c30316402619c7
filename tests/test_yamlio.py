"""control/yamlio.py: the same documents and the same errors as PyYAML's pure-Python safe loader."""

from __future__ import annotations

from pathlib import Path

import pytest
import yaml

from aerohumanoid.control import yamlio

ROOT = Path(__file__).resolve().parents[1]
SHIPPED = [ROOT / "control/robot.yaml", ROOT / "control/gains.yaml", ROOT / "perception/head_camera.yaml"]


@pytest.mark.parametrize("path", SHIPPED, ids=lambda p: p.name)
def test_shipped_files_load_as_the_pure_loader_reads_them(path: Path) -> None:
    text = path.read_text(encoding="utf-8")
    assert yamlio.safe_load(text) == yaml.safe_load(text)
    with path.open(encoding="utf-8") as f:
        assert yamlio.safe_load(f) == yaml.safe_load(text)
    fast, pure = yamlio.compose(text), yaml.compose(text, Loader=yaml.SafeLoader)
    assert fast is not None and pure is not None
    assert [(k.value, v.start_mark.line, v.start_mark.column) for k, v in fast.value] == \
           [(k.value, v.start_mark.line, v.start_mark.column) for k, v in pure.value]


@pytest.mark.parametrize("text", ["a: [1, 2\nb: 3\n", "a: b: c\n", "a:\n\t- 1\n", "- x\ny: 1\n"])
def test_a_broken_file_raises_what_the_pure_loader_raises(text: str) -> None:
    with pytest.raises(yaml.YAMLError) as pure:
        yaml.safe_load(text)
    for fn in (yamlio.safe_load, yamlio.compose):
        with pytest.raises(yaml.YAMLError) as ours:
            fn(text)
        assert str(ours.value) == str(pure.value)


def test_libyaml_is_used_when_pyyaml_has_it() -> None:
    assert (yamlio._FAST is not None) == bool(yaml.__with_libyaml__)


@pytest.mark.parametrize(("text", "value"), [("1e-1", 0.1), ("1.5e3", 1500.0), ("-6e-2", -0.06), (".5E1", 5.0)])
def test_a_number_with_an_exponent_is_a_number_as_in_mission_files(text: str, value: float) -> None:
    """YAML 1.1's resolver made them text (its floats need a dot and a signed exponent): a calibration's
    ``marker_size: 1e-1`` was 'must hold numbers, got 1e-1'."""
    pure = yaml.load(f"x: {text}\n", yamlio._SAFE)["x"]  # noqa: S506 (the safe loader)
    for loaded in (yamlio.safe_load(f"x: {text}\n")["x"], pure):
        assert loaded == pytest.approx(value) and isinstance(loaded, float)
    node = yamlio.compose(f"x: {text}\n")
    assert node is not None and node.value[0][1].tag == "tag:yaml.org,2002:float"
    assert yamlio.safe_load("x: '1e-1'\ny: 1e5x\n") == {"x": "1e-1", "y": "1e5x"}  # quoted, or not a number: text
