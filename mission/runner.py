"""The tick loop: execute a compiled mission's routing table on a backend, in robot time.

The ``transitions`` machine built from the routing table (:mod:`mission.compiler`) holds the
current state, and the runner only fires its triggers: a step's outcome (``outcome@step``), its
``retry``, a phase change, or ``abort``. Every state the machine enters is looked up in the
compiled mission (the steps it is inside, an end of a sequence or of the mission), never parsed
from its name. docs/architecture.md ("The tick") describes the loop: each control tick, the active
behaviour is stepped (``start`` once when its step is entered, ``step`` → Outcome | None,
``finish`` when it ends; ``setup`` once per run, before anything moves and before a backend with a
``begin`` (the robot) arms), then ``backend.step()``, then one log row, which the log, the metrics and
the observers all get or none of them get. Timeouts are in robot time and do not count paused time.

Ctrl-C, SIGTERM and SIGHUP abort the active step and run the fallback; a second one skips the rest
of the fallback. A behaviour that raises, or returns an outcome it does not declare, ends its step
``failed`` with the message. A log that cannot be written stops logging, not the mission. The log and
the report are written whatever happens, and the report says where the robot was left.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable, Iterator, Sequence
from contextlib import contextmanager
from pathlib import Path
from typing import Any

from rich.console import Console
from rich.markup import escape

from aerohumanoid.behaviors.base import Behavior, Context, Outcome
from aerohumanoid.mission.backend import Backend
from aerohumanoid.mission.compiler import ABORT, FALLBACK, FINALS, RETRY, SEPARATOR, CompiledMission
from aerohumanoid.mission.console import RunConsole, progress_text
from aerohumanoid.mission.errors import MissionInvalid
from aerohumanoid.mission.logwriter import LogWriter
from aerohumanoid.mission.metrics import MetricsRecorder
from aerohumanoid.mission.observers import RunObserver, notify
from aerohumanoid.mission.report import StepRecord, describe_left, leave_safe, write_report
from aerohumanoid.mission.run_types import Frame as _Frame
from aerohumanoid.mission.run_types import MachineModel as _Model
from aerohumanoid.mission.run_types import RunResult
from aerohumanoid.mission.signals import Gate, check, defer, held, release, resume, stop_signals, taken
from aerohumanoid.mission.steps import Step, declared_outcomes, unimplemented

__all__ = ["RunResult", "Runner", "StepRecord", "declared_outcomes", "run_mission", "unimplemented"]

_EPS = 1e-6  # s, slack on robot-time comparisons (the clock is a sum of dt)


class _SetupFailed(Exception):
    """A behaviour's ``setup`` raised: the run does not start."""


def _failure(e: Exception, where: str) -> str:
    """The message of a behaviour's exception ``e`` raised in ``where`` (a step key, or its hook)."""
    return f"{type(e).__name__} in {where}: {e}"


class Runner:
    """Runs one compiled mission on ``backend`` (see the module docstring)."""

    def __init__(self, compiled: CompiledMission, backend: Backend, *,
                 log_path: str | Path | None = None, report_path: str | Path | None = None,
                 console: Console | None = None, realtime: bool = False,
                 observers: Sequence[RunObserver] = (), log: LogWriter | None = None) -> None:
        errors = unimplemented(compiled.mission)
        if errors:
            raise MissionInvalid(errors)
        self.compiled = compiled
        self.mission = compiled.mission
        self.backend = backend
        self.console = console or RunConsole(stderr=False, highlight=False, soft_wrap=True, emoji=False)
        self.realtime = realtime
        self.observers = list(observers)
        self.log = log
        """An open log (the CLI opens it before the world is built), else opened from ``log_path``."""
        self.log_path = log.path if log is not None else (Path(log_path) if log_path else None)
        self.report_path = Path(report_path) if report_path else None
        self.metrics = MetricsRecorder()
        dt = backend.params.control.dt
        self.ctx = Context(robot=backend, dt=dt, metrics=self.metrics, wall_clock=getattr(backend, "wall_clock", False),
                           world_objects=getattr(backend, "world_objects", {}) or {})
        self.model = _Model()
        self.behaviors: dict[str, Behavior] = {}
        """One behaviour per step, built and set up once per run."""
        self.frames: list[_Frame] = []
        self.records: list[StepRecord] = []
        self.messages: list[dict[str, Any]] = []
        self.pauses: list[dict[str, float | None]] = []
        self.paused = False
        self.commands: list[str] = []
        """Operator commands (pause, resume, abort) queued from other threads, taken each tick."""
        self._lock = threading.Lock()
        self.done = False
        self.outcome = "failed"
        self.reason: str | None = None
        """Why the fallback runs: 'failed' or 'aborted'."""
        self.result: RunResult | None = None
        """How the run ended, once its report is written (a stop signal then raised after it leaves it here)."""
        self._gate = Gate()
        """Shut, a stop signal waits for the next tick's check() (mission/signals.py): see run()."""
        self.error: str | None = None
        self._n_messages = 0
        self._next_attempt: tuple[Step, int] | None = None
        self._origin: list[Step] = []
        """The steps the last ending came from, outermost first: where a failure arose."""

    # ---- the loop ----------------------------------------------------------------------------

    def run(self) -> RunResult:
        """Run to a final state; writes the log and the report (if paths were given) in any case."""
        self.wall0 = time.monotonic()
        self.t0 = float(self.backend.time)
        self._last_progress = self.wall0
        status = self.console.status("starting") if self.console.is_terminal else None
        try:
            with stop_signals(gated=True) as gate:
                self._gate = gate
                try:
                    gate.shut = False
                    release()  # a Ctrl-C the CLI held back since it built the runner lands here
                    check()  # a stop signal that came while the handlers were put in
                    if self.log is None and self.log_path is not None:
                        self.log = LogWriter(self.log_path)
                        self.log.begin()  # the run starts: its log replaces an earlier one now
                    if status:
                        status.start()
                    self._begin()
                    gate.shut = True  # outside a try, a stop signal waits for check() (mission/signals.py)
                except KeyboardInterrupt as e:
                    gate.shut = True
                    self._interrupt(taken(e))
                except Exception as e:
                    gate.shut = True
                    self._fatal(f"cannot start: {e}" if isinstance(e, _SetupFailed) else
                                f"cannot start: {type(e).__name__}: {e}")
                while not self.done:
                    try:
                        gate.shut = False
                        check()  # a stop signal kept, or one Python lost
                        self._tick()
                        self._progress(status)
                        gate.shut = True
                    except KeyboardInterrupt as e:
                        gate.shut = True
                        self._interrupt(taken(e))
                    except Exception as e:  # a bug of the runner or compiler: still leave a log and report
                        gate.shut = True
                        self._fatal(f"internal error: {type(e).__name__}: {e}")
                with held():  # a stop signal now waits until the log and the report are written
                    self._close_outputs(status)
                    return self._finish()
        finally:
            self._close_outputs(status)  # only if something escaped the loop

    def _close_outputs(self, status: Any) -> None:
        if status:
            status.stop()  # its last frame goes through the console, which a dead terminal only silences
        if self.log is not None:
            self.log.close()  # idempotent

    def _begin(self) -> None:
        for path, step in self.compiled.steps.items():
            if step.behavior is not None:
                b = step.behavior(step.args)
                try:
                    b.setup(self.ctx)
                except Exception as e:  # before anything moves: the run does not start
                    raise _SetupFailed(f"{type(e).__name__} in the setup of {path}: {e}") from e
                finally:
                    self._flush_messages()
                self.behaviors[path] = b
        if (begin := getattr(self.backend, "begin", None)) is not None:  # the robot arms only now
            self.ctx.say(begin())  # or raises: the run cannot start (docs/robot.md, "Failsafes")
            self.t0 = float(self.backend.time)  # its clock starts at arming
        self.machine = self.compiled.machine(self.model)
        self._notify("on_start", self)
        self._entered()

    def _tick(self) -> None:
        self._take_commands()
        if not self.paused and not self.done:
            self._tick_steps()
        try:
            self.backend.step()
            s = self.backend.state()
            self.ctx.trail.add(s.mode, s.position)
        except Exception as e:  # the simulation or the link broke: nothing more can be commanded
            self._fatal(f"backend error: {type(e).__name__}: {e}")
        row: dict[str, Any] = {"t": self.backend.time, "state": self.model.state}
        try:
            row.update(self.backend.telemetry())
        except Exception as e:
            self._fatal(f"backend telemetry error: {type(e).__name__}: {e}")
        row["t"], row["state"] = self.backend.time, self.model.state
        defer()  # the row reaches the log, the metrics and every observer, or none of them
        try:
            if self.log is not None:
                self.log.write(row)
            self.metrics.add_row(row)
            if self.observers:
                self._notify("on_tick", row["t"], row)
        finally:
            resume()
        if self.realtime:
            ahead = (self.backend.time - self.t0) - (time.monotonic() - self.wall0)
            if ahead > 0:
                time.sleep(ahead)

    def _tick_steps(self) -> None:
        t = self.backend.time
        for i, f in enumerate(self.frames):
            if f.step.timeout is not None and t - f.start >= f.step.timeout - _EPS:
                self._stop(i, Outcome.TIMEOUT, f"timed out after {f.step.timeout:g} s")
                return
        leaf = self.frames[-1]
        if leaf.pending is not None:
            outcome, message = leaf.pending
            leaf.pending = None
            self._end_leaf(outcome, message)
            return
        outcome, message = self._step_behavior(leaf)
        if outcome is not None:
            self._end_leaf(outcome, message)

    # ---- behaviours --------------------------------------------------------------------------

    def _step_behavior(self, leaf: _Frame) -> tuple[Outcome | None, str]:
        b = leaf.behavior
        assert b is not None
        try:  # what _guard(leaf) does, without a context manager's per-tick cost
            outcome = b.step(self.ctx)
        except Exception as e:
            return Outcome.FAILED, _failure(e, leaf.step.key)
        finally:  # KeyboardInterrupt passes, after the notes
            self._flush_messages()
        if outcome is None:
            self._sync_phase(leaf)
            return None, ""
        return self._checked(leaf, outcome)

    def _checked(self, leaf: _Frame, outcome: Any) -> tuple[Outcome, str]:
        """``outcome`` if the behaviour declares it, else ``failed`` saying why."""
        assert leaf.behavior is not None
        allowed = declared_outcomes(type(leaf.behavior))
        if not isinstance(outcome, Outcome) or outcome.value not in allowed:
            shown = outcome.value if isinstance(outcome, Outcome) else repr(outcome)
            names = ", ".join(sorted(allowed))
            return Outcome.FAILED, (f"behaviour '{leaf.step.key}' returned outcome '{shown}', "
                                    f"which it does not declare ({names})")
        return outcome, leaf.behavior.message

    @contextmanager
    def _guard(self, frame: _Frame, what: str = "", flush: bool = True) -> Iterator[list[str]]:
        """Catch a behaviour's exception as a message (KeyboardInterrupt passes), then flush its notes."""
        failed: list[str] = []
        try:
            yield failed
        except Exception as e:
            failed.append(_failure(e, what or frame.step.key))
        finally:
            if flush:
                self._flush_messages()

    def _sync_phase(self, leaf: _Frame) -> None:
        """Mirror ``behavior.phase`` into the machine's nested phase state."""
        b = leaf.behavior
        phases = leaf.step.behavior.phases if leaf.step.behavior else ()
        if b is None or not phases or b.phase is None:
            return
        if b.phase != self.compiled.phases.get(self.model.state):
            if b.phase not in phases:
                leaf.pending = (Outcome.FAILED, f"behaviour '{leaf.step.key}' set unknown phase {b.phase!r} "
                                                f"(phases: {', '.join(phases)})")
                return
            self._fire(self.compiled.phase_trigger(leaf.step, b.phase))

    def _end_leaf(self, outcome: Outcome, message: str = "") -> None:
        self._origin = [f.step for f in self.frames]
        leaf = self.frames.pop()
        if leaf.behavior is not None:
            with self._guard(leaf, "on_exit") as failed:
                leaf.behavior.finish(self.ctx, outcome)
            if failed:
                if outcome is Outcome.SUCCEEDED:
                    outcome = Outcome.FAILED
                message = (message + "; " if message else "") + failed[0]
        self.metrics.segment = None
        self.metrics.behavior = None
        self._record(leaf, outcome, message)
        self._route(leaf, outcome)

    def _record(self, frame: _Frame, outcome: Outcome | str, message: str = "") -> None:
        out = outcome.value if isinstance(outcome, Outcome) else outcome
        self.records.append(StepRecord(frame.step.path_str, frame.step.key, frame.start, self.backend.time,
                                       out, message, frame.attempt))
        if out != "succeeded":
            style = "yellow" if out == "timeout" else "red"
            text = f"{frame.step.path_str} {out}" + (f": {message}" if message else "")
            self._say(escape(text), style)

    # ---- moving the machine --------------------------------------------------------------------

    def _fire(self, trigger: str) -> None:
        self.model.trigger(trigger)  # type: ignore[attr-defined]
        self._said_state()

    def _enter(self, trigger: str) -> None:
        self.model.trigger(trigger)  # type: ignore[attr-defined]
        self._entered()  # which says the state

    def _said_state(self) -> None:
        state = self.model.state
        self._say(escape(state), "bold cyan" if state in FINALS else "cyan")
        self._notify("on_state", self.backend.time, state)

    def _route(self, frame: _Frame, outcome: Outcome | str) -> None:
        """``frame``'s step ended with ``outcome`` (already popped and recorded): take its route."""
        step = frame.step
        out = outcome.value if isinstance(outcome, Outcome) else outcome
        if step.path_str in self.compiled.fallbacks:
            out = self.reason or "failed"  # a fallback ends the mission as it was entered
        elif out in ("failed", "timeout") and frame.attempt <= step.retry:
            self._next_attempt = (step, frame.attempt + 1)
            self._say(f"retry {frame.attempt}/{step.retry} of {escape(step.path_str)}", "yellow")
            self._enter(f"{RETRY}@{step.path_str}")
            return
        route = self.compiled.table.route(step.path_str, out)
        assert route is not None, (step.path_str, out)  # the compiler routes every outcome of every step
        if route.target in ("fail", "abort") and len(step.path) == 1:  # not in a sequence: ends the mission
            self.reason = "aborted" if route.target == "abort" else "failed"
            route = self._own_fallback(FALLBACK) or route
        self._enter(route.trigger)

    def _own_fallback(self, kind: str) -> Any:
        """The route to the fallback of the innermost step the failure arose in that has its own."""
        for s in reversed(self._origin):
            r = self.compiled.table.route(s.path_str, kind)
            if r is not None:
                return r
        return None

    def _entered(self) -> None:
        """The machine entered a state: end what it ends, or open frames and start its behaviour."""
        state = self.model.state
        end = self.compiled.table.ends.get(state)
        if end is not None:
            self._said_state()
            if end.of is None:
                self._end(end.outcome)
                return
            seq = self.frames.pop()  # the sequence ended: route its own outcome one level up
            assert seq.step.path_str == end.of, (seq.step.path_str, end.of)
            self._record(seq, end.outcome)
            self._route(seq, end.outcome)
            return
        chain = self.compiled.chains[state]
        t = self.backend.time
        for depth, s in enumerate(chain):
            if depth < len(self.frames) and self.frames[depth].step is s:
                continue
            del self.frames[depth:]
            attempt = 1
            if self._next_attempt is not None and self._next_attempt[0] is s:
                attempt = self._next_attempt[1]
            self.frames.append(_Frame(s, t, attempt))
        self._next_attempt = None
        leaf = self.frames[-1]
        if leaf.step.behavior is None:  # an empty sequence cannot occur (the language refuses it)
            raise RuntimeError(f"no behaviour at state {state}")
        self.metrics.behavior = leaf.step.key
        self.metrics.segment = None
        leaf.behavior = self.behaviors[leaf.step.path_str]
        try:  # the state is said once the behaviour has started: not a first phase its start moved on from
            with self._guard(leaf, flush=False) as failed:
                outcome = leaf.behavior.start(self.ctx)
            if failed:
                leaf.pending = (Outcome.FAILED, failed[0])
            elif outcome is not None:
                leaf.pending = self._checked(leaf, outcome)
            else:
                self._sync_phase(leaf)  # says the phase it moved to
        finally:
            if self.model.state == state:
                self._said_state()
            self._flush_messages()  # what the start said, after the state line

    def _stop(self, index: int, outcome: Outcome, message: str) -> None:
        """End ``frames[index]`` with ``outcome`` and every step inside it with ``aborted``."""
        stopped = self.frames[index]
        self._origin = [f.step for f in self.frames[:index + 1]]
        while len(self.frames) > index + 1:
            inner = self.frames.pop()
            self._exit_quietly(inner)
            self._record(inner, Outcome.ABORTED, f"stopped: {stopped.step.path_str} {message}")
        if stopped.step.behavior is not None:
            self._end_leaf(outcome, message)
            return
        self.frames.pop()
        self._record(stopped, outcome, message)
        self.metrics.segment = None
        self._route(stopped, outcome)

    def _exit_quietly(self, frame: _Frame) -> None:
        if frame.behavior is None:
            return
        with self._guard(frame, "on_exit") as failed:
            frame.behavior.finish(self.ctx, Outcome.ABORTED)
        if failed:
            self._say(escape(f"{frame.step.path_str}: {failed[0]}"), "red")

    def _interrupt(self, why: str = "interrupted (Ctrl-C)") -> None:
        """Ctrl-C: abort the active step and run the fallback (again: skip the rest of it)."""
        if self.done:
            return
        if self.paused:
            self._resume_now()
        in_fallback = bool(self.frames) and self.frames[0].step.path_str in self.compiled.fallbacks
        gate, was = self._gate, self._gate.shut
        try:  # a second stop signal acts at once here, even if the abort's own work blocks
            gate.shut = False
            check()  # one kept while the gate was shut
            top = self.frames[0].step if self.frames else None
            self._origin = [f.step for f in self.frames]
            while self.frames:
                f = self.frames.pop()
                self._exit_quietly(f)
                self._record(f, Outcome.ABORTED, why)
            self.metrics.segment = None
            if top is None:
                self._end("aborted")
                return
            if in_fallback:
                self._say("interrupted again: skipping the rest of the fallback", "bold red")
            route = self._own_fallback(ABORT)
            if not in_fallback and route.dest != "aborted":
                self._say("interrupted: running the fallback (Ctrl-C again to skip it)", "bold red")
            self.reason = "aborted"
            self._enter(route.trigger)
        except KeyboardInterrupt as e:
            gate.shut = was
            taken(e)
            self._end("aborted")
        except Exception as e:
            gate.shut = was
            self.error = f"internal error while aborting: {type(e).__name__}: {e}"
            self._end("aborted")
        finally:
            gate.shut = was

    def _fatal(self, message: str) -> None:
        self.error = message
        gate, was = self._gate, self._gate.shut
        try:  # as in _interrupt: a stop signal acts at once, and skips the rest of the exits
            gate.shut = False
            while self.frames:
                f = self.frames.pop()
                self._exit_quietly(f)
                self._record(f, Outcome.FAILED, message)
        except KeyboardInterrupt as e:
            gate.shut = True  # a further one waits: the steps not exited are still recorded
            why = taken(e)
            while self.frames:
                self._record(self.frames.pop(), Outcome.ABORTED, why)
        finally:
            gate.shut = was
        self._end("failed")

    def _end(self, outcome: str) -> None:
        self.done = True
        self.outcome = outcome

    # ---- operator control ----------------------------------------------------------------------

    def command(self, what: str) -> None:
        """Queue an operator command ('pause', 'resume', 'abort'), from any thread."""
        with self._lock:
            self.commands.append(what)

    def _take_commands(self) -> None:
        with self._lock:
            commands, self.commands = self.commands, []
        for what in commands:
            if what == "pause" and not self.paused and self.frames:
                self._pause()
            elif what == "resume" and self.paused:
                self._resume_now()
            elif what == "abort":
                self._interrupt("aborted by the operator")

    def _pause(self) -> None:
        self.paused = True
        self.pauses.append({"start": round(self.backend.time, 6), "end": None})
        leaf = self.frames[-1]
        if leaf.behavior is not None:
            with self._guard(leaf, "pause") as failed:
                leaf.behavior.pause(self.ctx)
            if failed:
                self._say(escape(failed[0]), "red")
        self._say("paused", "bold yellow")
        self._notify("on_pause", self.backend.time)

    def _resume_now(self) -> None:
        pause = self.pauses[-1]
        pause["end"] = round(self.backend.time, 6)
        held = self.backend.time - float(pause["start"] or 0.0)
        for f in self.frames:  # a step's timeout does not count paused time
            f.start += held
        self.paused = False
        leaf = self.frames[-1] if self.frames else None
        if leaf is not None and leaf.behavior is not None:
            with self._guard(leaf, "resume") as failed:
                leaf.behavior.resume(self.ctx)
            if failed:
                leaf.pending = (Outcome.FAILED, failed[0])
        self._say(f"resumed after {held:.2f} s", "bold yellow")
        self._notify("on_resume", self.backend.time)

    # ---- output --------------------------------------------------------------------------------

    def _notify(self, method: str, *args: Any) -> None:
        for why in notify(self.observers, method, *args):
            self._say(escape(why), "red")

    def _say(self, text: str, style: str = "") -> None:
        stamp = f"[{self.backend.time:8.2f} s]"
        self.console.print(f"[dim]{escape(stamp)}[/dim] " + (f"[{style}]{text}[/{style}]" if style else text))

    def _flush_messages(self) -> None:
        if len(self.ctx.messages) == self._n_messages:  # nothing new (most ticks)
            return
        for msg in self.ctx.messages[self._n_messages:]:
            self.messages.append({"t": round(self.backend.time, 6), "message": msg})
            self._say(escape(msg), "italic")
            self._notify("on_message", self.backend.time, msg)
        self._n_messages = len(self.ctx.messages)

    def _progress(self, status: Any) -> None:
        now = time.monotonic()
        if status and now - self._last_progress > 0.2:
            self._last_progress = now
            status.update(self._progress_text())
        elif not status and now - self._last_progress > 30.0:
            self._last_progress = now
            self._say(escape(self._progress_text()), "dim")

    def _progress_text(self) -> str:
        return progress_text(self.model.state, self.backend.time, self.t0, self.wall0, self.paused)

    def _finish(self) -> RunResult:
        left = leave_safe(self.backend, self.outcome)
        self._say(escape(describe_left(left)), "bold" if left.get("on_feet") else "bold red")
        robot = float(self.backend.time - self.t0)
        wall = time.monotonic() - self.wall0
        records = sorted(self.records, key=lambda r: (r.start, r.name.count(SEPARATOR)))
        report: dict[str, Any] = {
            "mission": self.mission.name,
            "outcome": self.outcome,
            "robot_time": round(robot, 6),
            "wall_time": round(wall, 6),
            "real_time_factor": round(robot / wall, 3) if wall > 0 else None,
            "steps": [r.as_dict() for r in records],
            "metrics": self.metrics.summary(),
            "file": self.mission.file,
            "world": self.mission.world,
            "params": self.mission.params,
            "messages": self.messages,
            "pauses": self.pauses,
            "robot_left": left,
        }
        sections: Callable[[], dict[str, Any]] | None = getattr(self.backend, "report_sections", None)
        if sections is not None:
            try:
                report.update(sections())
            except Exception as e:
                report["backend_report_error"] = f"{type(e).__name__}: {e}"
        if self.error:
            report["error"] = self.error
        output_error = self.log.error if self.log is not None else None
        if self.log_path:
            report["log"] = str(self.log_path)
        if output_error:
            report["log_error"] = output_error
            self._say(escape(output_error), "bold red")
        self._notify("on_end", report)
        if self.report_path:
            problem = write_report(self.report_path, report)
            if problem:
                output_error = problem if not output_error else f"{output_error}; {problem}"
                self._say(escape(problem), "bold red")
        self.result = RunResult(self.outcome, report, self.log_path, self.report_path, records, output_error)
        return self.result


def run_mission(compiled: CompiledMission, backend: Backend, **kwargs: Any) -> RunResult:
    """Shorthand for ``Runner(compiled, backend, **kwargs).run()``."""
    return Runner(compiled, backend, **kwargs).run()
