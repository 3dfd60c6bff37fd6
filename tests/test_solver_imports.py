"""numba (and scipy, which numba imports) is loaded only when a compiled kernel runs: the numpy
backend of every aiming path, post-passes included, leaves both unimported (fresh interpreters)."""

from __future__ import annotations

import json
import subprocess
import sys

_SCRIPT = r"""
import json, sys
import numpy as np
from ntheo_pin import Theodolite
theo = Theodolite.paper()
lim = Theodolite.from_dict({**theo.to_dict(), "horizontal_limits": [0.3, 2.6]})
p1, w1 = theo.vertical.point, theo.vertical.direction
T = np.array([[1000.0, 2000.0, 500.0],          # reachable
              [-800.0, 300.0, 1200.0],
              list(p1 + 3000.0 * w1),           # on the pan axis
              list(p1 + 3000.0 * w1 + 1e-7),    # near it
              list(theo.horizontal.point),      # nearer the tilt axis than the beam: unreachable
              [0.0, 0.0, 1e6]])                 # near the zenith cone
out = {"after_import": sorted(m for m in ("numba", "scipy") if m in sys.modules)}
statuses = set()
for inst in (theo, lim):
    for face in (1, 2, "all"):
        statuses |= set(inst.aim(T, face=face, backend="numpy").status.tolist())
    for face in (1, 2):
        statuses |= set(inst.aim(T, face=face, method="linear", backend="numpy").status.tolist())
out["loaded"] = sorted(m for m in ("numba", "scipy") if m in sys.modules)
out["statuses"] = sorted(statuses)
print(json.dumps(out))
"""


def test_the_numpy_backend_never_imports_numba_or_scipy():
    run = subprocess.run([sys.executable, "-c", _SCRIPT], capture_output=True, text=True, timeout=300)
    assert run.returncode == 0, run.stderr
    out = json.loads(run.stdout.strip().splitlines()[-1])
    assert out["after_import"] == []
    assert out["loaded"] == [], out
    # the calls reached the rare rows too: solutions, no solution, limits, the pan axis
    assert {"ok", "unreachable", "out_of_limits"} <= set(out["statuses"]), out


def test_the_numba_backend_still_loads_the_kernels():
    script = (
        "import sys, numpy as np\nfrom ntheo_pin import Theodolite\n"
        "Theodolite.paper().aim(np.array([[1000.0, 2000.0, 500.0]]))\n"
        "print('numba' in sys.modules)\n"
    )
    run = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=600)
    assert run.returncode == 0, run.stderr
    assert run.stdout.strip().splitlines()[-1] == "True"
