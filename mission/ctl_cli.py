"""``mission ctl {status,pause,resume,abort} [RUN]``: control a running mission from another shell."""

from __future__ import annotations

import argparse
import json
import sys

from aerohumanoid.mission.control import COMMANDS, ControlError, find, send


def cmd_ctl(args: argparse.Namespace) -> int:
    try:
        path = find(args.run)
        reply = send(path, args.action)
    except ControlError as e:
        print(f"mission ctl: error: {e}", file=sys.stderr)
        return 2
    except OSError as e:  # the sockets' folder ($XDG_RUNTIME_DIR/aerohumanoid) cannot be made or read
        print(f"mission ctl: error: no running mission found: cannot read the control-socket folder "
              f"{e.filename or '$XDG_RUNTIME_DIR/aerohumanoid'}: {e.strerror or e}", file=sys.stderr)
        return 2
    if args.json:
        print(json.dumps(reply))
    elif reply.get("ok"):
        paused = " (paused)" if reply.get("paused") else ""
        done = "" if args.action == "status" else f"{args.action}: sent; "
        print(f"{done}{reply.get('mission')} (pid {reply.get('pid')}) at t = {reply.get('t')} s in "
              f"{reply.get('state')}{paused}")
    else:
        print(f"mission ctl: error: {reply.get('error')}", file=sys.stderr)
    return 0 if reply.get("ok") else 1


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("ctl", help="status, pause, resume or abort a running mission (local socket)",
                       description="Control a mission that 'mission run' is running, over its local "
                                   "Unix socket (only the user who started the run can open it).")
    p.add_argument("action", choices=COMMANDS)
    p.add_argument("run", nargs="?", help="mission name, pid or socket path (default: the only running one)")
    p.add_argument("--json", action="store_true", help="print the run's answer as JSON")
    p.set_defaults(func=cmd_ctl, late_positional="run")  # also `mission ctl status --json RUN`
