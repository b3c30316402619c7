"""The mission language: safe loading, every error with its FILE:LINE:COL, params, names, modes."""

from __future__ import annotations

from pathlib import Path

import pytest
from stub_robot import TEST_BEHAVIORS

from aerohumanoid.behaviors.safe import SafeStop
from aerohumanoid.control.types import Mode
from aerohumanoid.mission.errors import MissionError, MissionInvalid
from aerohumanoid.mission.language import load_mission

FIX = Path(__file__).parent / "fixtures"


def errors_of(name: str, **kw) -> list[MissionError]:
    with pytest.raises(MissionInvalid) as ei:
        load_mission(FIX / name, **kw)
    return ei.value.errors


def assert_errors(name: str, expected: list[tuple[int, int, str]], **kw) -> list[MissionError]:
    """Exactly these errors, in this order: (line, col, a piece of the message)."""
    errs = errors_of(name, **kw)
    got = [(e.line, e.col, e.message) for e in errs]
    assert len(got) == len(expected), "\n".join(str(e) for e in errs)
    for (line, col, msg), (eline, ecol, piece) in zip(got, expected, strict=True):
        assert (line, col) == (eline, ecol), (line, col, msg, piece)
        assert piece in msg, (msg, piece)
    for e in errs:
        assert str(e).startswith(f"{FIX / name}:{e.line}:{e.col}: error: ")
    return errs


def text_errors(text: str, **kw) -> list[MissionError]:
    with pytest.raises(MissionInvalid) as ei:
        load_mission("inline.yaml", text=text, **kw)
    return ei.value.errors


# ---- safe loading ------------------------------------------------------------------------------


def test_python_tags_are_refused_at_their_line_and_never_run(tmp_path, monkeypatch):
    marker = Path("/tmp/mission_eng/pwned")  # what the fixture's command would create
    marker.parent.mkdir(parents=True, exist_ok=True)
    marker.unlink(missing_ok=True)
    assert_errors("python_tag.yaml", [
        (3, 11, "tag '!!python/object/apply:os.system' is not allowed"),
        (4, 21, "tag '!!binary' is not allowed"),
    ])
    assert not marker.exists()


def test_custom_tag_on_a_mapping_is_refused():
    errs = text_errors("mission: x\nsteps:\n  - wait: !thing {seconds: 1}\n")
    assert [(e.line, e.col) for e in errs] == [(3, 11)]
    assert "tag '!thing' is not allowed" in errs[0].message


def test_yaml_syntax_error_has_a_position():
    (e,) = errors_of("yaml_syntax.yaml")
    assert (e.line, e.col) == (4, 9)
    assert e.message.startswith("YAML syntax:")


def test_duplicate_keys_are_errors():
    assert_errors("duplicate_keys.yaml", [
        (5, 5, "duplicate key 'timeout' (first at line 4)"),
        (6, 24, "duplicate key 'seconds' (first at line 6)"),
    ])


def test_merge_keys_and_non_string_keys_are_refused():
    errs = text_errors("mission: x\nbase: &b {seconds: 1}\nsteps:\n  - wait: {<<: *b}\n  - wait: {[1]: 2}\n")
    msgs = [(e.line, e.message) for e in errs]
    assert (4, "merge keys ('<<') are not supported") in msgs
    assert (5, "mapping keys must be plain strings") in msgs


def test_empty_and_unreadable_files(tmp_path):
    (e,) = text_errors("")
    assert e.message == "the file is empty"
    with pytest.raises(MissionInvalid) as ei:
        load_mission(tmp_path / "nope.yaml")
    assert "cannot read the file" in ei.value.errors[0].message
    assert str(ei.value.errors[0]).startswith(f"{tmp_path / 'nope.yaml'}:1:1: error: ")


def test_on_key_is_not_yaml_1_1_true():
    m = load_mission("x.yaml", text="mission: x\nsteps:\n  - wait: {seconds: 1}\n    on: {timeout: next}\n")
    assert m.steps[0].on["timeout"] == "next"


# ---- every error, with all of a file's errors listed -------------------------------------------


def test_many_errors_in_one_file_are_all_listed():
    errs = assert_errors("many_errors.yaml", [
        (1, 10, "bad mission name 'Bad-Name'"),
        (2, 1, "unknown top-level key 'wrld'; did you mean 'world'?"),
        (5, 5, "unknown behaviour 'flyy'; did you mean 'fly'?"),
        (6, 5, "'fly' needs mode air, but the robot is in leg mode here (at the start)"),
        (6, 22, "undefined parameter 'hh'; did you mean 'h'?"),
        (6, 32, "fly: unknown argument 'sped'; did you mean 'speed'?"),
        (7, 21, "transform: 'to': Input should be 'air', 'leg' or 'wheel' (got 'water')"),
        (8, 5, "unknown step key 'timout'; did you mean 'timeout'?"),
        (9, 21, "wait: 'seconds': Input should be greater than or equal to 0 (got -1)"),
        (10, 10, "unknown outcome 'faild'; did you mean 'failed'?"),
        (10, 32, "unknown target 'nowhere' for 'timeout'"),
        # no "'drive' needs mode wheel" at 11:5: after the refused transform (7:21) the mode is unknown
        (11, 12, "drive: give 'distance' or 'to', not both"),
    ])
    assert str(MissionInvalid(errs)).count("\n") == len(errs) - 1


def test_structure_errors():
    assert_errors("structure.yaml", [
        (2, 13, "'on_failure' must be 'safe', 'none' or a list of steps"),
        (4, 5, "a step is a mapping with one behaviour key"),
        (5, 5, "a step needs a behaviour key (one of: "),
        (7, 5, "a step has exactly one behaviour; this one has 'wait' and 'fly'"),
        (8, 11, "the arguments of 'wait' must be a mapping"),
        (9, 11, "bad step name '3rd'"),
        (11, 11, "'next' is reserved"),
        (15, 11, "duplicate step name 'twin' (first at line 13)"),
        (18, 14, "'timeout' must be a positive, finite number of seconds (got -2)"),
        (19, 12, "'retry' must be a whole number from 0 to 100 (got 1.5)"),
        (21, 9, "'on' must be a mapping of outcome: target"),
        (23, 19, "the target of 'timeout' must be a step name"),
    ])


def test_sequence_errors():
    assert_errors("sequences.yaml", [
        (3, 32, "the steps of sequence 'a': the list is empty"),
        (3, 36, "unknown key 'extra' in 'sequence'"),
        (4, 15, "'sequence' needs 'steps'"),
        (5, 11, "the sequence is named twice"),
        (7, 15, "'sequence' takes a mapping"),
        (15, 33, "unknown target 'outer_step' for 'succeeded'"),  # targets are siblings only
    ])


def test_top_level_world_robot_and_params_errors():
    assert_errors("top_level.yaml", [
        (1, 1, "missing 'mission: <name>'"),
        (1, 1, "missing 'steps: [...]'"),
        (1, 14, "'description' must be text"),
        (2, 8, "unknown world 'wal'"),
        (3, 9, "robot: unknown parameter 'payload'; did you mean 'payload_mass'?"),
        (3, 43, "robot: 'flight_unit.mass': Input should be greater than 0 (got -1)"),
        (4, 10, "bad parameter name '1x'"),
        (4, 34, "parameter 'nested' must be a scalar or a list"),
        (5, 1, "unknown top-level key 'stepz'; did you mean 'steps'?"),
    ])


def test_empty_steps():
    assert_errors("empty_steps.yaml", [(2, 8, "'steps': the list is empty")])


def test_world_params_are_checked_by_the_world(monkeypatch):
    errs = text_errors("mission: x\nworld: flat\nworld_params: {marker: 3}\nsteps:\n  - wait: {seconds: 1}\n")
    assert [(e.line, e.col) for e in errs] == [(3, 16)]
    assert errs[0].message.startswith("world_params: unknown key 'marker'")


def test_missing_argument_and_bad_tuple_item():
    errs = text_errors("mission: x\nsteps:\n  - transform: {to: air}\n  - fly: {speed: 1}\n"
                       "  - fly: {to: [0, 0, high]}\n")
    assert [(e.line, e.col) for e in errs] == [(4, 10), (5, 22)]
    assert errs[0].message == "fly: missing argument 'to'"
    assert "'to[2]'" in errs[1].message and "high" in errs[1].message


def test_unknown_behaviour_without_close_match_lists_them():
    (e,) = text_errors("mission: x\nsteps:\n  - zzzzqq: {}\n")
    assert (e.line, e.col) == (3, 5)
    assert "unknown behaviour 'zzzzqq' (behaviours: transform, fly" in e.message


# ---- params ---------------------------------------------------------------------------------


def test_params_errors():
    assert_errors("params.yaml", [
        (9, 34, "undefined parameter 'speed'"),
        (13, 14, "unclosed parameter reference in '${bad'"),
    ])


def test_params_substitution_keeps_types_and_interpolates():
    text = (FIX / "params.yaml").read_text().replace(', speed: "${speed}"', "").replace(
        '    timeout: "${bad"\n', "")
    m = load_mission("p.yaml", text=text)
    assert m.steps[0].args.height == 1.2
    assert m.steps[1].name == "fly_fast"
    assert m.steps[1].args.to == (1.0, 0.5, 1.2)
    assert m.steps[2].args.tolerance == 1.2
    assert m.description == "cruise at 1.2 m, costs $5"


def test_set_overrides_params_as_yaml_scalars():
    text = "mission: x\nparams: {h: 1.0, n: 2}\nsteps:\n  - transform: {to: air, height: '${h}'}\n" \
           "  - wait: {seconds: '${n}'}\n"
    m = load_mission("x.yaml", {"h": "2.5", "n": "3"}, text=text)
    assert m.steps[0].args.height == 2.5 and m.steps[1].args.seconds == 3
    assert m.params == {"h": 2.5, "n": 3}
    errs = text_errors(text, overrides={"hh": "1", "n": "abc"})
    msgs = [e.message for e in errs]
    assert "--set hh: the mission has no parameter 'hh'; did you mean 'h'?" in msgs[0]
    assert any("wait: 'seconds'" in m and "'abc'" in m for m in msgs)
    assert (errs[0].line, errs[0].col) == (2, 9)  # at 'params:', the mapping the key is missing from
    assert str(errs[0]).startswith("inline.yaml:2:9: error: --set hh")


def test_bad_reference_name():
    (e,) = text_errors("mission: x\nparams: {a: 1}\nsteps:\n  - wait: {seconds: '${1a}'}\n")
    assert (e.line, e.col) == (4, 21) and "bad parameter reference" in e.message


# ---- names, nesting, defaults ----------------------------------------------------------------------


def test_default_names_nesting_and_defaults():
    m = load_mission(FIX / "valid_full.yaml")
    assert [s.name for s in m.steps] == ["transform_0", "patrol", "fly_2", "land"]
    patrol = m.steps[1]
    assert patrol.is_sequence and patrol.timeout == 60.0
    assert [c.path_str for c in patrol.children] == ["patrol/fly_0", "patrol/rest"]
    assert patrol.children[0].retry == 1
    assert m.steps[2].on == {"succeeded": "next", "failed": "land", "timeout": "fail", "aborted": "fail"}
    assert (m.steps[0].line, m.steps[0].col) == (9, 5)
    assert m.robot is not None and m.robot.payload_mass == 0.1
    assert m.on_failure == "safe" and m.fallback[0].behavior is SafeStop


def test_sequences_nest_to_any_depth():
    text = ("mission: deep\nsteps:\n  - sequence:\n      name: a\n      steps:\n        - sequence:\n"
            "            name: b\n            steps:\n              - sequence:\n                  steps:\n"
            "                    - wait: {seconds: 1}\n")
    m = load_mission("d.yaml", text=text)
    leaf = m.steps[0].children[0].children[0].children[0]
    assert leaf.path_str == "a/b/sequence_0/wait_0" and leaf.line == 11


# ---- the static mode and holding check ----------------------------------------------------------


def test_mode_and_holding_mismatches_at_their_lines():
    assert_errors("modes.yaml", [
        (3, 5, "'fly' needs mode air, but the robot is in leg mode here (at the start)"),
        (6, 5, "'place_on_wall' needs a held object, but the hands are empty here (after fly_2)"),
        (8, 5, "'pick' needs mode leg, but the robot is in wheel mode here (after transform_4)"),
        (9, 5, "'pick' needs mode leg"),
        (9, 5, "'pick' needs empty hands, but the robot holds 'plate' here (after pick_5)"),
        (10, 5, "'walk' needs mode leg, but the robot is in wheel mode here (after pick_6)"),
    ])


def test_every_path_of_on_routing_is_checked():
    # transform_0 --failed--> hop: hop may start in leg mode although the straight path is in air.
    assert_errors("routing_modes.yaml", [
        (6, 5, "'fly' needs mode air, but the robot is in leg mode here (after transform_0 failed, on failed: hop)"),
    ])


def test_fallback_steps_are_checked_from_every_failure_point():
    assert_errors("fallback_modes.yaml", [(4, 5, "'fly' needs mode air")])


def test_a_correct_mission_passes_and_holding_follows_pick():
    text = ("mission: carry\nsteps:\n  - pick: {object: plate}\n  - transform: {to: air}\n"
            "  - place_on_wall: {marker: 7}\n  - transform: {to: leg}\n  - pick: {object: plate}\n")
    m = load_mission("c.yaml", text=text)
    assert [s.key for s in m.steps] == ["pick", "transform", "place_on_wall", "transform", "pick"]


def test_retry_path_is_followed_and_sequence_modes_propagate():
    text = ("mission: r\nsteps:\n  - sequence:\n      name: up\n      steps:\n"
            "        - transform: {to: air}\n  - fly: {to: [0, 0, 1]}\n  - script: {to_mode: leg}\n"
            "    retry: 1\n  - fly: {to: [0, 0, 1]}\n")
    errs = text_errors(text, behaviors=TEST_BEHAVIORS)
    # the second fly follows a mode change to leg; the retry of script adds no new mode for script itself
    assert [(e.line, e.message.split(",")[0]) for e in errs] == [(10, "'fly' needs mode air")]


def test_leaves_mode_of_script_behaviour():
    from stub_robot import Script

    assert Script.leaves_mode(Script.Args(to_mode="air"), Mode.LEG) is Mode.AIR


def test_a_refused_tag_does_not_hide_the_files_other_errors():
    errs = text_errors("mission: x\nworld: flatt\nsteps:\n  - wait: {seconds: !!python/object:os.system 1}\n"
                       "  - flyy: {to: [0, 0, 1]}\n")
    got = sorted((e.line, e.col, e.message.split(";")[0]) for e in errs)
    assert [(g[0], g[1]) for g in got] == [(2, 8), (4, 21), (5, 5)], got
    assert "tag '!!python/object:os.system' is not allowed" in got[1][2]


def test_infinite_numbers_and_booleans_are_not_numbers():
    errs = text_errors("mission: x\nsteps:\n  - wait: {seconds: .inf}\n    timeout: .inf\n"
                       "  - transform: {to: air, height: true}\n")
    got = [(e.line, e.col, e.message) for e in errs]
    assert (3, 21) == got[0][:2] and "finite" in got[0][2]
    assert (4, 14) == got[1][:2] and "finite" in got[1][2]
    assert got[2][0] == 5 and "expected a number, got a boolean" in got[2][2]


def test_fly_targets_below_the_standing_height_are_refused():
    errs = text_errors("mission: x\nsteps:\n  - transform: {to: air}\n  - fly: {to: [0, 0, 0.1]}\n")
    assert [(e.line, e.col) for e in errs] == [(4, 15)]  # at the value of 'to', not at fly's arguments
    assert "below 0.35 m" in errs[0].message


# ---- bounded input: aliases, depth, size, numbers --------------------------------------------------


HANG_GUARD = 10.0
"""s of CPU time: a check taking longer is a hang (a guard against unbounded work, not a speed figure)."""


def _bounded(text: str) -> tuple[list[MissionError], float, int]:
    """The errors of ``text``, the seconds and peak bytes it took to refuse it."""
    import time
    import tracemalloc

    tracemalloc.start()
    t0 = time.process_time()
    try:
        errs = text_errors(text)
    finally:
        elapsed = time.process_time() - t0
        peak = tracemalloc.get_traced_memory()[1]
        tracemalloc.stop()
    return errs, elapsed, peak


def test_an_alias_bomb_is_refused_at_the_alias_in_bounded_time_and_memory():
    lines = ["a0: &a0 [x,x,x,x,x,x,x,x,x,x]"]
    lines += [f"a{i}: &a{i} [" + ",".join([f"*a{i - 1}"] * 10) + "]" for i in range(1, 10)]
    text = "mission: bomb\n" + "\n".join(lines) + "\nsteps:\n  - wait: {seconds: 1}\n"
    assert len(text) < 550  # ten levels of ten aliases: 10**10 values if expanded
    (e,), elapsed, peak = _bounded(text)
    assert "more than 20000 values (aliases counted as the copies they stand for)" in e.message
    assert (e.line, e.col) == (6, 10)  # the alias that crosses the bound
    assert elapsed < HANG_GUARD and peak < 50e6, (elapsed, peak)


def test_a_recursive_alias_is_refused():
    (e,) = text_errors("mission: x\nsteps: &s\n  - sequence: {steps: *s}\n")
    assert (e.line, e.col) == (3, 23) and "refers to a value that contains it" in e.message


@pytest.mark.parametrize("text", [
    "mission: deep\nsteps: [" + "{sequence: {steps: [" * 163 + "{wait: {seconds: 1}}" + "]}}" * 163 + "]\n",
    "mission: deep\nsteps: " + "[" * 329 + "]" * 329 + "\n",
    "mission: deep\nparams: {p: " + "[" * 200 + "]" * 200 + "}\nsteps: [{wait: {seconds: 1}}]\n",
    "mission: deep\na: &a " + "[" * 40 + "]" * 40 + "\nb: &b " + "[" * 30 + "*a" + "]" * 30 + "\nsteps: []\n",
])
def test_deep_nesting_is_an_error_at_its_place_not_a_recursion_error(text):
    errs, elapsed, peak = _bounded(text)
    assert len(errs) == 1 and "nested deeper than 64 levels" in errs[0].message, errs
    assert errs[0].line >= 2 and elapsed < HANG_GUARD


def test_parameters_cannot_expand_past_the_bounds():
    many = ", ".join(["1"] * 1000)
    text = f"mission: x\nparams: {{p: [{many}]}}\nsteps:\n" + "".join(
        f"  - wait: {{seconds: 1}}\n    name: w{i}\n    on: {{failed: '${{p}}'}}\n" for i in range(60))
    errs, elapsed, _ = _bounded(text)
    assert any("parameters expand to more than 20000 values" in e.message for e in errs)
    long = "x" * 60_000
    errs, elapsed, peak = _bounded(f"mission: x\nparams: {{s: {long}}}\ndescription: '${{s}}${{s}}${{s}}'\n"
                                   "steps: [{wait: {seconds: 1}}]\n")
    assert [(e.line, "expands to more than 64 Ki characters" in e.message) for e in errs] == [(3, True)]
    assert elapsed < HANG_GUARD and peak < 50e6


def test_huge_numbers_are_refused_at_their_place():
    errs = text_errors("mission: x\nsteps:\n  - wait: {seconds: 1}\n    timeout: " + "9" * 400 + "\n"
                       "  - wait: {seconds: 1" + "0" * 5000 + "}\n  - wait: {seconds: 1e400}\n")
    assert [(e.line, e.col) for e in errs] == [(4, 14), (5, 21), (6, 21)]
    assert all("is too large" in e.message for e in errs)


def test_files_larger_than_the_limit_are_refused_unread(tmp_path):
    from aerohumanoid.mission.checkutil import MAX_FILE_BYTES

    big = tmp_path / "big.yaml"
    big.write_text("mission: x\n" + "#" * MAX_FILE_BYTES)
    (e,) = errors_of(big)
    assert "larger than 1024 KiB" in e.message
    many = tmp_path / "many.yaml"  # under the byte limit, over the value limit: stops early
    many.write_text("mission: x\nsteps:\n" + "  - wait: {seconds: 1}\n" * 40_000)
    (e,) = errors_of(many)
    assert "more than 20000 values" in e.message and e.line == 4002
    (e,) = text_errors("mission: x\nsteps:\n" + "  - wait: {seconds: 1}\n" * 1001)
    assert (e.line, e.col) == (3, 3) and "more than 1000 steps in one list" in e.message


# ---- every error on one line with FILE:LINE:COL ---------------------------------------------------


@pytest.mark.parametrize("char", ["\x00", "\x1b", "\x7f", "\x85\x00", "\ufffe"])
def test_control_characters_are_an_error_at_their_position(char):
    (e,) = text_errors(f"mission: x\nsteps:\n  - wait: {{seconds: 1}} # a{char}\n")
    assert (e.line, e.col) == (3, 27 + (1 if char.startswith("\x85") else 0))
    assert "control character U+" in e.message and "\n" not in str(e)


def test_a_file_that_is_not_utf8_is_an_error_at_the_bad_byte(tmp_path):
    f = tmp_path / "latin.yaml"
    f.write_bytes("mission: x\ndescription: café \xe9\n".encode()[:-3] + b"\xff\n")
    (e,) = errors_of(f)
    assert (e.line, e.col) == (2, 19) and "not UTF-8 text: byte 0xff" in e.message


def test_messages_never_span_lines_and_user_text_is_cut():
    errs = text_errors('mission: x\nsteps:\n  - wait: {seconds: 1, "a\\nb\\rc": 1}\n  - "'
                       + "q" * 1000 + '": {}\n')
    assert len(errs) == 2
    for e in errs:
        assert "\n" not in str(e) and "\r" not in str(e) and len(str(e)) < 500, str(e)
    assert "a\\nb\\rc" in errs[0].message


def test_set_errors_are_one_line_at_the_parameters_definition():
    text = "mission: x\nparams:\n  h: 1.0\nsteps:\n  - transform: {to: air, height: '${h}'}\n"
    for raw, piece in [("[1", "YAML syntax"), ("{a: 1}", "not a mapping"), ("a: b: c", "YAML syntax"),
                       ("\x00", "control character"), ("1e999", "too large"), ("[[1]]", "list of scalars")]:
        (e,) = text_errors(text, overrides={"h": raw})
        assert (e.line, e.col) == (3, 3) and piece in e.message and "\n" not in str(e), (raw, str(e))
        assert e.message.startswith("--set h=")


def test_an_error_caused_by_an_earlier_one_is_not_reported_again():
    text = ("mission: x\nparams: {height: 1.0}\nsteps:\n  - drive: {distance: 1}\n"
            "  - transform: {to: air, height: '${height}'}\n  - fly: {to: [0, 0, 1]}\n")
    (e1, e2) = text_errors(text, overrides={"height": "abc"})
    # drive needs wheel mode at the start, whatever the refused transform would have done: reported
    assert e1.line == 4 and "'drive' needs mode wheel" in e1.message
    assert (e2.line, e2.col) == (5, 34) and "expected a number, got text 'abc'" in e2.message
    # ... but not "'fly' needs mode air": that follows from the refused transform
    assert load_mission("x.yaml", {"height": "1.5"}, text=text.replace("  - drive: {distance: 1}\n", ""))


# ---- numbers mean one thing: YAML 1.2 decimal numbers, text is never a number ---------------------


@pytest.mark.parametrize("written, value", [("1e3", 1000.0), ("1.5e+1", 15.0), ("2", 2), ("0.5", 0.5),
                                            ("-0", 0), ("+3", 3)])
def test_decimal_numbers_are_numbers_everywhere(written, value):
    m = load_mission("n.yaml", text=f"mission: x\nsteps:\n  - wait: {{seconds: {written.lstrip('-')}}}\n"
                                    f"    timeout: {written.lstrip('-+') if value != 0 else 1}\n")
    assert m.steps[0].args.seconds == abs(value)
    m = load_mission("n.yaml", {"s": written.lstrip("-")},
                     text="mission: x\nparams: {s: 1}\nsteps:\n  - wait: {seconds: '${s}'}\n")
    assert m.steps[0].args.seconds == abs(value)


@pytest.mark.parametrize("written", ["1:30", "0b101", "0x1f", "0o17", "010", "1_000", '"5"', "'1.5'", "yes", "on",
                                     "'true'"])
def test_yaml_1_1_numbers_and_quoted_numbers_are_text_everywhere(written):
    for place in (f"  - wait: {{seconds: {written}}}\n", f"  - wait: {{seconds: 1}}\n    timeout: {written}\n",
                  f"  - transform: {{to: air, height: {written}}}\n"):
        errs = text_errors(f"mission: x\nsteps:\n{place}")
        assert len(errs) == 1, (place, errs)
        assert "expected a number, got text" in errs[0].message or "'timeout' must be" in errs[0].message
    errs = text_errors("mission: x\nparams: {s: 1}\nsteps:\n  - wait: {seconds: '${s}'}\n", overrides={"s": written})
    assert len(errs) == 1 and "expected a number, got text" in errs[0].message
    errs = text_errors(f"mission: x\nrobot: {{payload_mass: {written}}}\nsteps:\n  - wait: {{seconds: 1}}\n")
    assert len(errs) == 1 and "robot: 'payload_mass': expected a number, got text" in errs[0].message


def test_text_booleans_and_whole_numbers():
    errs = text_errors("mission: x\nsteps:\n  - walk: {distance: 1, thrust: 'yes'}\n"
                       "  - walk: {distance: 1, thrust: 1}\n  - pick: {object: 5}\n")
    assert [e.message.split(",")[0] for e in errs] == ["walk: 'thrust': expected true or false",
                                                      "walk: 'thrust': expected true or false",
                                                      "pick: 'object': expected text"]
    m = load_mission("w.yaml", text="mission: x\nsteps:\n  - wait: {seconds: 1}\n    retry: 2.0\n")
    assert m.steps[0].retry == 2 and isinstance(m.steps[0].retry, int)


def test_names_are_literal_not_parameters():
    errs = text_errors("mission: '${n}'\nparams: {n: x, s: w}\nsteps:\n  - wait: {seconds: 1}\n    name: '${s}'\n"
                       "    on: {timeout: '${s}'}\n")
    assert [(e.line, "cannot come from a parameter" in e.message) for e in errs] == [(1, True), (5, True), (6, True)]


# ---- mission names fit every filesystem ------------------------------------------------------------


def test_mission_names_are_short_portable_file_names():
    ok = "a" * 64
    assert load_mission("n.yaml", text=f"mission: {ok}\nsteps: [{{wait: {{seconds: 1}}}}]\n").name == ok
    for bad in ["a" * 65, "a" * 300, "Ünï", "a/b", "a.b", "con:x", "a b", "_a", "1a"]:
        (e,) = text_errors(f"mission: '{bad}'\nsteps: [{{wait: {{seconds: 1}}}}]\n")
        assert "bad mission name" in e.message and "at most 64 characters" in e.message


def test_world_params_follow_the_number_rule_too():
    text = ("mission: x\nworld: wall\nworld_params: {marker: {id: '7', size: 0.1}, wall: yes}\n"
            "steps: [{wait: {seconds: 1}}]\n")
    errs = text_errors(text)
    assert [(e.line, e.col, e.message.split(" (")[0]) for e in errs] == [
        (3, 29, "world_params: 'marker.id': expected a number, got text '7'"),
        (3, 52, "world_params: 'wall': expected true or false, got 'yes'")]
    # inside a tuple of numbers too (a Real there is Annotated, which pydantic leaves on a tuple's items)
    text = ("mission: x\nworld: wall\nworld_params: {marker: {position: ['1.5', 0, 1.2]}, plate: {size: [0.16, 0.14, "
            "'0.06']}}\nsteps: [{wait: {seconds: 1}}]\n")
    assert [(e.col, e.message.split(" (")[0]) for e in text_errors(text)] == [
        (36, "world_params: 'marker.position[0]': expected a number, got text '1.5'"),
        (80, "world_params: 'plate.size[2]': expected a number, got text '0.06'")]


def test_a_walk_or_a_retry_too_large_to_end_is_refused_at_its_place():
    """A walk's gait is planned whole before its first step (1e17 m: memory without end), and a step
    retried 1e17 times with a tiny timeout never ends: both are errors where they are written."""
    errs = text_errors("mission: w\nsteps:\n  - walk: {distance: 1e17}\n    retry: 1e17\n    timeout: 1e-300\n")
    assert [(e.line, e.col) for e in errs] == [(3, 22), (4, 12)]
    assert "less than or equal to 20" in errs[0].message and "from 0 to 100" in errs[1].message
    load_mission("ok.yaml", text="mission: w\nsteps:\n  - walk: {distance: -20}\n    retry: 100\n")


def test_a_control_rate_the_controller_cannot_hold_is_refused():
    """rate 1e6: a 0.1 s wait took 33 s of wall time; rate 0.001: one tick of 1000 s."""
    for rate in ("1e6", "0.001"):
        (err,) = text_errors(f"mission: r\nrobot: {{control: {{rate: {rate}}}}}\nsteps:\n  - wait: {{seconds: 0.1}}\n")
        assert "'control.rate'" in err.message and err.line == 2


def test_a_set_value_its_use_refuses_is_an_error_at_the_use_naming_the_set():
    text = "mission: h\nparams: {h: 1.0}\nsteps:\n  - transform: {to: air, height: '${h}'}\n  - transform: {to: leg}\n"
    (err,) = text_errors(text, overrides={"h": "abc"})
    assert (err.line, err.col) == (4, 34) and err.message.endswith("got text 'abc' (the value of --set h)")
    (err,) = text_errors(text.replace("1.0", "'abc'"))  # the file's own value: no --set to name
    assert "--set" not in err.message


def test_a_check_of_a_list_names_the_set_that_gave_a_value_inside_it():
    """``fly: {to: [0, 0, ${h}]}`` below the floor is an error at 'to', whose value --set gave in part."""
    text = "mission: h\nparams: {h: 0.6}\nsteps:\n  - transform: {to: air}\n  - fly: {to: [0, 0, '${h}']}\n"
    (err,) = text_errors(text, overrides={"h": "-5"})
    assert "below" in err.message and err.message.endswith("(the value of --set h)"), err.message
    (err,) = text_errors(text.replace("0.6", "-5"))
    assert "--set" not in err.message
    # an error at a map, about its keys, is not the value's: fly without 'to', its speed from --set
    (err,) = text_errors("mission: h\nparams: {v: 0.4}\nsteps:\n  - transform: {to: air}\n"
                         "  - fly: {speed: '${v}'}\n", overrides={"v": "0.3"})
    assert "missing argument 'to'" in err.message and "--set" not in err.message, err.message


def test_a_boolean_for_a_number_is_one_error_at_the_value():
    errs = text_errors("mission: p\nworld: wall\nsteps:\n  - transform: {to: air}\n"
                       "  - place_on_wall: {marker: true}\n")
    marker = [e for e in errs if "'marker'" in e.message]
    assert [(e.line, e.col) for e in marker] == [(5, 29)] and "got a boolean (true)" in marker[0].message


@pytest.mark.parametrize("value, step, said", [
    (".nan", 'transform: {to: leg, height: "${h}"}', ".nan is not a finite number"),
    ("[1.0, .inf, 1.0]", 'fly: {to: "${h}"}', ".inf is not a finite number"),
])
def test_a_parameter_the_loader_refused_is_reported_once_not_again_where_it_is_used(value, step, said):
    """``params: {h: .nan}`` is one error, at its value: the step that uses it got a second one too, at a line
    that is right (``'height': Input should be a valid number (got None)``)."""
    errs = text_errors(f"mission: m\nparams: {{h: {value}}}\nsteps:\n  - transform: {{to: air}}\n  - {step}\n")
    assert [(e.line, e.message) for e in errs] == [(2, said)], errs


def test_robot_overrides_the_world_cannot_build_are_refused_at_validate():
    """A flight unit of 1e17 kg and a servo range [0, 0] passed validate, then failed the run's world."""
    for over, said in (("{flight_unit: {mass: 1e17}}", "less than or equal to 100"),
                       ("{flight_unit: {alpha_min: 0, alpha_max: 0}}", "alpha_min < 0 < alpha_max")):
        (err,) = text_errors(f"mission: m\nrobot: {over}\nsteps:\n  - wait: {{seconds: 0.1}}\n")
        assert err.line == 2 and said in err.message, err.message
