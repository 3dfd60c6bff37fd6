"""numba (and scipy, which numba imports) is loaded only when a compiled kernel runs: the numpy
backend of every aiming path, post-passes included, leaves both unimported, and so does the face
kernel saved as machine code by ``ntheo warmup`` (fresh interpreters)."""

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
        "import sys, numpy as np\nfrom ntheo_pin import Theodolite\nfrom ntheo_pin.files.native import bypassed\n"
        "with bypassed():\n    Theodolite.paper().aim(np.array([[1000.0, 2000.0, 500.0]]))\n"
        "print('numba' in sys.modules)\n"
    )
    run = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=600)
    assert run.returncode == 0, run.stderr
    assert run.stdout.strip().splitlines()[-1] == "True"


def test_with_the_face_kernel_saved_face_1_and_2_aims_and_the_csv_writer_import_no_numba(tmp_path):
    from ntheo_pin.cli.warmup import save_native
    from ntheo_pin.files.native import folders

    if not (folders()[0] / "face.json").is_file():  # `ntheo warmup` saves them (make test runs it)
        assert save_native(folders()[0]) == ["face", "reprs"]
    script = (
        "import sys, numpy as np\nfrom ntheo_pin import Theodolite\nfrom ntheo_pin.files.tables import TableWriter\n"
        "theo = Theodolite.paper()\nT = np.random.default_rng(0).uniform(-5e3, 5e3, (5000, 3))\n"
        "a, b = theo.aim(T), theo.aim(T, face=2, threads=2)\n"
        f"with TableWriter({str(tmp_path / 'o.csv')!r}, ['theta1', 'status']) as w:\n"
        "    w.write({'theta1': a.theta[:, 0], 'status': a.status})\n"
        "print('numba' in sys.modules, (a.status == 'ok').mean() > 0.5, (b.status == 'ok').mean() > 0.5)\n"
    )
    run = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=600)
    assert run.returncode == 0, run.stderr
    assert run.stdout.strip().splitlines()[-1] == "False True True"
    lines = (tmp_path / "o.csv").read_text().splitlines()
    assert len(lines) == 5001
