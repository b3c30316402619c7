"""The ``mission`` command (README "Other commands", docs/missions.md). Every problem is a message and
an exit code, no traceback.

Exit codes: 0 success; 1 the mission failed or was aborted, or a stop signal came as it ended (or the
world could not be run); 2 invalid input (mission file, log, arguments); 128 + the signal's number
for a stop signal before the run: 130 Ctrl-C, 143 SIGTERM, 129 SIGHUP.

Only the standard library is imported at module level, and :func:`main` takes over the stop signals
(Ctrl-C, SIGTERM, SIGHUP; one the process ignores stays ignored) first: until the runner starts
(which then owns them: abort, fallback, log and report), one ends the command quietly with one line
and 128 + its number, whether it comes while importing, parsing, checking or building the world.
"""

from __future__ import annotations

import argparse
import json
import os
import signal
import sys
import time
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

from aerohumanoid.mission.argtypes import parse_args, path_text, seed

if TYPE_CHECKING:
    from aerohumanoid.mission.compiler import CompiledMission
    from aerohumanoid.mission.outputs import StandardOutput

class _Interrupted(BaseException):
    """A stop signal before the run started (a BaseException: no ``except Exception`` swallows it)."""


_SIGINT_SEEN = 0
"""The stop signal that came before the run (0: none). An extension module being imported may turn
the _Interrupted it raised into an ImportError (numpy does), which then still means "interrupted",
not "internal error"."""


def _interrupted(signum: int, frame: object) -> None:
    global _SIGINT_SEEN
    _SIGINT_SEEN = _SIGINT_SEEN or signum
    raise _Interrupted


def _stopped_before(signum: int) -> int:
    """Say that a stop signal ended the command before the run started; its exit code, 128 + its number."""
    from aerohumanoid.mission.takeover import before_run

    try:
        print(before_run(signum), file=sys.stderr)
    except (OSError, ValueError):  # a terminal gone with its hangup: the exit code still says it
        pass
    return 128 + signum


def _check_interrupted() -> None:
    """Raise a Ctrl-C the interpreter lost: a signal handler runs between any two bytecodes, also inside
    a weakref callback or ``__del__`` (the import system's module locks have one), where the _Interrupted
    it raises is lost (and, but for :func:`main`'s unraisablehook, printed with a traceback); the flag
    keeps it. Nothing starts after it."""
    if _SIGINT_SEEN:
        raise _Interrupted


_STOP_TAKEN: dict[int, Any] = {}
"""The stop signals :func:`main` took (takeover.take) → their handlers before."""


def _runner_takes_ctrl_c() -> None:
    """From here on a stop signal is the command's KeyboardInterrupt (the sweep stops cleanly on it)."""
    from aerohumanoid.mission.signals import raise_as_interrupt

    _check_interrupted()
    try:
        for sig in _STOP_TAKEN:  # those main took (an ignored one stays ignored)
            signal.signal(sig, raise_as_interrupt)  # Ctrl-C's KeyboardInterrupt, or SIGTERM's
    except ValueError:  # not the main thread: signals are not ours to set
        pass


def _err(message: str) -> None:
    from aerohumanoid.mission.errors import one_line

    print(f"mission: error: {one_line(message)}", file=sys.stderr)


def _load(file: str, overrides: dict[str, str] | None = None) -> CompiledMission | None:
    """The compiled mission, or None after printing its errors."""
    from aerohumanoid.mission.compiler import compile_mission
    from aerohumanoid.mission.errors import MissionInvalid
    from aerohumanoid.mission.language import load_mission

    try:
        return compile_mission(load_mission(file, overrides))
    except MissionInvalid as e:
        for error in e.errors:
            print(error, file=sys.stderr)
        return None


def _parse_sets(pairs: Sequence[str]) -> dict[str, str] | None:
    out: dict[str, str] = {}
    for pair in pairs:
        key, sep, value = pair.partition("=")
        if not sep or not key.strip():
            _err(f"--set takes KEY=VALUE (got {pair!r})")
            return None
        if key.strip() in out and out[key.strip()] != value:
            _err(f"--set {key.strip()} is given twice ({out[key.strip()]!r} and {value!r}): which one?")
            return None
        out[key.strip()] = value
    return out


# ---- commands ------------------------------------------------------------------------------


def cmd_validate(args: argparse.Namespace) -> int:
    from aerohumanoid.mission.steps import unimplemented  # not the runner's module: validate runs nothing

    bad = 0
    for file in args.files:
        if file.endswith(".test.yaml"):  # a scenario file (docs/testing.md)
            bad += not __import__("aerohumanoid.mission.test_cli", fromlist=["x"]).validate_scenarios(file)
            continue
        compiled = _load(file)
        if compiled is None:
            bad += 1
            continue
        m = compiled.mission
        n = sum(1 for top in m.steps for _ in top.walk())
        print(f"{file}: ok ({_count(n, 'step')}, mission '{m.name}')")
        for e in unimplemented(compiled.mission):
            print(f"{e.file}:{e.line}:{e.col}: note: {e.message}; 'run' will refuse it")
    return 2 if bad else 0


def _count(n: int, noun: str) -> str:
    return f"{n} {noun}" + ("" if n == 1 else "s")


def _outputs_ok(inputs: dict[str, str | Path], outputs: dict[str, str | Path]) -> bool:
    """Probe every output (see mission.outputs); False after printing why one cannot be written."""
    from aerohumanoid.mission.outputs import check_outputs

    problem = check_outputs(inputs, outputs)
    if problem:
        _err(problem)
        return False
    return True



def cmd_run(args: argparse.Namespace) -> int:
    """``mission run``: check, probe the outputs, lock the log, build the world (or connect to the
    robot), run, report. One sequence in order, each step a few lines, so it reads best in one place."""
    from aerohumanoid.mission import replay
    from aerohumanoid.mission.console import RunConsole
    from aerohumanoid.mission.runner import Runner, unimplemented
    from aerohumanoid.mission.signals import hold, release

    if args.replay is not None and (code := replay.apply(args)) is not None:
        return code
    if args.file is None:
        _err("run needs a mission FILE (or --replay REPORT)")
        return 2
    if args.gui and sys.platform.startswith("linux") and not os.environ.get("DISPLAY"):  # PyBullet exits at once
        _err("--gui needs a display, and DISPLAY is not set (run without --gui: headless)")
        return 2
    args.seed = 0 if args.seed is None else args.seed
    overrides = _parse_sets(args.set or [])
    if overrides is None:
        return 2
    compiled = _load(args.file, overrides)
    if compiled is None:
        return 2
    mission = compiled.mission
    refused = unimplemented(mission)
    if refused:
        for e in refused:
            print(e, file=sys.stderr)
        return 2
    stamp = time.strftime("%Y%m%d-%H%M%S")
    outputs = _run_outputs(args, mission.name, stamp)
    if outputs is None:
        return 2
    log_path, report_path = Path(outputs["--log"]), Path(outputs["--report"])
    from aerohumanoid.mission.logwriter import LogWriter
    from aerohumanoid.mission.record_options import build_observers

    try:  # the log is locked from here on: another live run cannot take it
        log_writer = LogWriter(log_path)
    except OSError as e:
        _err(f"cannot write {log_path}: {e.strerror or e}")
        return 2
    observers: list[Any] = []
    backend: Any = None
    try:  # until the runner has started, an interrupted or refused run leaves no outputs behind
        observers, problem = build_observers(args, log_path)  # the MCAP record, --live
        if problem:
            _err(problem)
            _abandon(log_writer, observers)
            return 2
        console = RunConsole(highlight=False, soft_wrap=True, emoji=False)
        backend = _world(mission, args, console)
        if backend is None or isinstance(backend, int):  # an int: the robot refused (exit code)
            _abandon(log_writer, observers)
            return 1 if backend is None else backend
        _check_interrupted()  # a Ctrl-C the interpreter lost: the run does not start
        hold()  # a stop signal waits until the runner is inside its own handling of it (it releases it there)
    except BaseException:
        release(quietly=True)  # one held already is this exception's, or its own after it
        _abandon(log_writer, observers)
        if backend is not None and not isinstance(backend, int):
            _close_quietly(backend)  # the robot's links are open by now: close them
        raise
    log_writer.begin()  # the run starts: its log replaces an earlier one from here on
    runner: Any = None
    try:
        run_args = replay.RunArgs(args.file, args.seed, args.set or [], getattr(args, "robot", None))
        runner = Runner(compiled, backend, log=log_writer, report_path=report_path, console=console,
                        realtime=args.realtime, observers=[run_args, *observers, *_operator(mission.name)])
        try:
            result, late = runner.run(), False  # releases the held Ctrl-C inside its own handling of it
        finally:
            release()  # raises a Ctrl-C that came as the run ended
    except KeyboardInterrupt:  # one that came once the report was being written: it was, all of it
        if runner is None or runner.result is None:
            raise
        result, late = runner.result, True
    finally:
        _close_quietly(backend)  # the world is closed all the same
    r = result.report
    style = "green" if result.outcome == "succeeded" else "red"
    rtf = r["real_time_factor"]
    console.print(f"[bold {style}]{result.outcome}[/bold {style}] after {r['robot_time']:.2f} s robot time, "
                  f"{r['wall_time']:.2f} s wall" + (f" (×{rtf:.1f})" if rtf else ""))
    if r.get("error"):
        console.print(f"[red]{r['error']}[/red]")
    console.print(f"log: {log_path}\nreport: {report_path}" + (f"\nrecord: {r['record']}" if r.get("record") else ""))
    if late:
        _err("interrupted as the run ended, after its log and report were written")
    return 0 if result.outcome == "succeeded" and not result.output_error and not late else 1


def _run_outputs(args: argparse.Namespace, name: str, stamp: str) -> dict[str, str] | None:
    """The run's log, report and record paths, each probed before the world is built and the robot
    moves (not after the mission); None after saying what is wrong."""
    report = f"runs/{name}-{stamp}.json" if args.report is None else args.report
    log = f"runs/{name}-{stamp}.csv" if args.log is None else args.log
    outputs = {"--log": log, "--report": report}
    record = getattr(args, "record", None)
    if record is not None and getattr(args, "no_record", False):
        _err("--record and --no-record: give one")
        return None
    if log and not getattr(args, "no_record", False):  # the MCAP record (docs/recording.md)
        if record is not None or Path(log).name:  # '/' or '.' has no name to give a record: --log says why
            outputs["--record"] = record if record is not None else str(Path(log).with_suffix(".mcap"))
    inputs: dict[str, str | Path] = {"the mission file": args.file}
    if getattr(args, "robot", None):
        inputs["the robot file"] = args.robot
    if getattr(args, "replay", None):
        inputs["the replayed report"] = args.replay
    return outputs if _outputs_ok(inputs, outputs) else None


def _world(mission: Any, args: argparse.Namespace, console: Any) -> Any:
    """The PyBullet world with the robot standing in it, or the robot of ``--robot`` (docs/robot.md;
    world and world_params are ignored there); None or an exit code after saying why not."""
    if getattr(args, "robot", None):
        from aerohumanoid.mission.robot_cli import robot_backend

        return robot_backend(args.robot, mission)
    try:
        from aerohumanoid.worlds import create
    except ImportError as e:
        _err(f"the PyBullet worlds are not available ({e})")
        return None
    console.print(f"[bold]{mission.name}[/bold]: {_count(len(mission.steps), 'step')} in world '{mission.world}'"
                  f" (seed {args.seed})")
    from aerohumanoid.mission.api import mission_camera

    try:
        return create(mission.world, mission.world_params, mission.robot, args.seed, args.gui,
                      camera=mission_camera(mission))
    except Exception as e:
        _err(f"cannot create world '{mission.world}': {type(e).__name__}: {e}")
        return None


def _close_quietly(backend: Any) -> None:
    try:
        backend.close()
    except Exception as e:
        _err(f"closing the world: {type(e).__name__}: {e}")


def _abandon(log: Any, observers: list[Any]) -> None:
    """A run that never started: remove the log if this run made the file, and stop the observers. An
    earlier run's log, record and report at the paths are left as they were: the log is emptied and
    a record opened only once the run starts."""
    log.discard()
    for obs in observers:
        end = getattr(obs, "close", None) or getattr(obs, "stop", None)  # a record, a live server
        try:
            if end is not None:
                end()
        except Exception:
            pass


def _operator(name: str) -> list[Any]:
    """The run's control socket (``mission ctl``) and keys (space, q), where they can be had."""
    from aerohumanoid.mission.control import ControlError, ControlServer, KeyControl

    try:
        return [ControlServer(name), KeyControl()]
    except (ControlError, OSError) as e:
        _err(f"no operator control for this run: {e}")
        return [KeyControl()]


def cmd_graph(args: argparse.Namespace) -> int:
    from aerohumanoid.mission.graph import GraphError, write_graph

    compiled = _load(args.file)
    if compiled is None:
        return 2
    if args.output is not None and not _outputs_ok({"the mission file": args.file}, {"-o": args.output}):
        return 2
    try:
        text = write_graph(compiled, args.output)
    except GraphError as e:
        _err(str(e))
        return 2
    if text is not None:
        sys.stdout.write(text)
    else:
        print(f"wrote {args.output}", file=sys.stderr)
    return 0


def cmd_behaviors(args: argparse.Namespace) -> int:
    from aerohumanoid.mission.behaviors_text import behaviors_text

    sys.stdout.write(behaviors_text())
    return 0


def cmd_schema(args: argparse.Namespace) -> int:
    from aerohumanoid.mission.schema import mission_schema

    print(json.dumps(mission_schema(), indent=2))
    return 0


def cmd_plot(args: argparse.Namespace) -> int:
    from aerohumanoid.mission.plot import LogError, default_output, plot_log

    if not _outputs_ok({"the log": args.log}, {"-o": default_output(args.log, args.output)}):
        return 2
    try:
        out = plot_log(args.log, args.output)
    except LogError as e:
        _err(str(e))
        return 2
    print(f"wrote {out}")
    return 0


# ---- the parser ----------------------------------------------------------------------------

EXTERNAL: tuple[tuple[str, str, str], ...] = (
    ("design", "aerohumanoid.mission.design_cli", "flight-unit orientation and clutch-angle analysis (paper II-D/E)"),
    ("detect", "aerohumanoid.perception.detect_cli", "detect ArUco markers in a stereo pair of image files"),
    ("ctl", "aerohumanoid.mission.ctl_cli", "status, pause, resume or abort a running mission (local socket)"),
    ("calibrate", "aerohumanoid.mission.calibrate_cli",
     "calibrate the head stereo camera from images of a ChArUco board or chessboard"),
    ("urdf", "aerohumanoid.mission.urdf_cli", "the robot model as URDF (for 3D viewers)"),
    ("sitl", "aerohumanoid.mission.robot_cli", "run a PyBullet world in real time as a robot on the robot's wire"),
    ("stop", "aerohumanoid.mission.robot_cli", "emergency stop: the robot of FILE lands now and disarms"),
    ("sweep", "aerohumanoid.mission.sweep_cli", "Monte-Carlo sweep: many runs with varied values, locally or on Ray"),
    ("test", "aerohumanoid.mission.test_cli", "run missions' fault scenarios (FILE.test.yaml) in PyBullet"),
)
"""(command, the module whose ``register(subparsers)`` defines it, its line in ``mission --help``): the
commands other modules own. Only the command being run has its module imported; the others are listed
by name and help (tests/test_cli.py checks these lines are the modules' own)."""


def _listed(sub: argparse._SubParsersAction, name: str, help: str) -> None:
    """``name`` in ``mission --help`` and its choices, without its definition (not the command run)."""
    p = sub.add_parser(name, help=help, add_help=False)
    p.add_argument("rest", nargs=argparse.REMAINDER)
    p.set_defaults(func=None, listed_only=True)


def _register_external(sub: argparse._SubParsersAction, module: str, name: str) -> None:
    """Subcommands other modules own; one that cannot be imported stays listed and says why."""
    import importlib

    try:
        importlib.import_module(module).register(sub)
    except ImportError as e:
        if _SIGINT_SEEN:  # an interrupt the import turned into an ImportError: still "interrupted"
            raise
        reason = str(e)
        p = sub.add_parser(name, help=f"(unavailable: {reason})")
        p.add_argument("rest", nargs=argparse.REMAINDER)
        p.set_defaults(func=lambda args: (_err(f"'{name}' is unavailable: {reason}"), 2)[1])


def command_of(argv: Sequence[str]) -> str | None:
    """The command ``argv`` names (its first word that is not an option; ``mission`` itself has only
    ``-h``), or None."""
    return next((a for a in argv if not a.startswith("-")), None)


_BUILT: dict[tuple[str | None, tuple[tuple[str, str, str], ...]], argparse.ArgumentParser] = {}
"""The parsers of ``build_parser(command, only=True)`` that import no other command's module, by
(command, EXTERNAL): built once per process (about 3 ms each; the fuzzers call ``main`` a thousand
times). Parsing does not change a parser (and no caller may); a parser that imported a command's
module is built anew each time, since whether that import works is the call's to find out."""


def build_parser(command: str | None = None, *, only: bool = False) -> argparse.ArgumentParser:
    """The ``mission`` parser. With ``only``, just ``command`` is defined in full and every other command
    is listed by name and help, so that no other command's module is imported (``mission --help``,
    ``mission run``: docs/architecture.md, "Start-up"); without, every command is defined."""
    own = command is None or command in ("validate", "run", "graph", "behaviors", "schema", "plot")
    if only and own and (command, EXTERNAL) in _BUILT:
        return _BUILT[command, EXTERNAL]

    def full(name: str) -> bool:
        return not only or name == command

    parser = argparse.ArgumentParser(prog="mission", description="Missions for a flying humanoid: "
                                     "check, run (PyBullet), draw and plot them.")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    p = sub.add_parser("validate", help="check mission files without running them")
    p.add_argument("files", nargs="+", metavar="FILE")
    p.set_defaults(func=cmd_validate)

    run_help = "run a mission in PyBullet (headless unless --gui)"
    if full("run"):
        p = sub.add_parser("run", help=run_help)
        p.add_argument("file", metavar="FILE", nargs="?", help="the mission file (none with --replay)")
        p.add_argument("--replay", metavar="REPORT", help="run a run of this report again: its mission file, seed "
                       "and --set (docs/missions.md)")
        p.add_argument("--gui", action="store_true", help="open the PyBullet window")
        p.add_argument("--seed", type=seed, default=None, help="seed of sensor noise etc. (default 0)")
        p.add_argument("--set", action="append", metavar="KEY=VALUE", help="override a mission parameter")
        p.add_argument("--report", metavar="PATH", help="report JSON (default runs/<mission>-<time>.json)")
        p.add_argument("--log", metavar="PATH", help="log CSV (default runs/<mission>-<time>.csv)")
        p.add_argument("--realtime", action="store_true", help="pace robot time to the wall clock")
        from aerohumanoid.mission.record_options import add_run_arguments

        add_run_arguments(p)
        p.add_argument("--robot", metavar="FILE", help="run on the robot of this connection file (docs/robot.md)")
        p.set_defaults(func=cmd_run)
    else:
        _listed(sub, "run", run_help)

    p = sub.add_parser("graph", help="diagram of the compiled state machine")
    p.add_argument("file", metavar="FILE")
    p.add_argument("-o", "--output", metavar="PATH", help=".mmd (default, to stdout), .dot, .svg or .png")
    p.set_defaults(func=cmd_graph)

    p = sub.add_parser("behaviors", help="each behaviour with its arguments, units, defaults, needs and metrics")
    p.set_defaults(func=cmd_behaviors)

    p = sub.add_parser("schema", help="JSON Schema of the mission language, for editors")
    p.set_defaults(func=cmd_schema)

    p = sub.add_parser("plot", help="paper-style plots of a run's log")
    p.add_argument("log", metavar="LOG")
    p.add_argument("-o", "--output", type=path_text, metavar="PNG", help="image to write (default: beside the log)")
    p.set_defaults(func=cmd_plot)

    wanted = {module for name, module, _ in EXTERNAL if full(name)}
    done: set[str] = set()
    for name, module, help in EXTERNAL:
        if module not in wanted:
            _listed(sub, name, help)
        elif module not in done:  # a module may define several commands (sitl and stop)
            _register_external(sub, module, name)
            done.add(module)
    if only and own:  # every other command only listed: nothing imported that could fail
        _BUILT[command, EXTERNAL] = parser
    return parser


def main(argv: Sequence[str] | None = None, then_default: bool = False) -> int:
    """Entry point of the ``mission`` console script; returns the exit code. ``then_default``: the stop
    signals get their default actions at the end, not the handlers they had (the console script's)."""
    from aerohumanoid.mission.takeover import give_back, open_closed_stdio, take  # the standard library only

    global _SIGINT_SEEN, _STOP_TAKEN
    _SIGINT_SEEN = 0
    _STOP_TAKEN = previous = take(_interrupted)
    open_closed_stdio()
    hook = sys.unraisablehook
    try:
        from aerohumanoid.mission.signals import dropping  # the standard library only

        sys.unraisablehook = dropping(_Interrupted, hook)
        code = _main(argv)
        if any(signal.getsignal(sig) is _interrupted for sig in previous):
            _check_interrupted()  # the command ran to its end past a stop signal the interpreter lost
        return code
    except BaseException as e:
        if isinstance(e, KeyboardInterrupt):  # a command's own (the runner, the sweep, or after either)
            from aerohumanoid.mission.signals import what_stopped

            _err(what_stopped(e).removesuffix(" (Ctrl-C)"))
            return 1
        if not isinstance(e, _Interrupted) and not (_SIGINT_SEEN and isinstance(e, Exception)):
            raise
        return _stopped_before(_SIGINT_SEEN or signal.SIGINT)
    finally:
        sys.unraisablehook = hook
        give_back(previous, then_default)


def _main(argv: Sequence[str] | None) -> int:
    from aerohumanoid.mission.outputs import StandardOutput

    with StandardOutput() as out:  # a failed write of it is one line and exit 1; a closed pipe, quiet 0
        try:
            return _command(argv, out)
        except OSError as e:
            if (why := out.failure(e)) is None and not isinstance(e, BrokenPipeError):
                raise
            if why:
                _err(f"cannot write standard output: {why}")
            return 1 if why else 0


def _command(argv: Sequence[str] | None, out: StandardOutput) -> int:
    from aerohumanoid.mission.errors import MissionError

    argv = sys.argv[1:] if argv is None else list(argv)
    parser = build_parser(command_of(argv), only=True)
    try:
        if bad := next((a for a in argv if a.startswith("--") and a.partition("=")[2] == "--"), None):
            parser.error(f"argument {bad[:-3]}: expected one argument")  # argparse passes it on as []
        args = parse_args(parser, argv)
        if getattr(args, "listed_only", False):  # argv named it otherwise than command_of saw: define all
            parser = build_parser()
            args = parse_args(parser, argv)
    except SystemExit as e:  # argparse printed its message (--help: on standard output, whose errors it drops)
        sys.stdout.flush()
        if out.error is not None:
            raise out.error from None
        return e.code if isinstance(e.code, int) else 2
    if getattr(args, "func", None) is None:
        parser.print_help(sys.stderr)
        return 2
    if getattr(args, "takes_ctrl_c", False):  # a command that stops cleanly on Ctrl-C itself (sweep)
        _runner_takes_ctrl_c()
    try:
        code = int(args.func(args) or 0)
        sys.stdout.flush()  # what is still buffered fails here, not in the interpreter's flush at exit
        return code
    except MissionError as e:
        print(e, file=sys.stderr)
        return 2
    except Exception as e:  # a bug: say so in one line; MISSION_DEBUG=1 shows the traceback
        if isinstance(e, BrokenPipeError) or e is out.error or os.environ.get("MISSION_DEBUG") or _SIGINT_SEEN:
            raise  # standard output's (_main says it), or an interrupt an import turned into an error
        _err(f"internal error: {type(e).__name__}: {e} (set MISSION_DEBUG=1 for the traceback)")
        return 2


if __name__ == "__main__":
    sys.exit(main())
