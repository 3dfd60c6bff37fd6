"""Helpers shared by several test modules (fixtures stay in conftest.py).

Imported as ``from helpers import ...`` (pytest puts ``tests/`` on ``sys.path``).
"""

from __future__ import annotations

import os
import re
import resource
import subprocess
import sys
from pathlib import Path

import numpy as np

from ntheo_pin import Theodolite
from ntheo_pin.cli import main

#: Content of an output file that a refused command must leave as it was.
OLD = b"OLD CONTENT, must survive\n"


# ----------------------------------------------------------------------------- instruments
def tilt(v: np.ndarray, max_angle: float, rng: np.random.Generator) -> np.ndarray:
    """Rotate unit v by a random angle <= max_angle [rad] about a random axis perpendicular to it."""
    v = v / np.linalg.norm(v)
    a = rng.normal(size=3)
    a -= v * (a @ v)
    a /= np.linalg.norm(a)
    ang = rng.uniform(0.0, max_angle)
    return v * np.cos(ang) + np.cross(a, v) * np.sin(ang)


def random_instrument(
    rng: np.random.Generator, max_tilt_deg: float = 5.0, max_offset_mm: float = 50.0, base: Theodolite | None = None
) -> Theodolite:
    """The paper's instrument with axis directions tilted and points moved at random."""
    base = base or Theodolite.paper()
    t = np.deg2rad(max_tilt_deg)

    def move(p):
        d = rng.normal(size=3)
        return p + d / np.linalg.norm(d) * rng.uniform(0, max_offset_mm)

    return Theodolite.from_axes(
        tilt(base.vertical.direction, t, rng),
        move(base.vertical.point),
        tilt(base.horizontal.direction, t, rng),
        move(base.horizontal.point),
        tilt(base.laser.direction, t, rng),
        move(base.laser.point),
        unit="mm",
        name="random",
    )


# ----------------------------------------------------------------------------- the command line
def _call_main(argv) -> int | str:
    try:
        return main([str(a) for a in argv])
    except SystemExit as exc:  # argparse
        return exc.code
    except BaseException as exc:  # noqa: BLE001 - an escaping exception is the bug tested
        return f"escaped {type(exc).__name__}: {exc}"[:300]


def run_cli(argv, capsys):
    """``main(argv)`` in process: (exit code, stdout, stderr); an escaping exception is the code."""
    rc = _call_main(argv)
    out, err = capsys.readouterr()
    return rc, out, err


def run_cli_bytes(argv, capsysbinary):
    """As :func:`run_cli`, with stdout as bytes (binary or huge outputs)."""
    rc = _call_main(argv)
    out, err = capsysbinary.readouterr()
    return rc, out, err.decode("utf-8", "replace")


# ----------------------------------------------------------------------------- output files
def temporaries(folder) -> list[str]:
    """Names of the output temporaries (``.tmp-*``) in ``folder``."""
    return sorted(n for n in os.listdir(folder) if n.startswith(".tmp-"))


def old(path: Path) -> Path:
    """Write :data:`OLD` to ``path`` (an output a refused command must not touch)."""
    path.write_bytes(OLD)
    return path


def untouched(path: Path) -> None:
    """Assert ``path`` still holds :data:`OLD` and no temporary is left beside it."""
    assert path.read_bytes() == OLD, f"{path} was modified"
    assert temporaries(path.parent) == [], temporaries(path.parent)


# ----------------------------------------------------------------------------- messages
def named_line(err: str, fname: str) -> int | None:
    """The line number in ``fname:LINE:`` of an error message, or None."""
    m = re.search(re.escape(fname) + r":(\d+):", err)
    return int(m.group(1)) if m else None


def no_traceback(err: str) -> None:
    """Assert stderr holds no Python traceback."""
    assert "Traceback" not in err, err[-2000:]


# ----------------------------------------------------------------------------- child processes
ROOT = Path(__file__).resolve().parents[1]

#: The entry point in a child that also reports how many bytes it read while ``main`` ran:
#: ``rchar`` of ``/proc/self/io`` (every ``read``-like system call: files, devices, pipes)
#: after minus before, written to the file named by the first argument.
COUNTING_ENTRY = r"""
import sys
def rchar():
    with open("/proc/self/io") as fh:
        return int(next(ln for ln in fh if ln.startswith("rchar:")).split()[1])
report = sys.argv.pop(1)
from ntheo_pin.cli import main
before = rchar()
try:
    rc = main()
finally:
    with open(report, "w") as fh:
        fh.write(str(rchar() - before))
sys.exit(rc)
"""


def child_env() -> dict:
    """``os.environ`` with this checkout first on ``PYTHONPATH``."""
    rest = [p for p in os.environ.get("PYTHONPATH", "").split(os.pathsep) if p]
    return dict(os.environ, PYTHONPATH=os.pathsep.join([str(ROOT), *rest]))


def run_counting_reads(
    argv, report: Path, *, as_limit: int | None = None, timeout: float = 120
) -> tuple[int, str, int]:
    """Run ``ntheo ARGV`` in a child (under ``RLIMIT_AS`` = ``as_limit`` bytes when given).

    Returns ``(exit code, stderr, bytes read while main ran)``; ``report`` is the scratch
    file the child writes the count to.  ``timeout`` only guards against a hang.
    """

    def limit():
        if as_limit:
            resource.setrlimit(resource.RLIMIT_AS, (as_limit, as_limit))

    p = subprocess.run(
        [sys.executable, "-c", COUNTING_ENTRY, str(report), *map(str, argv)],
        env=child_env(),
        preexec_fn=limit,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        timeout=timeout,
        check=False,
    )
    return p.returncode, p.stderr.decode("utf-8", "replace"), int(report.read_text())
