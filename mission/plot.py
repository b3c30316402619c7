"""``mission plot``: the paper-style plots of a run's log (position, attitude, thrusts, servo angles,
contact forces vs robot time), written to a PNG with matplotlib's Agg backend."""

from __future__ import annotations

import csv
import math
import os
import stat
from collections.abc import Iterator
from pathlib import Path
from typing import IO

from aerohumanoid.mission.backend import LOG_COLUMNS

NUMERIC = [c for c in LOG_COLUMNS if c not in ("state", "mode")]
MAX_LOG_BYTES = 2 << 30
"""A log larger than this is refused unread (an hour at 100 Hz is about 150 MB)."""
MAX_LINE = 64 * 1024
"""Longest line of a log (characters); a longer one is not a log's."""


class LogError(Exception):
    """The log cannot be read or is not a mission log."""


def read_log(path: str | Path) -> dict[str, list[float]]:
    """Numeric columns of a run log (docs/missions.md, "What a run leaves") → values per row; blank cells
    are NaN."""
    p = Path(path)
    try:
        st = os.stat(p)
        if stat.S_ISDIR(st.st_mode) or not stat.S_ISREG(st.st_mode):
            raise LogError(f"{p}: not a regular file (a log is a CSV file)")
        if st.st_size > MAX_LOG_BYTES:
            raise LogError(f"{p}: larger than {MAX_LOG_BYTES >> 30} GiB, not a mission log")
        f = open(p, newline="", encoding="utf-8")  # noqa: SIM115
    except OSError as e:
        raise LogError(f"{p}: cannot read: {e.strerror or e}") from None
    with f:
        reader = csv.DictReader(_lines(f, p))
        try:
            header = reader.fieldnames
        except (csv.Error, UnicodeDecodeError) as e:
            raise LogError(f"{p}: not a CSV log: {e}") from None
        if not header:
            raise LogError(f"{p}: empty file, not a mission log")
        missing = [c for c in LOG_COLUMNS if c not in header]
        if missing:
            raise LogError(f"{p}: not a mission log: missing columns {', '.join(missing)}")
        data: dict[str, list[float]] = {c: [] for c in NUMERIC}
        try:
            for row in reader:
                for c in NUMERIC:
                    cell = row.get(c) or ""
                    try:
                        data[c].append(float(cell) if cell.strip() else math.nan)
                    except ValueError:
                        raise LogError(f"{p}:{reader.line_num}: column '{c}': not a number: {cell!r}") from None
        except (csv.Error, UnicodeDecodeError) as e:
            raise LogError(f"{p}:{reader.line_num}: bad CSV: {e}") from None
    if not data["t"]:
        raise LogError(f"{p}: the log has no rows")
    return data


def _lines(f: IO[str], p: Path) -> Iterator[str]:
    """The lines of ``f``, none longer than MAX_LINE (a file with no line ends is not read whole)."""
    while True:
        try:
            line = f.readline(MAX_LINE + 1)
        except UnicodeDecodeError as e:
            raise LogError(f"{p}: not UTF-8 text: {e.reason}") from None
        if not line:
            return
        if len(line) > MAX_LINE:
            raise LogError(f"{p}: a line longer than {MAX_LINE // 1024} Ki characters: not a mission log")
        yield line


def default_output(log: str | Path, out: str | Path | None) -> Path:
    """Where ``mission plot`` writes: ``out``, or the log's path with ``.png``."""
    return figure_path(out) if out else Path(log).with_suffix(".png")


def figure_path(out: str | Path) -> Path:
    """The file matplotlib's ``savefig`` writes for ``out``: a name without a suffix gets ``.png`` (its
    default format), so that the name checked against the inputs and said is the one written."""
    p = Path(out)
    return p if p.suffix else p.with_name(p.name + ".png")


def plot_log(path: str | Path, out: str | Path | None = None) -> Path:
    """Plot the log at ``path`` into ``out`` (default: beside it, ``.png``); returns the PNG's path."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    data = read_log(path)
    out_path = default_output(path, out)
    if out_path.is_dir():
        raise LogError(f"cannot write {out_path}: it is a directory")
    t = data["t"]
    fig, axes = plt.subplots(5, 1, figsize=(10, 14), sharex=True)
    colors = ("tab:red", "tab:green", "tab:blue")
    panels = [
        ("position [m]", ("x", "y", "z"), ("x_des", "y_des", "z_des")),
        ("attitude [rad]", ("roll", "pitch", "yaw"), ("roll_des", "pitch_des", "yaw_des")),
        ("thrust [N]", ("thrust_1", "thrust_2", "thrust_3"), ()),
        ("servo angle α [rad]", ("alpha_1", "alpha_2", "alpha_3"), ()),
        ("heel contact force [N]", ("contact_left", "contact_right"), ("contact_target",)),
    ]
    for ax, (label, actual, desired) in zip(axes, panels, strict=True):
        for c, color in zip(actual, colors, strict=False):
            ax.plot(t, data[c], color=color, label=c, linewidth=1.0)
        for c, color in zip(desired, colors, strict=False):
            ax.plot(t, data[c], color=color if len(desired) > 1 else "k", linestyle="--", label=c, linewidth=0.8)
        ax.set_ylabel(label)
        ax.grid(True, alpha=0.3)
        ax.legend(loc="upper right", fontsize=8, ncol=2)
    axes[-1].set_xlabel("robot time t [s]")
    fig.suptitle(Path(path).name)
    fig.tight_layout()
    try:
        out_path.parent.mkdir(parents=True, exist_ok=True)
        fig.savefig(out_path, dpi=110)
    except OSError as e:
        raise LogError(f"cannot write {out_path}: {e.strerror or e}") from None
    except ValueError as e:  # unknown image format from the suffix
        raise LogError(f"cannot write {out_path}: {e}") from None
    finally:
        plt.close(fig)
    return out_path
