"""``mission schema`` in a real editor's server: yaml-language-server (the VS Code YAML extension's),
spoken to over stdio LSP. Skipped when the server is not installed
(``npm install -g yaml-language-server``)."""

from __future__ import annotations

import json
import os
import select
import shutil
import subprocess
from pathlib import Path
from typing import Any

import pytest

from aerohumanoid.mission.schema import mission_schema

SERVER = shutil.which("yaml-language-server")
pytestmark = pytest.mark.skipif(SERVER is None or shutil.which("node") is None,
                                reason="yaml-language-server (npm) or node is not installed")
MISSIONS = sorted(p for p in (Path(__file__).parent.parent / "missions").glob("*.yaml")
                  if not p.name.endswith(".test.yaml"))  # not the scenario files (docs/testing.md)


def _send(p: subprocess.Popen, msg: dict[str, Any]) -> None:
    body = json.dumps(msg).encode()
    assert p.stdin is not None
    p.stdin.write(b"Content-Length: %d\r\n\r\n" % len(body) + body)
    p.stdin.flush()


def _receive(p: subprocess.Popen, timeout: float) -> dict[str, Any] | None:
    assert p.stdout is not None
    if not select.select([p.stdout], [], [], timeout)[0]:
        return None
    header = b""
    while not header.endswith(b"\r\n\r\n"):
        c = p.stdout.read(1)
        if not c:
            return None
        header += c
    length = next(int(h.split(b":")[1]) for h in header.split(b"\r\n") if h.lower().startswith(b"content-length"))
    return json.loads(p.stdout.read(length))


def diagnostics(schema_file: Path, docs: dict[str, str]) -> dict[str, list[dict[str, Any]]]:
    """name → the diagnostics yaml-language-server publishes for the document ``docs[name]``."""
    settings = {"validate": True, "schemas": {schema_file.as_uri(): ["*.yaml"]}, "schemaStore": {"enable": False}}
    uris = {f"file:///missions/{name}": name for name in docs}
    p = subprocess.Popen([str(SERVER), "--stdio"], stdin=subprocess.PIPE, stdout=subprocess.PIPE,
                         stderr=subprocess.DEVNULL)
    out: dict[str, list[dict[str, Any]]] = {}
    try:
        _send(p, {"jsonrpc": "2.0", "id": 1, "method": "initialize",
                  "params": {"processId": os.getpid(), "rootUri": None,
                             "capabilities": {"workspace": {"configuration": True}}}})
        quiet, version = 0, 1
        while len(out) < len(docs):
            m = _receive(p, 5)
            if m is None:  # the server can drop a document opened while it applies its settings: resend it
                quiet += 1
                assert quiet <= 8, f"no diagnostics for {set(docs) - set(out)}"
                version += 1
                for uri, name in uris.items():
                    if name not in out:
                        _send(p, {"jsonrpc": "2.0", "method": "textDocument/didChange", "params": {
                            "textDocument": {"uri": uri, "version": version},
                            "contentChanges": [{"text": docs[name]}]}})
                continue
            if m.get("id") == 1 and "result" in m:
                _send(p, {"jsonrpc": "2.0", "method": "initialized", "params": {}})
                _send(p, {"jsonrpc": "2.0", "method": "workspace/didChangeConfiguration",
                          "params": {"settings": {"yaml": settings}}})
                for uri, name in uris.items():
                    _send(p, {"jsonrpc": "2.0", "method": "textDocument/didOpen", "params": {"textDocument": {
                        "uri": uri, "languageId": "yaml", "version": 1, "text": docs[name]}}})
            elif m.get("method") == "workspace/configuration":
                _send(p, {"jsonrpc": "2.0", "id": m["id"], "result": [settings] * len(m["params"]["items"])})
            elif "id" in m and "method" in m:
                _send(p, {"jsonrpc": "2.0", "id": m["id"], "result": None})
            elif m.get("method") == "textDocument/publishDiagnostics" and m["params"]["uri"] in uris:
                out[uris[m["params"]["uri"]]] = m["params"]["diagnostics"]
    finally:
        p.kill()
        p.wait()
    return out


@pytest.fixture(scope="module")
def schema_file(tmp_path_factory) -> Path:
    f = tmp_path_factory.mktemp("schema") / "mission.schema.json"
    f.write_text(json.dumps(mission_schema()))
    return f


BAD = """mission: x
steps:
  - flyy: {to: [0, 0, 1]}
  - wait: {seconds: 1}
    timout: 3
  - {name: lonely}
  - wait: {seconds: "5"}
"""


def test_shipped_missions_have_no_diagnostics_and_mistakes_speak_like_validate(schema_file):
    docs = {p.name: p.read_text() for p in MISSIONS} | {"bad.yaml": BAD}
    found = diagnostics(schema_file, docs)
    for p in MISSIONS:
        assert found[p.name] == [], (p.name, found[p.name])
    by_line: dict[int, list[str]] = {}
    for d in found["bad.yaml"]:
        by_line.setdefault(d["range"]["start"]["line"] + 1, []).append(d["message"])
    # the first message on the mistyped behaviour's line is about the key, and lists the behaviours
    from aerohumanoid.behaviors.registry import BEHAVIORS

    keys = ", ".join([*BEHAVIORS, "sequence"])
    assert by_line[3][0].startswith(f"unknown behaviour or step key: the behaviours are {keys};"), by_line
    assert not any("Missing property" in m for m in by_line[3]), by_line[3]
    assert by_line[5][0].startswith("unknown behaviour or step key"), by_line[5]
    assert by_line[6] == [f"a step needs a behaviour key (one of: {keys})"]
    assert by_line[7] and "number" in by_line[7][0]
    assert set(by_line) == {3, 5, 6, 7}
