"""``mission schema`` agrees with ``mission validate``.

Every shipped mission and a corpus of mutants of them (wrong types, quoted and YAML 1.1 numbers,
unknown keys, bad names, nulls, infinities, unknown worlds, ...) is checked both ways, with the
``jsonschema`` package on the data the mission loader reads:

- the schema never refuses what ``validate`` accepts;
- what ``validate`` refuses, the schema refuses too, unless every one of ``validate``'s errors is of a
  kind a JSON Schema cannot say (:data:`INEXPRESSIBLE`, as the schema's docstring lists them).
"""

from __future__ import annotations

import copy
import json
import re
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import jsonschema
import pytest
import yaml

from aerohumanoid.mission.compiler import compile_mission
from aerohumanoid.mission.errors import MissionInvalid
from aerohumanoid.mission.language import load_mission
from aerohumanoid.mission.schema import mission_schema
from aerohumanoid.mission.yamlnodes import load_nodes, plain

MISSIONS = sorted(p for p in (Path(__file__).parent.parent / "missions").glob("*.yaml")
                  if not p.name.endswith(".test.yaml"))  # not the scenario files (docs/testing.md)
INEXPRESSIBLE = [
    r"needs mode", r"needs a held object", r"needs empty hands",  # the mode and hands check
    r"duplicate step name", r"unknown target",  # relations between siblings
    r"below 0\.35 m", r"outside the", r"give 'distance'",  # behaviours' cross-field rules
    r"undefined parameter",  # which parameters a file defines
]
_INEXPRESSIBLE = re.compile("|".join(INEXPRESSIBLE))

Data = dict[str, Any]


@pytest.fixture(scope="module")
def validator() -> jsonschema.Draft202012Validator:
    schema = mission_schema()
    jsonschema.Draft202012Validator.check_schema(schema)
    return jsonschema.Draft202012Validator(schema)


def validate_errors(data: Data) -> list[str]:
    """``validate``'s messages for the file that dumps ``data`` (empty: valid)."""
    text = yaml.dump(data, Dumper=getattr(yaml, "CSafeDumper", yaml.SafeDumper), sort_keys=False, allow_unicode=True)
    try:
        compile_mission(load_mission("m.yaml", text=text))
    except MissionInvalid as e:
        return [err.message for err in e.errors]
    return []


def _steps(data: Data) -> Iterator[dict[str, Any]]:
    def walk(steps: Any) -> Iterator[dict[str, Any]]:
        for s in steps if isinstance(steps, list) else []:
            if isinstance(s, dict):
                yield s
                body = s.get("sequence")
                if isinstance(body, dict):
                    yield from walk(body.get("steps"))
    yield from walk(data.get("steps"))


BAD_VALUES: list[Any] = ["5", "1:30", "0b101", "yes", True, None, [], {}, 1e300, -1, 0, 1.5, 1.0, "${nope}",
                         float("inf"), 10**20]


def mutants(data: Data) -> Iterator[tuple[str, Data]]:
    """(what was changed, the changed document): each a copy of ``data``."""
    def variant(what: str, change: Callable[[Data], None]) -> tuple[str, Data]:
        d = copy.deepcopy(data)
        change(d)
        return what, d

    for i, _step in enumerate(_steps(data)):
        def at(d: Data, i: int = i) -> dict[str, Any]:
            return list(_steps(d))[i]

        behaviour = next(k for k in at(copy.deepcopy(data)) if k not in ("name", "timeout", "retry", "on"))
        args = at(copy.deepcopy(data))[behaviour]
        if isinstance(args, dict) and behaviour != "sequence":
            for arg in args:
                for bad in BAD_VALUES:
                    yield variant(f"step {i} {behaviour}.{arg} = {bad!r}",
                                  lambda d, a=arg, b=bad, k=behaviour: at(d)[k].__setitem__(a, b))
                yield variant(f"step {i} no {behaviour}.{arg}", lambda d, a=arg, k=behaviour: at(d)[k].pop(a))
            yield variant(f"step {i} {behaviour}.bogus", lambda d, k=behaviour: at(d)[k].__setitem__("bogus", 1))
        yield variant(f"step {i} {behaviour}: null", lambda d, k=behaviour: at(d).__setitem__(k, None))
        yield variant(f"step {i} typo {behaviour}", lambda d, k=behaviour: at(d).__setitem__(k + "x", at(d).pop(k)))
        yield variant(f"step {i} no behaviour", lambda d, k=behaviour: at(d).pop(k))
        yield variant(f"step {i} two behaviours", lambda d: at(d).__setitem__("wait", {"seconds": 1}))
        yield variant(f"step {i} timout", lambda d: at(d).__setitem__("timout", 3))
        for key, values in [("timeout", [0, -1, "5", True, 1e3, 1.0, 1e30, float("inf"), None]),
                            ("retry", [1.0, 1.5, -1, "1", True, 2, None]),
                            ("name", ["bad-name", "next", "fallback", "${p}", 5, "Good_1", "x" * 80, ""]),
                            ("on", [{"faild": "next"}, {"failed": 5}, {"failed": "bad-name"}, {"failed": "next"},
                                    {"failed": "${p}"}, [], "next"])]:
            for v in values:
                yield variant(f"step {i} {key} = {v!r}", lambda d, k=key, v=v: at(d).__setitem__(k, v))
    for key, values in [("mission", ["Bad", "a" * 64, "a" * 65, 5, "${p}", "ok_2"]),
                        ("world", ["nowhere", 5, "flat", "wall", "barrier", "transport"]),
                        ("world_params", [{"bogus": 1}, [], "x", {}, {"marker": {"id": "7"}}, {"marker": {"id": 7.0}},
                                          {"wall": "yes"}, {"marker": None}, {"height": "0.5"}, {"height": 0.5},
                                          {"box": {"mass": 1e30}}]),
                        ("robot", [{"bogus": 1}, {"payload_mass": "0.1"}, {"payload_mass": 0.05},
                                   {"flight_unit": {"bogus": 1}}, {"payload_mass": True}, []]),
                        ("params", [{"m": {"a": 1}}, {"1x": 1}, {"ok": [1, 2]}, {"n": [[1]]}, []]),
                        ("on_failure", ["bogus", "none", "safe", [], [{"wait": {"seconds": 1}}], 5]),
                        ("description", [5, "ok", None]), ("bogus", [1]), ("steps", [[], {}, None])]:
        for v in values:
            yield variant(f"{key} = {str(v)[:30]!r}", lambda d, k=key, v=v: d.__setitem__(k, v))
    yield variant("no mission", lambda d: d.pop("mission"))
    yield variant("no steps", lambda d: d.pop("steps"))
    yield variant("nested sequence", lambda d: d["steps"].append(
        {"sequence": {"name": "inner", "steps": [{"wait": {"seconds": 1}}]}, "name": "outer"}))
    yield variant("sequence without steps", lambda d: d["steps"].append({"sequence": {"name": "s"}}))
    yield variant("sequence extra key", lambda d: d["steps"].append({"sequence": {"steps": [{"wait": None}],
                                                                               "x": 1}}))


def _corpus() -> dict[str, list[tuple[str, Data]]]:
    """By shipped mission: the mission and its mutants."""
    out = {}
    for path in MISSIONS:
        data = plain(load_nodes(path.read_text(), str(path)))
        out[path.name] = [(path.name, data)] + [(f"{path.name}: {what}", d) for what, d in mutants(data)]
    return out


CORPORA = _corpus()
CORPUS = [case for cases in CORPORA.values() for case in cases]


def test_the_corpus_is_large_and_mixed():
    assert len(CORPUS) > 1500
    valid = sum(1 for _, d in CORPUS[:: 10] if not validate_errors(d))
    assert 0 < valid < len(CORPUS[:: 10])


@pytest.mark.parametrize("path", MISSIONS, ids=lambda p: p.name)
def test_every_shipped_mission_is_valid_both_ways(path, validator):
    data = plain(load_nodes(path.read_text(), str(path)))
    assert validate_errors(data) == []
    assert [e.message for e in validator.iter_errors(data)] == []


@pytest.mark.parametrize("mission", list(CORPORA))  # one test per mission: xdist spreads them
def test_schema_and_validate_agree_on_the_corpus(validator, mission):
    corpus = CORPORA[mission]
    disagree = []
    for what, data in corpus:
        refused = validate_errors(data)
        # the schema's first error, if any (iter_errors is lazy: the others are not needed)
        by_schema = next(validator.iter_errors(json.loads(json.dumps(data, allow_nan=True))), None)
        if not refused and by_schema is not None:
            disagree.append(f"{what}: schema refuses a valid mission: {by_schema.message[:200]}")
        elif refused and by_schema is None and not all(_INEXPRESSIBLE.search(m) for m in refused):
            disagree.append(f"{what}: schema accepts what validate refuses: {refused}")
    assert disagree == [], f"{len(disagree)} of {len(corpus)} disagree:\n" + "\n".join(disagree[:40])
