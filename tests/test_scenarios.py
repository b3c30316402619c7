"""Scenario files (docs/testing.md): their checks at FILE:LINE:COL, the judgement of a run, the JUnit
XML and the ``mission test`` exit codes — without running the simulation."""

from __future__ import annotations

import xml.etree.ElementTree as ET
from pathlib import Path

import pytest

from aerohumanoid.control.fault_specs import FAULT_KINDS
from aerohumanoid.mission.cli import main
from aerohumanoid.mission.errors import MissionInvalid
from aerohumanoid.mission.junit import write_junit
from aerohumanoid.mission.scenarios import Expect, ScenarioResult, judge, load_scenarios, mission_of

MISSIONS = Path(__file__).resolve().parents[1] / "missions"
SHIPPED = sorted(p for p in MISSIONS.glob("*.yaml") if not p.name.endswith(".test.yaml"))


def scenario_file(tmp_path: Path, body: str, mission: str = "hover") -> Path:
    f = tmp_path / f"{mission}.test.yaml"
    f.write_text(f"mission: {MISSIONS / (mission + '.yaml')}\n" + body, encoding="utf-8")
    return f


def errors_of(path: Path) -> list[str]:
    with pytest.raises(MissionInvalid) as e:
        load_scenarios(path)
    return [str(x) for x in e.value.errors]


def test_every_shipped_mission_has_three_scenarios_and_a_safe_fallback_standing():
    for mission in SHIPPED:
        tests = mission.with_name(mission.stem + ".test.yaml")
        assert tests.is_file(), f"{mission.name} has no scenario file"
        sf = load_scenarios(tests)
        assert sf.mission_file == mission and len(sf.scenarios) >= 3, mission.name
        safe = [s for s in sf.scenarios if s.expect.outcome == "failed" and s.expect.standing is True
                and any(p.startswith("fallback/safe_stop") for p in s.expect.path)]
        assert safe, f"{mission.name}: no scenario ends in the safe fallback with the robot standing"


def test_the_shipped_scenarios_use_every_fault_kind():
    used = {f.kind for m in SHIPPED for s in load_scenarios(m.with_name(m.stem + ".test.yaml")).scenarios
            for f in s.faults}
    assert used == set(FAULT_KINDS)


def test_mission_beside_the_file():
    assert mission_of(Path("missions/hover.test.yaml")) == Path("missions/hover.yaml")


def test_errors_are_located(tmp_path):
    f = scenario_file(tmp_path, """scenarios:
  - name: a
    faults:
      - {kind: thrust_loss, rotor: 4, fraction: 0.3}
      - {kind: thrust_los, rotor: 1}
      - {kind: joint_limp, joint: knee}
      - {kind: gust, force: [1, 0, 0], duration: 1, on_enter: hover/hovr}
      - {kind: mocap_jump, offset: [true, 0, 0]}
      - {kind: imu_bias, at: 1.0, on_enter: hover}
    expect: {outcome: succeeded, path: [hover, lnd], metrics: {x: {}}, colour: red}
  - name: a
    expect: {outcome: crashed}
  - name: Bad
    seed: -1
    expect: {outcome: failed}
""")
    errs = errors_of(f)
    text = "\n".join(errs)
    assert all(e.startswith(f"{f}:") and ": error: " in e for e in errs)
    assert f"{f}:5:36: error: scenario 'a': fault: rotor: Input should be less than or equal to 3" in text
    assert f"{f}:6:9: error: scenario 'a': fault: Input tag 'thrust_los'" in text
    assert f"{f}:7:35: error: scenario 'a': no joint 'knee' (joints: rotor_1, " in text
    assert f"{f}:8:63: error: scenario 'a': no state 'hover/hovr' in the mission; did you mean 'hover/hover'?" in text
    assert f"{f}:9:9: error: scenario 'a': fault: 'offset': expected a number, got a boolean" in text
    assert f"{f}:10:9: error: scenario 'a': fault: give 'at' or 'on_enter', not both" in text
    assert f"{f}:11:48: error: scenario 'a': no state 'lnd' in the mission; did you mean 'land'?" in text
    assert f"{f}:11:64: error: scenario 'a': unknown metric 'x'" in text
    assert f"{f}:11:67: error: scenario 'a': expect: metrics.x: give 'min', 'max' or both" in text
    assert f"{f}:11:72: error: scenario 'a': expect: unknown key 'colour'" in text
    assert f"{f}:12:11: error: duplicate scenario name 'a' (first at line 3)" in text
    assert f"{f}:13:23: error: scenario 'a': expect: outcome: Input should be 'succeeded', " in text
    assert f"{f}:14:11: error: bad scenario name 'Bad'" in text
    assert f"{f}:15:11: error: 'seed' is a whole number" in text


def test_file_level_errors(tmp_path):
    f = tmp_path / "x.test.yaml"
    f.write_text("scenarios: []\n", encoding="utf-8")
    errs = "\n".join(errors_of(f))
    assert "no mission file" in errs and "'scenarios' is a non-empty list" in errs
    f.write_text("scenarios: [\n", encoding="utf-8")
    assert "YAML syntax" in errors_of(f)[0]
    f.write_text("!!python/object/apply:os.system [ls]\n", encoding="utf-8")
    assert "is not allowed" in "\n".join(errors_of(f))
    assert "no such file" in errors_of(tmp_path / "missing.test.yaml")[0]
    f.write_text("mission: m.yaml\nscenarios:\n  - name: a\n"
                 "    faults: [{kind: gust, force: [1e400, 0, 0], duration: 1}]\n    expect: {outcome: succeeded}\n",
                 encoding="utf-8")
    too_large = [e for e in errors_of(f) if ":4:" in e]  # once, by the loader: not again as "not a number"
    assert too_large == [f"{f}:4:35: error: the number 1e400 is too large"], too_large
    f.write_bytes(b"scenarios:\n  - name: a\n    description: caf\xe9\n")  # Latin-1: read as a mission file is
    assert errors_of(f) == [f"{f}:3:21: error: not UTF-8 text: byte 0xe9 (a scenario file is a YAML text file, "
                            "in UTF-8)"]


def test_cli_exit_2_on_invalid_files_and_validate_checks_them(tmp_path, capsys):
    bad = scenario_file(tmp_path, "scenarios:\n  - name: a\n    expect: {outcome: nope}\n")
    assert main(["test", str(bad)]) == 2
    err = capsys.readouterr().err
    assert f"{bad}:4:23: error: " in err and "Traceback" not in err
    assert main(["validate", str(bad)]) == 2
    assert main(["validate", str(MISSIONS / "hover.test.yaml"), str(MISSIONS / "hover.yaml")]) == 0
    assert "hover.test.yaml: ok (5 scenarios of mission 'hover')" in capsys.readouterr().out
    good = scenario_file(tmp_path, "scenarios:\n  - name: a\n    expect: {outcome: succeeded}\n")
    assert main(["test", str(good), "-k", "zzz"]) == 2
    assert main(["test", str(good), "--junit", str(tmp_path)]) == 2


def _result(**kw) -> ScenarioResult:
    sf = load_scenarios(MISSIONS / "hover.test.yaml")
    r = ScenarioResult(str(MISSIONS / "hover.test.yaml"), "hover", sf.scenarios[0])
    r.outcome = "failed"
    r.path = [(0.0, "transform_0/prepare"), (4.0, "hover/travel"), (30.0, "fallback/safe_stop/prepare"),
              (35.0, "fallback/safe_stop/settle"), (40.0, "failed")]
    r.report = {"metrics": {"hover_max_position": [0.2, 0.01, 0.02], "mean_total_thrust": {"fly": 33.0}},
                "steps": [{"message": "timed out after 60 s"}], "messages": [], "robot_time": 40.0}
    r.final = {"standing": True, "why_not": ""}
    for k, v in kw.items():
        setattr(r, k, v)
    return r


def test_judge_each_expectation():
    r = _result()
    ok = Expect(outcome="failed", path=["hover", "fallback/safe_stop"], standing=True, message="timed out",
                metrics={"hover_max_position.0": {"min": 0.15}, "mean_total_thrust.fly": {"max": 34.0},
                         "robot_time": {"max": 50.0}})
    assert judge(ok, r) == []
    bad = Expect(outcome="succeeded", path=["fallback/safe_stop", "hover"], standing=False, message="marker",
                 metrics={"hover_max_position": {"min": 0.15}, "walk_speed": {"min": 0.0}})
    out = judge(bad, r)
    assert out[0] == "outcome failed, expected succeeded"
    assert "state 'hover' not entered (in this order)" in out
    assert any(x.startswith("metric 'hover_max_position' = [0.2, 0.01, 0.02] outside") for x in out)
    assert "metric 'walk_speed' not in the report" in out
    assert "standing at the end, expected not to" in out
    assert "no message contains 'marker'" in out


def test_junit_xml(tmp_path):
    passed = _result()
    failed = _result(failures=["outcome failed, expected succeeded", "state 'land' not entered"])
    broken = _result(error="the fault cannot act on this world: no marker")
    path = tmp_path / "out" / "j.xml"
    write_junit([passed, failed, broken], path)
    root = ET.parse(path).getroot()
    assert root.tag == "testsuites" and root.get("tests") == "3"
    assert root.get("failures") == "1" and root.get("errors") == "1"
    (suite,) = root.findall("testsuite")
    assert suite.get("name") == "hover" and suite.get("tests") == "3"
    cases = suite.findall("testcase")
    assert [c.get("classname") for c in cases] == ["scenarios.hover"] * 3
    assert cases[0].find("failure") is None and cases[0].find("error") is None
    assert cases[1].find("failure").get("message") == "outcome failed, expected succeeded"
    assert "state 'land' not entered" in cases[1].find("failure").text
    assert cases[2].find("error").get("message").startswith("the fault cannot act")


@pytest.mark.scenario
def test_mission_test_runs_judges_and_writes_junit(tmp_path, capsys):
    f = scenario_file(tmp_path, """scenarios:
  - name: lifted_off
    faults: [{kind: gust, force: [0, 0, 18], duration: 0.25, on_enter: walk/prepare, after: 0.5}]
    expect: {outcome: failed, path: [walk/prepare, fallback/safe_stop], message: lifted off, standing: true}
  - name: wrong_expectation
    faults: [{kind: gust, force: [0, 0, 18], duration: 0.25, on_enter: walk/prepare, after: 0.5}]
    expect: {outcome: succeeded}
  - name: no_marker_here
    faults: [{kind: marker_occluded}]
    expect: {outcome: succeeded}
""", mission="walk")
    junit = tmp_path / "j.xml"
    assert main(["test", str(f), "-k", "lifted", "--out", str(tmp_path / "out")]) == 0
    report = (tmp_path / "out" / "walk-lifted_off.json").read_text()
    assert '"faults"' in report and '"triggered_by": "walk/prepare"' in report
    assert main(["test", str(f), "--junit", str(junit)]) == 1
    out = capsys.readouterr().out
    assert "1 passed, 2 failed" in out and "outcome failed, expected succeeded" in out
    cases = {c.get("name"): c for c in ET.parse(junit).getroot().iter("testcase")}
    assert cases["lifted_off"].find("failure") is None
    assert cases["wrong_expectation"].find("failure").get("message") == "outcome failed, expected succeeded"
    assert "no ArUco marker" in cases["no_marker_here"].find("error").get("message")


TINY = "mission: q\nsteps:\n  - wait: {seconds: 0.1}\n"
TINY_TEST = "mission: {mission}\nscenarios:\n  - name: a\n    faults: []\n    expect: {{outcome: succeeded}}\n"


def _tiny(tmp_path: Path, name: str = "ok.test.yaml", mission: str = "q.yaml") -> Path:
    """A 0.1 s mission and a scenario file testing it (a run would take a fraction of a second)."""
    tmp_path.mkdir(parents=True, exist_ok=True)
    (tmp_path / mission).write_text(TINY, encoding="utf-8")
    f = tmp_path / name
    f.write_text(TINY_TEST.format(mission=mission), encoding="utf-8")
    return f


def test_junit_on_the_mission_file_is_refused_before_anything_runs(tmp_path, capsys):
    f = _tiny(tmp_path)
    mission = tmp_path / "q.yaml"
    (tmp_path / "sym.xml").symlink_to(mission)
    (tmp_path / "hard.xml").hardlink_to(mission)
    for junit in (mission, tmp_path / "sym.xml", tmp_path / "hard.xml"):
        assert main(["test", str(f), "--junit", str(junit)]) == 2
        captured = capsys.readouterr()
        assert f"is the mission file of {f} ({mission}): writing it would destroy it" in captured.err
        assert "pass" not in captured.out  # nothing ran
        assert mission.read_text(encoding="utf-8") == TINY
    default = tmp_path / "d.test.yaml"  # no 'mission:': the mission beside it, d.yaml, is protected too
    default.write_text(TINY_TEST.format(mission="d.yaml").split("\n", 1)[1], encoding="utf-8")
    (tmp_path / "d.yaml").write_text(TINY, encoding="utf-8")
    assert main(["test", str(default), "--junit", str(tmp_path / "d.yaml")]) == 2
    assert "is the mission file of" in capsys.readouterr().err
    assert (tmp_path / "d.yaml").read_text(encoding="utf-8") == TINY


def test_out_report_on_the_mission_file_is_refused(tmp_path, capsys):
    t = _tiny(tmp_path, "t.test.yaml", mission="q-a.json")  # named like the report <mission>-<scenario>.json
    assert main(["test", str(t), "--out", str(tmp_path)]) == 2
    assert f"--out report ({t}::a) {tmp_path / 'q-a.json'} is the mission file of {t}" in capsys.readouterr().err
    assert (tmp_path / "q-a.json").read_text(encoding="utf-8") == TINY


def test_out_log_on_the_scenario_file_is_refused(tmp_path, capsys):
    s = _tiny(tmp_path, "q-a.csv")  # named like the log <mission>-<scenario>.csv
    text = s.read_text(encoding="utf-8")
    assert main(["test", str(s), "--out", str(tmp_path)]) == 2
    assert f"--out log ({s}::a) {s} is scenario file 1 ({s}): writing it would destroy it" in capsys.readouterr().err
    assert s.read_text(encoding="utf-8") == text


def test_outputs_that_would_overwrite_each_other_are_refused(tmp_path, capsys):
    ok = _tiny(tmp_path)
    out = tmp_path / "out"
    assert main(["test", str(ok), "--junit", str(out / "q-a.csv"), "--out", str(out)]) == 2
    assert f"--out log ({ok}::a) and --junit are the same file ({out / 'q-a.csv'})" in capsys.readouterr().err
    assert main(["test", str(ok), str(ok), "--out", str(out)]) == 2  # one file twice: the same logs
    assert f"--out log ({ok}::a, given 2 times) and --out log ({ok}::a) are the same" in capsys.readouterr().err
    assert not list(out.iterdir())  # nothing ran, nothing was written
    assert main(["test", str(ok), "--junit", str(out / "j.xml"), "--out", str(out)]) == 0  # apart, they run
    assert sorted(p.name for p in out.iterdir()) == ["j.xml", "q-a.csv", "q-a.json"]


def test_junit_that_fails_after_the_run_is_one_line_not_a_traceback(tmp_path, capsys, monkeypatch):
    def full(results: object, path: object) -> None:
        raise OSError(28, "No space left on device")

    monkeypatch.setattr("aerohumanoid.mission.junit.write_junit", full)
    assert main(["test", str(_tiny(tmp_path)), "--junit", str(tmp_path / "j.xml")]) == 1
    last = capsys.readouterr().err.strip().splitlines()[-1]
    assert last == f"mission: error: cannot write --junit {tmp_path / 'j.xml'}: No space left on device"


def test_a_blackout_on_a_mission_that_never_looks_is_an_error_before_the_robot_moves(tmp_path):
    """The scenario's world is the one `mission run` builds: a camera only for a mission that looks.
    With a camera always there, a blackout on the tiny wait mission passed without meaning anything."""
    from aerohumanoid.mission.scenarios import run_scenario

    (tmp_path / "q.yaml").write_text(TINY)
    f = tmp_path / "b.test.yaml"
    f.write_text("mission: q.yaml\nscenarios:\n  - name: dark\n    faults: [{kind: camera_blackout, at: 0}]\n"
                 "    expect: {outcome: succeeded}\n")
    sf = load_scenarios(f)
    res = run_scenario(sf, sf.scenarios[0])
    assert res.outcome == "error" and res.error is not None and "cannot act on this world" in res.error, res.error
    assert res.robot_time == 0.0


def test_a_mission_key_that_is_no_path_or_names_no_file_is_one_error(tmp_path):
    for value, message in (("5", "'mission' is the mission file's path, relative to this file"),
                           ("/dev/zero", "the mission /dev/zero is not a regular file")):
        f = tmp_path / "m.test.yaml"
        f.write_text(f"mission: {value}\nscenarios:\n  - name: a\n    faults: []\n    expect: {{outcome: succeeded}}\n")
        errs = errors_of(f)
        assert len(errs) == 1 and message in errs[0], errs
