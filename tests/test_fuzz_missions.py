"""Fuzzing ``mission validate`` with hypothesis: mutations of every shipped mission, generated
YAML trees, hostile YAML (alias bombs, depth, size) and raw bytes, plus ``--set`` values.

Every case goes through the CLI's ``main`` and must end with exit 0 or 2, print no traceback and no
"internal error", give every error line as ``FILE:LINE:COL: error: ...`` and stay within a hang guard
(seconds) and, for the hostile inputs, a memory bound (tracemalloc peak). Fixed settings and
``derandomize`` keep the run repeatable and under a minute; ``FUZZ_EXAMPLES=N`` scales every test's
number of cases (e.g. 10 for a long hunt).
"""

from __future__ import annotations

import io
import os
import re
import time
import tracemalloc
from contextlib import redirect_stderr, redirect_stdout
from pathlib import Path

import pytest
import yaml
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from aerohumanoid.mission.cli import main

MISSIONS = sorted(p for p in (Path(__file__).parent.parent / "missions").glob("*.yaml")
                  if not p.name.endswith(".test.yaml"))  # not the scenario files (docs/testing.md)
TEXTS = [p.read_text() for p in MISSIONS]
SCALE = float(os.environ.get("FUZZ_EXAMPLES", "1"))
HANG_GUARD = 10.0
"""s of CPU time: a case taking longer is a hang (a guard against unbounded work, not a speed figure;
CPU time, so that a loaded machine does not make it fail)."""
MEMORY_BOUND = 200e6
"""bytes of Python allocations (tracemalloc peak) a hostile case may take."""
ERROR_LINE = re.compile(r"^.+:[1-9][0-9]*:[1-9][0-9]*: (error|note): [^\n]+$")
CASES = {"count": 0}


def fuzz_settings(n: int) -> settings:
    return settings(max_examples=max(1, int(n * SCALE)), derandomize=True, deadline=None, database=None,
                    suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large,
                                           HealthCheck.filter_too_much, HealthCheck.large_base_example])


def check_file(data: bytes | str, tmp: Path, *sets: str, measure_memory: bool = False) -> None:
    """``mission validate`` (or, with ``sets``, the load of ``run``) on ``data``: the contract above."""
    CASES["count"] += 1
    f = tmp / "case.yaml"
    f.write_bytes(data if isinstance(data, bytes) else data.encode("utf-8", "surrogatepass"))
    err, out = io.StringIO(), io.StringIO()
    if measure_memory:
        tracemalloc.start()
    t0 = time.process_time()
    try:
        with redirect_stderr(err), redirect_stdout(out):
            if sets:
                from aerohumanoid.mission.cli import _load

                code = 0 if _load(str(f), dict(s.split("=", 1) for s in sets)) else 2
            else:
                code = main(["validate", str(f)])
    finally:
        elapsed = time.process_time() - t0
        peak = tracemalloc.get_traced_memory()[1] if measure_memory else 0
        if measure_memory:
            tracemalloc.stop()
    text = err.getvalue()
    assert code in (0, 2), (code, text)
    assert "Traceback" not in text and "internal error" not in text, text
    assert elapsed < HANG_GUARD, f"{elapsed:.1f} s"
    assert peak < MEMORY_BOUND, f"{peak / 1e6:.0f} MB"
    lines = text.splitlines()
    assert (code == 2) == bool(lines), (code, text)
    for line in lines:
        assert ERROR_LINE.match(line) and line.startswith(f"{f}:"), repr(line)


@pytest.fixture(scope="module")
def tmp(tmp_path_factory) -> Path:
    return tmp_path_factory.mktemp("fuzz")


@pytest.fixture(autouse=True)
def _report_case_count(request):
    """How many cases each test checked, for the line at the end of the run (tests/conftest.py; it sums
    the counts of every xdist worker)."""
    before = CASES["count"]
    yield
    request.node.user_properties.append(("fuzz_cases", CASES["count"] - before))


# ---- mutations of the shipped missions -----------------------------------------------------------

HOSTILE_CHARS = st.sampled_from(list("{}[]:,-#&*!|>'\"%@`?\\\t\n \x00\x1b\x7f\x85\ufeff\u2028é$0.e+")
                                + ["${", "${x}", "$$", "<<", "!!python/object:os.system", "*a", "&a", "---",
                                   "...", "1:30", "0x1f", "1e400", ".inf", "~", "yes", "\r\n", "  ", "- "])


@st.composite
def mutated_text(draw: st.DrawFn) -> str:
    text = draw(st.sampled_from(TEXTS))
    for _ in range(draw(st.integers(1, 6))):
        i = draw(st.integers(0, len(text)))
        action = draw(st.sampled_from(["insert", "delete", "replace", "duplicate_line"]))
        if action == "insert":
            text = text[:i] + draw(HOSTILE_CHARS) + text[i:]
        elif action == "delete":
            text = text[:i] + text[i + draw(st.integers(1, 20)):]
        elif action == "replace":
            text = text[:i] + draw(HOSTILE_CHARS) + text[i + 1:]
        else:
            lines = text.splitlines(keepends=True)
            j = draw(st.integers(0, max(0, len(lines) - 1)))
            text = "".join(lines[:j + 1] + lines[j:])
    return text


@fuzz_settings(350)
@given(text=mutated_text())
def test_mutated_shipped_missions(text, tmp):
    check_file(text, tmp)


# ---- generated trees in the mission vocabulary ------------------------------------------------------

KEYS = st.sampled_from(["mission", "steps", "params", "world", "world_params", "robot", "on_failure",
                        "description", "name", "timeout", "retry", "on", "sequence", "transform", "fly", "walk",
                        "drive", "pick", "place_on_wall", "wait", "to", "height", "seconds", "speed", "yaw",
                        "distance", "object", "marker", "failed", "succeeded", "payload_mass", "flight_unit",
                        "x", "1", "on", "<<"]) | st.text(max_size=8)
SCALARS = (st.none() | st.booleans() | st.integers(-10**25, 10**25)
           | st.floats(allow_nan=True, allow_infinity=True) | st.text(max_size=12)
           | st.sampled_from(["air", "leg", "wheel", "next", "fail", "${p}", "${x", "1:30", "5", "plate", "flat"]))
TREES = st.recursive(SCALARS, lambda kids: st.lists(kids, max_size=5) | st.dictionaries(KEYS, kids, max_size=5),
                     max_leaves=40)


@st.composite
def mission_tree(draw: st.DrawFn) -> str:
    doc = {"mission": draw(st.sampled_from(["fuzz", "Bad", "x" * 70, 5])),
           "steps": draw(st.lists(st.dictionaries(KEYS, TREES, min_size=1, max_size=3), max_size=4)),
           **draw(st.dictionaries(KEYS, TREES, max_size=3))}
    return yaml.safe_dump(doc, default_flow_style=draw(st.sampled_from([False, True, None])), allow_unicode=True)


@st.composite
def mutated_tree(draw: st.DrawFn) -> str:
    """A shipped mission with one value (anywhere in its tree) replaced by a generated one."""
    from aerohumanoid.mission.yamlnodes import load_nodes, plain

    doc = plain(load_nodes(draw(st.sampled_from(TEXTS))))
    paths: list[tuple[object, object]] = []

    def collect(node: object) -> None:
        items = node.items() if isinstance(node, dict) else enumerate(node) if isinstance(node, list) else []
        for k, v in list(items):
            paths.append((node, k))
            collect(v)

    collect(doc)
    parent, key = draw(st.sampled_from(paths))
    parent[key] = draw(TREES)  # type: ignore[index]
    return yaml.safe_dump(doc, default_flow_style=draw(st.sampled_from([False, None])), allow_unicode=True)


@fuzz_settings(300)
@given(text=st.one_of(mission_tree(), mutated_tree()))
def test_generated_trees(text, tmp):
    check_file(text, tmp)


# ---- hostile YAML: aliases, depth, size, bytes ----------------------------------------------------------


@st.composite
def alias_bomb(draw: st.DrawFn) -> str:
    levels, fan = draw(st.integers(1, 14)), draw(st.integers(1, 14))
    lines = [f"a0: &a0 [{','.join(['x'] * fan)}]"]
    lines += [f"a{i}: &a{i} [" + ",".join([f"*a{i - 1}"] * fan) + "]" for i in range(1, levels)]
    where = draw(st.sampled_from(["top", "params", "args"]))
    last = f"*a{levels - 1}"
    body = {"top": f"extra: {last}\nsteps: [{{wait: {{seconds: 1}}}}]",
            "params": f"params: {{p: {last}}}\nsteps: [{{wait: {{seconds: '${{p}}'}}, on: {{failed: '${{p}}'}}}}]",
            "args": f"steps: [{{fly: {{to: {last}}}}}]"}[where]
    return "mission: bomb\n" + "\n".join(lines) + "\n" + body + "\n"


@st.composite
def deep(draw: st.DrawFn) -> str:
    depth = draw(st.integers(1, 3000))
    kind = draw(st.sampled_from(["seq", "map", "steps", "block", "mixed"]))
    if kind == "seq":
        inner = "[" * depth + "]" * depth
    elif kind == "map":
        inner = "{a: " * depth + "1" + "}" * depth
    elif kind == "steps":
        inner = "[" + "{sequence: {steps: [" * depth + "{wait: {seconds: 1}}" + "]}}" * depth + "]"
        return f"mission: deep\nsteps: {inner}\n"
    elif kind == "block":
        depth = min(depth, 400)
        inner = "\n" + "".join("  " * (i + 1) + "- \n" for i in range(depth)) + "  " * (depth + 1) + "- 1"
    else:
        inner = "[{a: " * depth + "1" + "}]" * depth
    return f"mission: deep\nparams: {{p: {inner}}}\nsteps: [{{wait: {{seconds: 1}}}}]\n"


@st.composite
def big(draw: st.DrawFn) -> str:
    n = draw(st.integers(1, 300_000))
    kind = draw(st.sampled_from(["scalar", "items", "keys", "steps", "interpolate"]))
    if kind == "scalar":
        return f"mission: big\ndescription: {'x' * n}\nsteps: [{{wait: {{seconds: 1}}}}]\n"
    if kind == "items":
        items = ", ".join(["1"] * min(n, 100_000))
        return f"mission: big\nparams: {{p: [{items}]}}\nsteps: [{{wait: {{seconds: 1}}}}]\n"
    if kind == "keys":
        return "mission: big\nrobot: {" + ", ".join(f"k{i}: 1" for i in range(min(n, 60_000))) + "}\nsteps: []\n"
    if kind == "steps":
        return "mission: big\nsteps:\n" + "  - wait: {seconds: 1}\n" * min(n, 60_000)
    s = "y" * min(n, 70_000)
    return (f"mission: big\nparams: {{s: {s}}}\ndescription: '" + "${s}" * draw(st.integers(1, 2000))
            + "'\nsteps: [{wait: {seconds: 1}}]\n")


@fuzz_settings(60)
@given(text=st.one_of(alias_bomb(), deep(), big()))
def test_hostile_yaml_is_refused_within_bounds(text, tmp):
    check_file(text, tmp, measure_memory=True)


@fuzz_settings(250)
@given(data=st.one_of(
    st.binary(max_size=600),
    st.builds(lambda base, i, junk: base[:i] + junk + base[i:], st.sampled_from([t.encode() for t in TEXTS]),
              st.integers(0, 400), st.sampled_from([b"\x00", b"\xff", b"\xc3", b"\xef\xbb\xbf", b"\xfe\xff",
                                                    b"\xed\xa0\x80", b"\x1b[31m", b"\r", b"\x85", b"\xe2\x80\xa8"]))))
def test_raw_bytes(data, tmp):
    check_file(data, tmp)


@fuzz_settings(150)
@given(value=st.text(max_size=40) | HOSTILE_CHARS | st.sampled_from(["[1", "{a: 1}", "[[1]]", "1e999", "'5'",
                                                                      "${h}", "!!binary aGk=", "&a [*a]"]))
def test_set_values(value, tmp):
    text = "mission: x\nparams: {h: 1.0}\nsteps:\n  - transform: {to: air, height: '${h}'}\n"
    check_file(text, tmp, f"h={value}")
