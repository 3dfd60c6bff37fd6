"""The compiled kernels' source run as plain Python (``backend="python"``) gives their results
bit for bit, without importing numba."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest
from helpers import random_instrument

from ntheo_pin import Theodolite
from ntheo_pin.solve import kernels

FIELDS = (
    "theta",
    "residual",
    "range",
    "iterations",
    "status",
    "face",
    "index",
    "axis_distance",
    "pointing_error",
    "targets",
)


def _targets(rng: np.random.Generator, n: int) -> np.ndarray:
    d = rng.normal(size=(n, 3))
    d /= np.linalg.norm(d, axis=1)[:, None]
    T = d * rng.uniform(100.0, 20000.0, size=(n, 1))
    T[:3, :2] *= 1e-9  # on the vertical axis (pan free, or best pointing)
    T[3:5] *= 1e-3  # very near the instrument
    return T


def _instruments():
    limited = Theodolite.from_dict({**Theodolite.paper().to_dict(), "horizontal_limits": [0.2, 1.9]})
    skewed = [Theodolite.from_dict(random_instrument(np.random.default_rng(s), 20.0, 300.0).to_dict()) for s in (3, 11)]
    return [Theodolite.paper(), limited, *skewed]


@pytest.mark.parametrize("case", range(4))
@pytest.mark.parametrize(
    ("face", "method"), [(1, "exact"), (2, "exact"), ("all", "exact"), (1, "linear"), (2, "linear")]
)
def test_the_interpreted_kernels_give_the_compiled_results_bit_for_bit(case, face, method):
    theo = _instruments()[case]
    T = _targets(np.random.default_rng(100 + case), 24)
    compiled = theo.aim(T, face=face, method=method, backend="numba")
    plain = theo.aim(T, face=face, method=method, backend="python")
    for name in FIELDS:
        assert np.array_equal(getattr(plain, name), getattr(compiled, name)), name
    assert set(plain.extra) == set(compiled.extra)
    for key, value in compiled.extra.items():
        assert np.array_equal(plain.extra[key], value), key


def test_the_interpreted_kernels_import_no_numba():
    code = (
        "import sys, numpy as np; from ntheo_pin import Theodolite; t = Theodolite.paper(); "
        "T = np.array([[2000., 1500., 3000.], [0., 0., 2000.]]); "
        "r = [t.aim(T, face=f, backend='python') for f in (1, 2, 'all')]; "
        "t.aim(T, method='linear', backend='python'); "
        "print('numba' in sys.modules, 'scipy' in sys.modules, r[0].status.tolist())"
    )
    p = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300)
    assert p.returncode == 0, p.stderr
    assert p.stdout.split(None, 2)[:2] == ["False", "False"], p.stdout


def test_where_plain_python_raises_the_compiled_kernels_answer(monkeypatch):
    # a float division by zero raises in Python where numba's error model gives inf: the call
    # is then made again with the compiled kernels (their result, never an exception)
    theo, T = Theodolite.paper(), _targets(np.random.default_rng(5), 6)
    real = kernels.load
    calls = []

    def load(name, *, allow_interpreted=True):
        if kernels.is_interpreted() and allow_interpreted:
            calls.append(name)
            raise ZeroDivisionError("float division by zero")
        return real(name, allow_interpreted=allow_interpreted)

    monkeypatch.setattr(kernels, "load", load)
    got = theo.aim(T, backend="python")
    assert calls  # the interpreted run was tried
    want = theo.aim(T, backend="numba")
    for name in FIELDS:
        assert np.array_equal(getattr(got, name), getattr(want, name)), name


def test_a_refused_input_is_refused_once_not_retried():
    from ntheo_pin.errors import SolverError

    with pytest.raises(SolverError, match="face"):
        Theodolite.paper().aim([[1.0, 2.0, 3.0]], face=3, backend="python")
