"""``mission behaviors``: what each behaviour takes, needs, may end with and reports, as plain text
(README "Other commands"; the JSON schema of the same arguments is mission/schema.py)."""

from __future__ import annotations

from typing import Any


def _type_of(prop: dict[str, Any]) -> str:
    if "anyOf" in prop:
        kinds = [_type_of(p) for p in prop["anyOf"] if p.get("type") != "null"]
        return " or ".join(kinds) + (" or null" if len(kinds) < len(prop["anyOf"]) else "")
    if "enum" in prop:
        return "|".join(str(v) for v in prop["enum"])
    if "const" in prop:
        return str(prop["const"])
    if prop.get("type") == "array" and "prefixItems" in prop:
        return "[" + ", ".join(_type_of(p) for p in prop["prefixItems"]) + "]"
    return {"number": "number", "integer": "integer", "string": "text", "boolean": "bool"}.get(
        str(prop.get("type")), str(prop.get("type", "any")))


def behaviors_text() -> str:
    """Each behaviour with its arguments, units, defaults, needs, phases, the outcomes its step's ``on``
    keys may name and the metrics it can put; then the metrics of every run (plain text)."""
    from aerohumanoid.behaviors.registry import BEHAVIORS
    from aerohumanoid.mission.steps import step_outcomes

    out: list[str] = []
    for key, cls in BEHAVIORS.items():
        flag = "" if cls.implemented else "   [not implemented yet]"
        out.append(f"{key}{flag}")
        if cls.summary:
            out.append(f"    {cls.summary}")
        modes = "any" if cls.needs_modes is None else " or ".join(sorted(m.value for m in cls.needs_modes))
        hands = {None: "either", True: "holding an object", False: "empty"}[cls.needs_holding]
        out.append(f"    needs: mode {modes}; hands {hands}")
        if cls.phases:
            out.append(f"    phases: {' → '.join(cls.phases)}")
        out.append(f"    ends: {' | '.join(sorted(step_outcomes(cls)))}")
        props = cls.Args.model_json_schema().get("properties", {})
        for name, field in cls.Args.model_fields.items():
            prop = props.get(name, {})
            extra = field.json_schema_extra if isinstance(field.json_schema_extra, dict) else {}
            unit = f" [{extra['unit']}]" if "unit" in extra else ""
            default = "required" if field.is_required() else f"default {field.default!r}"
            desc = f" — {field.description}" if field.description else ""
            out.append(f"    {name}: {_type_of(prop)}{unit}, {default}{desc}")
        out += [f"    metric {m.describe()}" for m in cls.metrics]
        out.append("")
    from aerohumanoid.mission.metrics import RECORDER_METRICS, RUN_METRICS

    out += ["every run (the runner's own metrics)", *(f"    metric {m.describe()}" for m in RECORDER_METRICS),
            *(f"    metric {m.describe()}" for m in RUN_METRICS), ""]
    return "\n".join(out)
