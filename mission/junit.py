"""JUnit XML of scenario results, in the de-facto schema CI servers read:
``testsuites`` / ``testsuite`` (one per scenario file) / ``testcase`` with ``failure`` or ``error``."""

from __future__ import annotations

import xml.etree.ElementTree as ET
from collections.abc import Sequence
from pathlib import Path
from typing import Any


def junit_xml(results: Sequence[Any]) -> ET.ElementTree:
    """The tree for :class:`~aerohumanoid.mission.scenarios.ScenarioResult`\\ s (grouped by file, in order)."""
    root = ET.Element("testsuites", name="mission test")
    suites: dict[str, ET.Element] = {}
    totals = {"tests": 0, "failures": 0, "errors": 0, "time": 0.0}
    for r in results:
        suite = suites.get(r.file)
        if suite is None:
            suite = suites[r.file] = ET.SubElement(root, "testsuite", name=r.mission, file=r.file)
            suite.attrib.update(tests="0", failures="0", errors="0", time="0")
        case = ET.SubElement(suite, "testcase", classname=f"scenarios.{r.mission}", name=r.scenario.name,
                             file=r.file, line=str(r.scenario.line), time=f"{r.wall_time:.3f}")
        kind = "errors" if r.error is not None else "failures" if r.failures else None
        if r.error is not None:
            ET.SubElement(case, "error", message=r.error, type="error").text = r.error
        elif r.failures:
            ET.SubElement(case, "failure", message=r.failures[0], type="expectation").text = "\n".join(r.failures)
        head = (f"outcome {r.outcome} after {r.robot_time:.2f} s robot time; standing at the end: "
                f"{r.final.get('standing')}" + (f" ({r.final['why_not']})" if r.final.get("why_not") else ""))
        ET.SubElement(case, "system-out").text = head + "\n" + r.output
        for key, add in (("tests", 1), ("failures", kind == "failures"), ("errors", kind == "errors")):
            suite.set(key, str(int(suite.get(key, "0")) + int(add)))
            totals[key] += int(add)
        suite.set("time", f"{float(suite.get('time', '0')) + r.wall_time:.3f}")
        totals["time"] += r.wall_time
    root.attrib.update({k: (f"{v:.3f}" if k == "time" else str(v)) for k, v in totals.items()})
    ET.indent(root)
    return ET.ElementTree(root)


def write_junit(results: Sequence[Any], path: str | Path) -> None:
    """Write :func:`junit_xml` of ``results`` to ``path`` (UTF-8, with the XML declaration), whole or not
    at all (:func:`~aerohumanoid.mission.report.write_whole`: CI never reads half a file); OSError if
    it cannot be written."""
    from aerohumanoid.mission.report import write_whole

    text = "<?xml version='1.0' encoding='utf-8'?>\n" + ET.tostring(junit_xml(results).getroot(), encoding="unicode")
    if (e := write_whole(Path(path), text + "\n")) is not None:
        raise e
