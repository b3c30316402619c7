"""``safe_stop``: the default fallback (``on_failure: safe``) — get the robot back on its feet.

Airborne: land on the feet; on wheels: stop and stand on the feet; on the feet: nothing to do.
It delegates to :class:`~aerohumanoid.behaviors.transform.Transform` (``to: leg``), so landing is
done exactly as a mission's own ``transform: {to: leg}`` step would do it.
"""

from __future__ import annotations

from aerohumanoid.behaviors.base import Args, Behavior, Context, Outcome
from aerohumanoid.behaviors.transform import Transform
from aerohumanoid.control.types import Mode


class SafeStopArgs(Args):
    """No arguments."""


class SafeStop(Behavior):
    name = "safe_stop"
    Args = SafeStopArgs
    summary = "Fallback: if airborne land on the feet, if on wheels stand on the feet, else nothing."
    phases = Transform.phases

    def __init__(self, args: Args) -> None:
        super().__init__(args)
        self._inner: Behavior | None = None

    @classmethod
    def leaves_mode(cls, args: Args, mode: Mode) -> Mode:
        return Mode.LEG

    def on_enter(self, ctx: Context) -> None:
        mode = ctx.state.mode
        if mode in (Mode.AIR, Mode.WHEEL):
            what = "landing on the feet" if mode == Mode.AIR else "stopping and standing on the feet"
            ctx.say(f"safe stop: in {mode.value} mode, {what}")
            self._inner = Transform(Transform.Args(to="leg"))
            self._inner.on_enter(ctx)
            self._follow()

    def tick(self, ctx: Context) -> Outcome | None:
        if self._inner is None:
            return Outcome.SUCCEEDED
        outcome = self._inner.tick(ctx)
        self._follow()
        return outcome

    def on_exit(self, ctx: Context, outcome: Outcome) -> None:
        if self._inner is not None:
            self._inner.on_exit(ctx, outcome)

    def _follow(self) -> None:
        assert self._inner is not None
        self.message = self._inner.message
        if self._inner.phase in self.phases:
            self.phase = self._inner.phase
