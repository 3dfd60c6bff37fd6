"""Small calls on the numpy backend: the start-up they pay and the time of one target.

Prints, from fresh interpreters in interleaved rounds (median and spread):

- ``import numpy`` (the peer), ``from ntheo_pin import Theodolite`` plus one
  ``theo.aim(T, backend="numpy")`` of one target (whether numba got imported is printed);
- in one warm process: one target per call on the numpy backend (face 1, 2, "all",
  linear) and on the numba backend, median per call.

Usage: ``python scripts/bench_small_calls.py [--rounds 7] [--calls 300]``.  The machine
may be shared: compare a row with its peer of the same run only.
"""

from __future__ import annotations

import argparse
import statistics
import subprocess
import sys
import time

_START = """
import sys, time
t0 = time.perf_counter()
import numpy as np
from ntheo_pin import Theodolite
theo = Theodolite.paper()
theo.aim(np.array([[1000.0, 2000.0, 500.0]]), backend="numpy")
print(time.perf_counter() - t0, "numba" in sys.modules)
"""
_PEER = "import time; t0 = time.perf_counter(); import numpy; print(time.perf_counter() - t0, False)"


def _fresh(code: str) -> tuple[float, float, bool]:
    """(wall time of the whole interpreter [s], time inside the script [s], numba imported)."""
    t0 = time.perf_counter()
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    wall = time.perf_counter() - t0
    inner, numba = out.split()
    return wall, float(inner), numba == "True"


def _fmt(xs: list[float], unit: float, name: str) -> str:
    return f"{statistics.median(xs) * unit:9.3f} (min {min(xs) * unit:.3f}, max {max(xs) * unit:.3f})  {name}"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rounds", type=int, default=7)
    ap.add_argument("--calls", type=int, default=300)
    args = ap.parse_args()
    rows: dict[str, list[float]] = {
        "peer: python -c 'import numpy' [s]": [],
        "import ntheo_pin + one numpy aim, whole interpreter [s]": [],
        "  of which inside the script [s]": [],
    }
    numba_seen = set()
    for _ in range(args.rounds):
        w, _, _ = _fresh(_PEER)
        rows["peer: python -c 'import numpy' [s]"].append(w)
        w, inner, numba = _fresh(_START)
        rows["import ntheo_pin + one numpy aim, whole interpreter [s]"].append(w)
        rows["  of which inside the script [s]"].append(inner)
        numba_seen.add(numba)
    print(f"fresh interpreters, {args.rounds} interleaved rounds (median, min, max):")
    for name, xs in rows.items():
        print(_fmt(xs, 1.0, name))
    print(f"  numba imported by the numpy-backend call: {sorted(numba_seen)}")

    import numpy as np

    from ntheo_pin import Theodolite

    theo = Theodolite.paper()
    T = np.array([[1000.0, 2000.0, 500.0]])
    cases = {
        "numpy face 1": dict(face=1, backend="numpy"),
        "numpy face 2": dict(face=2, backend="numpy"),
        "numpy face all": dict(face="all", backend="numpy"),
        "numpy linear face 1": dict(face=1, method="linear", backend="numpy"),
        "numba face 1 (peer)": dict(face=1, backend="numba"),
    }
    for kw in cases.values():
        theo.aim(T, **kw)  # warm (the numba row loads its kernels here)
    per: dict[str, list[float]] = {name: [] for name in cases}
    for _ in range(args.rounds):
        for name, kw in cases.items():
            t0 = time.perf_counter()
            for _ in range(args.calls):
                theo.aim(T, **kw)
            per[name].append((time.perf_counter() - t0) / args.calls)
    print(f"one target per call, warm, {args.rounds} interleaved rounds of {args.calls} calls [ms per call]:")
    for name, xs in per.items():
        print(_fmt(xs, 1e3, name))


if __name__ == "__main__":
    main()
