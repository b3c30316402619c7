"""Start-up of `mission run`: wall time from starting the process to the first control tick, per
shipped mission, with a cold and a warm design cache, against a baseline revision in the same run
(target <= 0.5 s; docs/architecture.md, "Start-up").

Each measurement starts `python -m aerohumanoid.mission.entry run FILE` (what the `mission` script
runs) and times, from just before the process is started, two lines it prints: `NAME: N steps in world
...` (the mission is checked, the world is about to be built) and the runner's first state line
`[    0.00 s] ...`, which it prints after every behaviour's setup and the first step's start (a
`pick` plans its grip there), just before the first tick. Before de83523 it printed that line
before the first step's start, so a baseline older than that times place_on_wall and transport
without their grip plan (~80-100 ms). The process is then killed: only the start-up is measured.
Outputs, control sockets and caches live in a temporary folder; the design cache is
`AEROHUMANOID_CACHE_DIR` (cold: an empty folder each time; warm: the folder a previous run of that
mission filled; both for the baseline too, where a baseline from before the cache shows the same
figure twice).

The baseline is a git revision (default: the commit before the start-up work) unpacked into a
temporary folder and put first on PYTHONPATH, so both trees run on the same interpreter, packages
and load. Python's bytecode is cached for both (PYTHONPYCACHEPREFIX in the temporary folder, after
one warm-up run each), as for an installed package; `--no-bytecode` measures without it
(PYTHONDONTWRITEBYTECODE=1: every module compiled from source each time).

    python bench/bench_startup.py                      # every shipped mission, 3 runs each
    python bench/bench_startup.py --missions hover --repeat 5 --baseline none
"""

from __future__ import annotations

import argparse
import os
import re
import signal
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
BASELINE = "46ec057"
"""The last commit before the start-up work (clutch design sweep at every run, every subcommand's
module imported to build the parser)."""
PACKAGES = ("mission", "behaviors", "control", "perception", "worlds", "robot")
"""aerohumanoid.<name> is the folder <name> of the tree (pyproject.toml's package-dir)."""
FIRST_TICK = re.compile(r"^\[\s*\d+\.\d+ s\]")
CHECKED = re.compile(r"^\w+: \d+ steps? in world ")
LIMIT = 120.0
"""s, a start-up that takes longer than this is reported as failed."""


def shim(tree: Path, where: Path) -> Path:
    """A folder to put first on PYTHONPATH so that ``aerohumanoid.*`` is imported from ``tree``."""
    pkg = where / "aerohumanoid"
    pkg.mkdir(parents=True)
    for name in PACKAGES:
        (pkg / name).symlink_to(tree / name, target_is_directory=True)
    return where


def unpack(rev: str, where: Path) -> Path:
    """The source tree of git revision ``rev`` in ``where``."""
    where.mkdir(parents=True)
    archive = subprocess.run(["git", "-C", str(ROOT), "archive", rev], check=True, capture_output=True).stdout
    subprocess.run(["tar", "-x", "-C", str(where)], input=archive, check=True)
    return where


def start_up(mission: Path, env: dict[str, str], tmp: Path) -> tuple[float, float, float]:
    """(s to the checked mission, s to the first tick, CPU s to the first tick) of one `mission run`,
    wall times from just before the process starts; it is killed at its first tick (the CPU time runs
    to the kill, a few ms later, and counts the interpreter's start-up, like the wall time)."""
    cmd = [sys.executable, "-m", "aerohumanoid.mission.entry", "run", str(mission),
           "--log", str(tmp / "run.csv"), "--report", str(tmp / "run.json")]
    checked = first = float("nan")
    lines: list[str] = []
    t0 = time.perf_counter()
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, env=env, text=True, cwd=tmp)
    try:
        assert proc.stdout is not None
        for line in proc.stdout:
            t = time.perf_counter() - t0
            lines.append(line)
            if CHECKED.match(line):
                checked = t
            if FIRST_TICK.match(line):
                first = t
                break
            if t > LIMIT:
                break
    finally:
        if proc.poll() is None:
            proc.send_signal(signal.SIGKILL)
        _, _, usage = os.wait4(proc.pid, 0)  # reaped here, for its resource usage
        proc.returncode = -signal.SIGKILL
        if proc.stdout is not None:
            proc.stdout.close()
    if first != first:  # NaN: it never ticked
        raise RuntimeError(f"{mission.name}: no first tick; it printed:\n" + "".join(lines[-20:]))
    return checked, first, usage.ru_utime + usage.ru_stime


def import_time(env: dict[str, str], tmp: Path) -> tuple[float, float]:
    """(s of wall time, s of import time summed over modules) of `mission --help` under -X importtime."""
    cmd = [sys.executable, "-X", "importtime", "-m", "aerohumanoid.mission.entry", "--help"]
    t0 = time.perf_counter()
    r = subprocess.run(cmd, capture_output=True, text=True, env=env, cwd=tmp, check=True)
    wall = time.perf_counter() - t0
    total = sum(int(m[1]) for m in re.finditer(r"^import time:\s+(\d+) \|", r.stderr, re.M))
    return wall, total / 1e6


def env_for(tmp: Path, tree_path: Path | None, bytecode: bool) -> dict[str, str]:
    env = dict(os.environ, PYTHONUNBUFFERED="1", XDG_RUNTIME_DIR=str(tmp / "runtime"), COLUMNS="100")
    if tree_path is not None:
        env["PYTHONPATH"] = os.pathsep.join([str(tree_path), *filter(None, [env.get("PYTHONPATH")])])
    if bytecode:
        env.pop("PYTHONDONTWRITEBYTECODE", None)
        env["PYTHONPYCACHEPREFIX"] = str(tmp / "pycache")
    else:
        env["PYTHONDONTWRITEBYTECODE"] = "1"
    return env


def fmt(xs: list[float]) -> str:
    return f"{statistics.median(xs):6.3f} (min {min(xs):.3f})"


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--missions", nargs="*", help="mission names (default: every shipped mission)")
    ap.add_argument("--repeat", type=int, default=3, help="runs per mission and case (default 3)")
    ap.add_argument("--baseline", default=BASELINE, help=f"git revision to compare with (default {BASELINE}; "
                    "'none': no baseline)")
    ap.add_argument("--no-bytecode", action="store_true", help="no cached bytecode (PYTHONDONTWRITEBYTECODE=1)")
    args = ap.parse_args()
    shipped = sorted(p for p in (ROOT / "missions").glob("*.yaml") if not p.name.endswith(".test.yaml"))
    missions = [p for p in shipped if not args.missions or p.stem in args.missions]
    bytecode = not args.no_bytecode
    with tempfile.TemporaryDirectory(prefix="bench-startup-", ignore_cleanup_errors=True) as d:
        tmp = Path(d)
        (tmp / "runtime").mkdir(mode=0o700)
        trees: dict[str, Path | None] = {"this tree": None}
        if args.baseline != "none":
            trees[f"baseline {args.baseline}"] = shim(unpack(args.baseline, tmp / "base-src"), tmp / "base-shim")
        envs = {name: env_for(tmp, path, bytecode) for name, path in trees.items()}
        for env in envs.values():  # warm-up: bytecode compiled, caches of the OS warm
            start_up(missions[0], {**env, "AEROHUMANOID_CACHE_DIR": str(tmp / "warm-up")}, tmp)
        floor = []
        for _ in range(args.repeat):
            t0 = time.perf_counter()
            subprocess.run([sys.executable, "-c", "pass"], check=True, env=envs["this tree"])
            floor.append(time.perf_counter() - t0)
        print(f"start-up of `mission run FILE` to the first tick, s: median (min) of {args.repeat}; "
              f"bytecode {'cached' if bytecode else 'not cached'}; `python -c pass` takes {fmt(floor)}")
        print(f"{'mission':<14} {'case':<24} {'checked (wall)':>18} {'first tick (wall)':>18} {'(CPU)':>18}")
        for mission in missions:
            results: dict[str, list[list[float]]] = {}
            for i in range(args.repeat):  # interleaved, so that both trees see the same load
                for name, env in envs.items():
                    tag = name.split()[0]
                    warm = tmp / f"cache-{mission.stem}-{tag}"
                    cases = [("cold cache", tmp / f"cold-{mission.stem}-{tag}-{i}"), ("warm cache", warm)]
                    if i == 0:  # fills the warm cache (a baseline from before the cache: no effect)
                        start_up(mission, {**env, "AEROHUMANOID_CACHE_DIR": str(warm)}, tmp)
                    for case, cache in cases:
                        figures = start_up(mission, {**env, "AEROHUMANOID_CACHE_DIR": str(cache)}, tmp)
                        got = results.setdefault(f"{name}, {case}", [[], [], []])
                        for column, x in zip(got, figures, strict=True):
                            column.append(x)
            for case, columns in results.items():
                print(f"{mission.stem:<14} {case:<24} " + " ".join(f"{fmt(c):>18}" for c in columns))
        print("\n`python -X importtime -m aerohumanoid.mission.entry --help`: wall s, imports s (sum)")
        for name, env in envs.items():
            runs = [import_time(env, tmp) for _ in range(args.repeat)]
            print(f"  {name:<22} {fmt([w for w, _ in runs])}  {fmt([i for _, i in runs])}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
