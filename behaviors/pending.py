"""Behaviours the language knows but this version does not run yet (none at present: the base
class stays for the next one).

Their arguments and mode rules are real (the compiler checks missions that use them); ``run``
refuses them with a clear message before the robot moves.
"""

from __future__ import annotations

from aerohumanoid.behaviors.base import Behavior, Context, Outcome


class _Pending(Behavior):
    implemented = False
    issue = ""

    def tick(self, ctx: Context) -> Outcome | None:
        return self.fail(f"behaviour '{self.name}' is not implemented yet ({self.issue})")
