"""``ntheo warmup``: compile (or load) every aiming kernel now, so that no later command waits.

Numba compiles a kernel on its first call for each kind of argument and caches
it (:mod:`ntheo_pin.numba_setup`); a first ``ntheo aim`` waits about 20 s, and
a later call that takes another path (``--face all`` on several threads, a URDF
chain, joint limits) would compile again.  This command calls every path once:
the exact and linear solvers for faces 1, 2 and ``all``, one target and more
than one parallel chunk, on one thread and on every core; joint limits and the
best in-limit pointing; the candidate lines; a URDF chain (the instrument's own
URDF, with limits) at two postures.  With a warm cache it only loads them.
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time
from collections.abc import Callable
from functools import partial
from pathlib import Path
from typing import IO

import numpy as np

from ..core.kinematics import forward
from ..files.native import bypassed
from ..numba_setup import configure
from ..robot.chain import ChainAimer
from ..solve.exact import CHUNK, solve_lines
from ..solve.result import RESIDUAL_TOL, SINGULAR_TOL
from ..theodolite import Theodolite
from .common import EXIT_OK, exit_codes

__all__ = ["register", "run", "warm", "PARALLEL_ROWS"]

#: Labelled calls, each run once.
Calls = list[tuple[str, Callable[[], object]]]

#: Targets of the many-target calls: more than one parallel chunk of the kernels (2048 rows).
PARALLEL_ROWS = 4100


def register(sub: argparse._SubParsersAction) -> None:
    """Add the ``warmup`` parser."""
    p = sub.add_parser(
        "warmup",
        help="compile every aiming kernel now (a first run), so no later command waits",
        description="Compile, or load from the cache, every compiled aiming kernel: the exact and "
        "linear solvers for each face on one thread and on every core, joint limits, URDF chains. "
        "Once per machine and version (about a minute); with a warm cache it takes a few seconds. " + exit_codes(None),
    )
    p.set_defaults(func=run)


def _targets(theo: Theodolite, n: int, seed: int = 24) -> np.ndarray:
    """``n`` targets [instrument unit] that reach every compiled path.

    Beams at theta2 in 0.3..1.9 rad (inside the limited instrument's limits), ranges 500..1e5, and a
    few hard ones (on the vertical axis, far, at the centre).
    """
    rng = np.random.default_rng(seed)
    theta = np.column_stack([rng.uniform(-np.pi, np.pi, n), rng.uniform(0.3, 1.9, n)])
    P, V = forward(theo, theta)
    T = P + V * np.exp(rng.uniform(np.log(500.0), np.log(1e5), size=(n, 1)))
    hard = np.array([[0.0, 5000.0, 0.0], [1e7, 2e6, -3e5], [0.0, 0.0, 0.0], [3e3, -2e3, 1e3]])
    T[: min(n, 4)] = hard[:n]
    return T


def _instrument_calls(theo: Theodolite, faces_many: tuple = (1, 2, "all")) -> Calls:
    """The aims of the instrument form: (label, call) pairs (many targets: for ``faces_many``)."""
    one, many = np.array([[1000.0, 2000.0, 500.0]]), _targets(theo, PARALLEL_ROWS)
    calls: Calls = []
    for T, rows, faces in ((one, "1 target", (1, 2, "all")), (many, f"{PARALLEL_ROWS} targets", faces_many)):
        for threads in (1, None):
            for face in faces:
                calls.append(
                    (
                        f"exact face {face}, {rows}, threads {threads or 'all'}",
                        partial(theo.aim, T, face=face, threads=threads),
                    )
                )
                if face != "all":
                    calls.append(
                        (
                            f"linear face {face}, {rows}, threads {threads or 'all'}",
                            partial(theo.aim, T, face=face, method="linear", threads=threads),
                        )
                    )
    tail = _targets(theo, CHUNK + 5)  # face "all" in chunks: the last one, small, runs serially
    calls.append((f"exact face all, {CHUNK + 5} targets, threads all", partial(theo.aim, tail, face="all")))
    calls.append(("candidate lines", partial(solve_lines, theo, many)))
    return calls


def _chain_calls(theo: Theodolite, urdf: str) -> Calls:
    """The aims of a URDF chain (the instrument's URDF, metres): (label, call) pairs."""
    chain = ChainAimer.from_urdf(urdf, ["vertical", "horizontal"], "laser", "x")
    many = _targets(theo, PARALLEL_ROWS) / 1000.0
    q1 = chain.q([0.3, 0.5])  # the head joints only break ties between equal solutions
    calls: Calls = [("chain, 1 target", partial(chain.aim, many[4]))]
    for face in (1, "all"):
        calls.append((f"chain face {face}", partial(chain.aim, many, face=face)))
    calls.append(("chain face 2", partial(chain.aim, many[:50], face=2)))
    calls.append(("chain linear", partial(chain.aim, many, method="linear")))
    calls.append(("chain, another posture", partial(chain.aim, many[:10], q=q1)))
    return calls


def warm(stream: IO[str] | None = None) -> int:
    """Run every kernel path once (module docstring); returns the number of calls.

    ``stream``: where to print one line per call (None: nothing).
    """
    paper = Theodolite.paper()
    limited = Theodolite.from_dict({**paper.to_dict(), "horizontal_limits": [0.2, 2.0]})
    with tempfile.TemporaryDirectory() as d:
        urdf = os.path.join(d, "instrument.urdf")
        limited.to_urdf(urdf)
        calls = _instrument_calls(paper) + _instrument_calls(limited, (1, "all")) + _chain_calls(limited, urdf)
        for label, call in calls:
            t0 = time.perf_counter()
            call()
            if stream is not None:
                print(f"  {label}: {time.perf_counter() - t0:.2f} s", file=stream, flush=True)
    return len(calls)


def save_native(folder: Path) -> list[str]:
    """Save the face kernel as machine code in ``folder`` (:mod:`ntheo_pin.solve.kernels.native`).

    Kept only when it loads and gives numba's rows bit for bit on the warm-up targets of the
    paper's instrument and of a skewed one, with and without a shift; returns the names kept.
    """
    from ..solve.exact import kernel_params_cached
    from ..solve.saving import save_checked

    paper = Theodolite.paper()
    skewed = Theodolite.from_dict(
        {
            **paper.to_dict(),
            "horizontal_axis": {"direction": [0.97, 0.1, -0.2], "point": [0.0, 3.0, 1.0]},
            "laser_axis": {"direction": [0.2, 0.95, 0.1], "point": [-5.0, 0.0, -20.0]},
        }
    )
    cases = []
    for theo in (paper, skewed):
        T = _targets(theo, PARALLEL_ROWS * 3)
        for shift in (np.zeros(3), np.array([0.25, -1.5, 3.0])):
            cases.append((kernel_params_cached(theo), T, shift))
    return save_checked(folder, cases, RESIDUAL_TOL, SINGULAR_TOL)


def run(args: argparse.Namespace) -> int:
    """Compile (or load) every aiming kernel, print where they are cached; the exit code."""
    choice = configure()
    t0 = time.perf_counter()
    with bypassed():  # numba's own kernels, every one of them
        n = warm()
    where = f"cached in {choice.path}" if choice.path is not None else "in memory, not cached"
    if choice.path is not None:
        saved = save_native(choice.path / "native")
        where += f"; saved as machine code: {', '.join(saved) or 'none'}"
    print(f"warmup: {n} aiming paths ready in {time.perf_counter() - t0:.1f} s ({where})", file=sys.stderr)
    return EXIT_OK
