"""Diagrams of a compiled mission: Mermaid ``stateDiagram-v2`` and Graphviz ``dot`` text.

States are drawn from the machine's nested states (sequences and phases as composite states /
clusters), edges from the routing table (:mod:`mission.compiler`), the same one the runner
executes, labelled by outcome. For legibility, phase changes are drawn along the phase order only,
and the ``abort`` (Ctrl-C) edges from every step to the fallback are drawn as one note.
"""

from __future__ import annotations

import shutil
import subprocess
from collections import defaultdict
from pathlib import Path
from typing import Any

from aerohumanoid.mission.compiler import ABORT, FINALS, SEPARATOR, CompiledMission
from aerohumanoid.mission.steps import join


class GraphError(Exception):
    """The diagram could not be made (unknown format, Graphviz missing or failing)."""


def _nid(path: str) -> str:
    return path.replace(SEPARATOR, "__")


def _all_edges(compiled: CompiledMission) -> dict[tuple[str, str], list[str]]:
    """(source path, dest path) → outcomes, from the routing table, plus each phase to the next."""
    out: dict[tuple[str, str], list[str]] = defaultdict(list)
    for r in compiled.table:
        if r.outcome != ABORT:  # drawn as a note
            out[(r.source, r.dest)].append(r.outcome)
    for step in compiled.steps.values():
        phases = step.behavior.phases if step.behavior else ()
        for a, b in zip(phases, phases[1:], strict=False):
            out[(join(step.path_str, a), join(step.path_str, b))].append(f"phase_{b}")
    return out


def to_mermaid(compiled: CompiledMission) -> str:
    """Mermaid ``stateDiagram-v2`` text of the compiled machine."""
    lines = ["---", f"title: {compiled.mission.name}", "---", "stateDiagram-v2"]

    def states(items: list[dict[str, Any]], prefix: str, indent: str) -> None:
        for s in items:
            path = join(prefix, s["name"])
            lines.append(f'{indent}state "{s["name"]}" as {_nid(path)}')
            if s.get("final"):
                lines.append(f"{indent}class {_nid(path)} final_{s['name']}")
            if "children" in s:
                lines.append(f"{indent}state {_nid(path)} {{")
                lines.append(f"{indent}    [*] --> {_nid(join(path, s['initial']))}")
                states(s["children"], path, indent + "    ")
                lines.append(f"{indent}}}")

    lines.append(f"    [*] --> {_nid(compiled.config['initial'])}")
    states(compiled.config["states"], "", "    ")
    for (src, dst), triggers in _all_edges(compiled).items():
        lines.append(f"    {_nid(src)} --> {_nid(dst)} : {' | '.join(triggers)}")
    target = "fallback" if compiled.fallback else "aborted"
    lines.append(f"    note right of {target}\n        abort (Ctrl-C) from any step\n    end note")
    for final in ("succeeded", "failed", "aborted"):
        lines.append(f"    {final} --> [*]")
    lines += ["    classDef final_succeeded fill:#cfc", "    classDef final_failed fill:#fcc",
              "    classDef final_aborted fill:#fdb"]
    return "\n".join(lines) + "\n"


def to_dot(compiled: CompiledMission) -> str:
    """Graphviz ``dot`` text of the compiled machine (nested states as clusters)."""
    lines = [f'digraph "{compiled.mission.name}" {{', "    compound=true;", "    rankdir=TB;",
             '    node [shape=box, style="rounded,filled", fillcolor="#eef3ff", fontname="Helvetica"];',
             '    edge [fontname="Helvetica", fontsize=10];']
    by_path: dict[str, dict[str, Any]] = {}

    def states(items: list[dict[str, Any]], prefix: str, indent: str) -> None:
        for s in items:
            path = join(prefix, s["name"])
            by_path[path] = s
            if "children" in s:
                lines.append(f'{indent}subgraph "cluster_{_nid(path)}" {{')
                lines.append(f'{indent}    label="{s["name"]}"; style=rounded;')
                states(s["children"], path, indent + "    ")
                lines.append(f"{indent}}}")
            else:
                color = {"succeeded": "#ccffcc", "failed": "#ffcccc", "aborted": "#ffddbb"}.get(s["name"])
                shape = ', shape=doublecircle' if s.get("final") and not prefix else (
                    ", shape=ellipse" if s.get("final") else "")
                fill = f', fillcolor="{color}"' if color and s.get("final") else ""
                lines.append(f'{indent}"{_nid(path)}" [label="{s["name"]}"{shape}{fill}];')

    def anchor(path: str) -> str:
        s = by_path[path]
        while "children" in s:
            path = join(path, s["children"][0]["name"])
            s = by_path[path]
        return path

    lines.append('    start [shape=point, label=""];')
    states(compiled.config["states"], "", "    ")
    lines.append(f'    start -> "{_nid(anchor(compiled.config["initial"]))}";')
    for (src, dst), triggers in _all_edges(compiled).items():
        attrs = [f'label="{" | ".join(triggers)}"']
        a = src
        if "children" in by_path[src]:
            finals = [t for t in triggers if t in FINALS]
            if finals and join(src, finals[0]) in by_path:
                a = join(src, finals[0])
            else:
                a = anchor(src)
                attrs.append(f'ltail="cluster_{_nid(src)}"')
        b = dst
        if "children" in by_path[dst]:
            b = anchor(dst)
            if not b.startswith(src + SEPARATOR) and src != dst:
                attrs.append(f'lhead="cluster_{_nid(dst)}"')
        lines.append(f'    "{_nid(a)}" -> "{_nid(b)}" [{", ".join(attrs)}];')
    target = "fallback" if compiled.fallback else "aborted"
    lines.append(f'    abort_note [shape=note, label="abort (Ctrl-C) from any step → {target}"];')
    lines.append("}")
    return "\n".join(lines) + "\n"


def write_graph(compiled: CompiledMission, path: str | Path | None) -> str | None:
    """Write the diagram to ``path`` by its suffix (.mmd, .dot, .svg, .png); None: return Mermaid text."""
    if path is None:
        return to_mermaid(compiled)
    p = Path(path)
    suffix = p.suffix.lower()
    if suffix in (".mmd", ".mermaid"):
        text = to_mermaid(compiled)
    elif suffix in (".dot", ".gv"):
        text = to_dot(compiled)
    elif suffix in (".svg", ".png", ".pdf"):
        dot = shutil.which("dot")
        if dot is None:
            raise GraphError(f"writing {suffix} needs Graphviz's 'dot' on PATH (not found); "
                             "write .dot or .mmd instead, or install Graphviz")
        # dot's output, to the path when it has succeeded: a failing dot truncated an earlier figure
        try:
            proc = subprocess.run([dot, f"-T{suffix[1:]}"], input=to_dot(compiled).encode(), capture_output=True,
                                  timeout=60)
        except (OSError, subprocess.TimeoutExpired) as e:
            raise GraphError(f"running dot failed: {e}") from None
        if proc.returncode != 0:
            raise GraphError(f"dot failed: {proc.stderr.decode(errors='replace').strip()}")
        from aerohumanoid.mission.report import write_whole

        if (e := write_whole(p, proc.stdout)) is not None:
            raise GraphError(f"cannot write {p}: {e.strerror or e}")
        return None
    else:
        raise GraphError(f"unknown diagram format '{suffix or p.name}' (use .mmd, .dot, .svg or .png)")
    try:
        p.write_text(text, encoding="utf-8")
    except OSError as e:
        raise GraphError(f"cannot write {p}: {e.strerror or e}") from None
    return None
