"""What commands tell the user on stderr: the exit-3 summary line and progress bars.

* :class:`StatusCounts` counts the rows of each status (over chunks);
  :func:`report_not_ok` prints one line such as
  ``ntheo aim: 2 of 100000 targets not ok (unreachable 2, ok 99998); exit 3``
  unless ``--quiet`` (:func:`add_quiet_arg`).
* :func:`progress_bar` is a tqdm bar on stderr, shown only when stderr is a
  terminal and the run has taken longer than :data:`PROGRESS_DELAY` seconds;
  otherwise it does nothing, so pipes, files and tests see no bar.
"""

from __future__ import annotations

import argparse
import sys
from collections import Counter
from collections.abc import Callable, Iterable

import numpy as np

__all__ = [
    "PROGRESS_DELAY",
    "add_quiet_arg",
    "StatusCounts",
    "report_summary",
    "report_not_ok",
    "progress_bar",
    "ProgressBar",
]

#: Seconds a run must last before its progress bar appears.
PROGRESS_DELAY = 3.0


def add_quiet_arg(p: argparse.ArgumentParser) -> None:
    """Add ``--quiet``: no summary line on stderr when the exit code is 3."""
    p.add_argument(
        "--quiet",
        action="store_true",
        help="do not print the one-line summary on stderr when some row is not ok (default: print it)",
    )


class StatusCounts:
    """Rows per status, accumulated over chunks (``ok`` listed last)."""

    def __init__(self, statuses: Iterable[str] | np.ndarray = ()) -> None:
        self.counts: Counter[str] = Counter()
        self.add(statuses)

    def add(self, statuses: Iterable[str] | np.ndarray) -> None:
        """Count one more chunk of statuses."""
        a = (
            statuses.ravel()
            if isinstance(statuses, np.ndarray) and statuses.dtype.kind == "U"
            else np.asarray(list(statuses), dtype=str)
        )
        for _ in range(8):  # a few statuses: one comparison each beats sorting the chunk
            if not a.size:
                return
            same = a == a[0]
            self.counts[str(a[0])] += int(np.count_nonzero(same))
            a = a[~same]
        values, n = np.unique(a, return_counts=True)
        self.counts.update(dict(zip(values.tolist(), n.tolist())))

    @property
    def total(self) -> int:
        """Rows counted."""
        return sum(self.counts.values())

    @property
    def not_ok(self) -> int:
        """Rows whose status is not ``ok``."""
        return self.total - self.counts.get("ok", 0)

    def text(self) -> str:
        """``unreachable 2, singular 1, ok 5``: the other statuses by count, then ok."""
        other = sorted(((s, n) for s, n in self.counts.items() if s != "ok"), key=lambda sn: (-sn[1], sn[0]))
        if self.counts.get("ok"):
            other.append(("ok", self.counts["ok"]))
        return ", ".join(f"{s} {n}" for s, n in other)


def report_summary(args: argparse.Namespace, command: str, text: str) -> None:
    """Print ``ntheo COMMAND: TEXT; exit 3`` on stderr, unless ``--quiet``.

    What the command printed on stdout before is flushed first, so that a terminal shows both in
    their order.
    """
    if not getattr(args, "quiet", False):
        try:
            sys.stdout.flush()
        except (OSError, ValueError):
            pass  # a failed stdout is the exit code's business (cli.main)
        print(f"ntheo {command}: {text}; exit 3", file=sys.stderr)


def report_not_ok(args: argparse.Namespace, command: str, counts: StatusCounts, noun: str = "targets") -> None:
    """Print the exit-3 summary line of ``command`` (rows per status) on stderr, unless ``--quiet``."""
    report_summary(args, command, f"{counts.not_ok} of {counts.total} {noun} not ok ({counts.text()})")


class ProgressBar:
    """A tqdm bar on stderr (see :func:`progress_bar`), or nothing when stderr is no terminal."""

    def __init__(self, total: int | None, desc: str, unit: str) -> None:
        self._bar = None
        if sys.stderr.isatty():
            from tqdm import tqdm

            self._bar = tqdm(
                total=total,
                desc=desc,
                unit=unit,
                unit_scale=True,
                delay=PROGRESS_DELAY,
                leave=False,
                file=sys.stderr,
                dynamic_ncols=True,
            )

    def set(self, done: int) -> None:
        """Move the bar to ``done`` units."""
        if self._bar is not None:
            self._bar.update(done - self._bar.n)

    def callback(self, offset: int = 0) -> Callable[[int, int], None]:
        """``progress(done, total)`` for a library call whose units start at ``offset``."""
        return lambda done, total: self.set(offset + done)

    def close(self) -> None:
        """Remove the bar."""
        if self._bar is not None:
            self._bar.close()

    def __enter__(self) -> ProgressBar:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def progress_bar(total: int | None, desc: str, unit: str = "row") -> ProgressBar:
    """Progress bar on stderr for a long run: only on a terminal, after :data:`PROGRESS_DELAY` s.

    ``total`` None (a streamed input of unknown length) counts the units done.
    """
    return ProgressBar(total, desc, unit)
