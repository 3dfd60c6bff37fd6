"""Kernels saved as machine code (``ntheo warmup``) and loaded without numba.

The face kernel is checked bit for bit against numba's own face kernel in a fresh interpreter that
never imports numba; the CSV float formatter against ``repr``; refused files (another CPU, a wrong
hash, an unknown symbol) and unwritten rows fall back to numba's kernels.
"""

from __future__ import annotations

import json
import subprocess
import sys
import textwrap

import numpy as np
import pytest

from ntheo_pin import Theodolite
from ntheo_pin.files import native as saved
from ntheo_pin.solve.exact import kernel_params_cached
from ntheo_pin.solve.kernels import drivers, snapshot
from ntheo_pin.solve.result import RESIDUAL_TOL, SINGULAR_TOL

PAPER = Theodolite.paper()
SKEWED = Theodolite.from_dict(
    {
        **PAPER.to_dict(),
        "horizontal_axis": {"direction": [0.9, 0.3, -0.3], "point": [2.0, 5.0, -1.0]},
        "laser_axis": {"direction": [0.3, 0.9, 0.3], "point": [-8.0, 1.0, -15.0]},
    }
)


def _targets(theo: Theodolite, n: int, seed: int) -> np.ndarray:
    """Beams of random poses (faces 1 and 2), a few hard targets: the pan axis, the centre, far."""
    rng = np.random.default_rng(seed)
    th = np.column_stack([rng.uniform(-np.pi, np.pi, n), rng.uniform(-3.0, 3.0, n)])
    from ntheo_pin.core.kinematics import forward

    P, V = forward(theo, th)
    T = P + V * np.exp(rng.uniform(np.log(0.5), np.log(1e5), (n, 1)))
    p, w = theo.vertical.point, theo.vertical.direction
    T[:4] = [p + 3000.0 * w, p, [1e8, -3e7, 2e6], theo.horizontal.point]
    return T


@pytest.fixture(scope="module")
def folder(tmp_path_factory):
    """The face kernel and the formatter saved (and checked) into a temporary folder."""
    from ntheo_pin.solve.saving import save_checked

    d = tmp_path_factory.mktemp("native")
    cases = [(kernel_params_cached(PAPER), _targets(PAPER, 3000, 1), np.zeros(3))]
    kept = save_checked(d, cases, RESIDUAL_TOL, SINGULAR_TOL)
    assert kept == ["face", "reprs", "rows"]
    return d


_CHILD = textwrap.dedent(
    r"""
    import json, sys
    from pathlib import Path
    import numpy as np
    from ntheo_pin.files.native import load_file
    from ntheo_pin.solve.kernels.snapshot import ARGTYPES, NativeFace
    folder, data = Path(sys.argv[1]), np.load(sys.argv[2])
    fn = load_file(folder / "face.json", None, ARGTYPES)
    assert fn is not None
    out = {}
    for case in range(int(data["cases"])):
        prm, T, shift = data[f"prm{case}"], data[f"T{case}"], data[f"shift{case}"]
        for face in (1, 2):
            for threads in (1, 2, 3):
                N = T.shape[0]
                th, fl, ints = np.empty((N, 2)), np.empty((4, N)), np.empty((4, N), np.int64)
                tol = float(data["rtol"]), float(data["stol"])
                NativeFace(fn).run(prm, T, shift, face, *tol, (th, fl, ints), threads)
                out[f"{case}-{face}-{threads}"] = [th.tolist(), fl.tolist(), ints.tolist()]
    print(json.dumps({"numba": "numba" in sys.modules, "rows": out}))
    """
)


def test_saved_face_kernel_gives_numbas_rows_bit_for_bit_in_a_process_without_numba(folder, tmp_path):
    cases = [
        (kernel_params_cached(PAPER), _targets(PAPER, 9000, 2), np.zeros(3)),
        (kernel_params_cached(SKEWED), _targets(SKEWED, 9000, 3), np.array([0.5, -2.0, 7.0])),
    ]
    data = {"cases": len(cases), "rtol": RESIDUAL_TOL, "stol": SINGULAR_TOL}
    for i, (prm, T, shift) in enumerate(cases):
        data |= {f"prm{i}": prm, f"T{i}": T, f"shift{i}": shift}
    np.savez(tmp_path / "cases.npz", **data)
    run = subprocess.run(
        [sys.executable, "-c", _CHILD, str(folder), str(tmp_path / "cases.npz")],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert run.returncode == 0, run.stderr
    got = json.loads(run.stdout)
    assert got["numba"] is False
    statuses = set()
    for i, (prm, T, shift) in enumerate(cases):
        for face in (1, 2):
            ref = drivers.aim_face_numba(prm, T, face, RESIDUAL_TOL, SINGULAR_TOL, shift=shift, threads=1)
            statuses |= set(ref[4].tolist())
            for threads in (1, 2, 3):
                th, fl, ints = (np.array(a) for a in got["rows"][f"{i}-{face}-{threads}"])
                mine = (th, fl[0], fl[1], ints[0], ints[1], fl[2], ints[2], ints[3], fl[3])
                for a, b in zip(ref, mine):
                    assert np.array_equal(a, b, equal_nan=True), (i, face, threads)
    assert len(statuses) >= 3, statuses  # solved, unreachable and axis rows among them


def test_the_saved_formatter_writes_repr_of_every_double(folder):
    import ctypes

    from ntheo_pin.files.tables import REPRS_ARGTYPES

    fn = saved.load_file(folder / "reprs.json", ctypes.c_int64, REPRS_ARGTYPES)
    assert fn is not None
    rng = np.random.default_rng(77)
    values = np.concatenate(
        [
            rng.integers(0, 2**64, 100_000, dtype=np.uint64).view(np.float64),  # every exponent, subnormals, NaNs
            np.exp(rng.uniform(-745.0, 709.0, 50_000)) * rng.choice([-1.0, 1.0], 50_000),
            np.array([round(v, d) for v, d in zip(rng.uniform(-1e6, 1e6, 20_000), rng.integers(0, 6, 20_000))]),
            10.0 ** np.arange(-320, 309) * 1.0,  # the notation thresholds 1e-4 / 1e16 and beyond
            np.nextafter(10.0 ** np.arange(-20, 22), np.inf),
            [0.0, -0.0, np.inf, -np.inf, np.nan, -np.nan, 5e-324, 1.7976931348623157e308, 2.0**53, 0.1 + 0.2],
        ]
    )
    out = np.empty(values.size * 24, np.uint8)
    offsets = np.empty(values.size + 1, np.int32)
    end = fn(values.ctypes.data, values.size, out.ctypes.data, offsets.ctypes.data)
    text = out[:end].tobytes().decode("ascii")
    got = [text[a:b] for a, b in zip(offsets[:-1].tolist(), offsets[1:].tolist())]
    want = [repr(v) for v in values.tolist()]
    bad = [(w, g) for w, g in zip(want, got) if w != g]
    assert not bad, bad[:10]


def test_the_saved_row_writer_writes_the_csv_of_plain_python_and_of_pyarrow(folder):
    import ctypes

    from ntheo_pin.files.tables import ROWS_ARGTYPES, _small_csv, pyarrow_csv_rows, saved_csv_rows

    fn = saved.load_file(folder / "rows.json", ctypes.c_int64, ROWS_ARGTYPES)
    assert fn is not None
    rng = np.random.default_rng(8)
    n = 70_000
    floats = rng.integers(0, 2**64, n, dtype=np.uint64).view(np.float64)
    floats[:6] = [np.nan, -np.inf, np.inf, -0.0, 0.0, 5e-324]
    ints = rng.integers(-(2**63), 2**63 - 1, n, dtype=np.int64)
    ints[:3] = [-(2**63), 2**63 - 1, 0]
    columns = [
        ints,
        floats,
        rng.uniform(-1e4, 1e4, n),
        rng.choice(np.array(["ok", "unreachable", "no_solution", "é-utf8"]), n),
        rng.random(n) < 0.3,
        rng.normal(size=n).astype(np.float32),
        rng.integers(0, 255, n).astype(np.uint8),
    ]
    for threads in (1, 2, 3):
        parts = saved_csv_rows(columns, fn=fn, threads=threads)
        assert parts is not None
        assert b"".join(parts) == _small_csv(columns), threads
    assert b"".join(saved_csv_rows(columns, fn=fn)) == b"".join(pyarrow_csv_rows(columns))
    # columns it does not take: the caller's pyarrow path
    many = np.array([f"t{i}" for i in range(n)])
    assert saved_csv_rows([floats, many], fn=fn) is None
    assert saved_csv_rows([floats, np.array(["a,b"] * n)], fn=fn) is None


@pytest.mark.parametrize(
    ("field", "value"),
    [
        ("cpu", "another-cpu"),
        ("features", "+nothing"),
        ("sha256", "0" * 64),
        ("format", 99),
        ("llvm", "1.0.0"),
        ("numba", "0.1.0"),
    ],
)
def test_a_file_built_elsewhere_or_changed_is_not_loaded(folder, tmp_path, field, value):
    meta = json.loads((folder / "face.json").read_text())
    meta[field] = value
    (tmp_path / "face.json").write_text(json.dumps(meta))
    (tmp_path / "face.o").write_bytes((folder / "face.o").read_bytes())
    assert saved.load_file(tmp_path / "face.json", None, snapshot.ARGTYPES) is None


def test_object_code_with_a_symbol_nobody_gives_is_not_loaded(folder, tmp_path):
    meta = json.loads((folder / "face.json").read_text())
    meta["externals"] = [*meta["externals"], "ntheo_no_such_symbol"]
    (tmp_path / "face.json").write_text(json.dumps(meta))
    (tmp_path / "face.o").write_bytes((folder / "face.o").read_bytes())
    assert saved.load_file(tmp_path / "face.json", None, snapshot.ARGTYPES) is None


def test_truncated_object_code_or_description_is_not_loaded(folder, tmp_path):
    (tmp_path / "face.o").write_bytes((folder / "face.o").read_bytes()[:1000])
    (tmp_path / "face.json").write_text((folder / "face.json").read_text())
    assert saved.load_file(tmp_path / "face.json", None, snapshot.ARGTYPES) is None
    (tmp_path / "face.o").write_bytes((folder / "face.o").read_bytes())
    (tmp_path / "face.json").write_text((folder / "face.json").read_text()[:50])
    assert saved.load_file(tmp_path / "face.json", None, snapshot.ARGTYPES) is None


def test_a_row_the_function_did_not_write_is_refused():
    T = _targets(PAPER, 5000, 4)
    N = T.shape[0]
    lazy = snapshot.NativeFace(lambda *args: None)  # writes nothing
    out = (np.empty((N, 2)), np.empty((4, N)), np.empty((4, N), np.int64))
    with pytest.raises(RuntimeError, match="not written"):
        lazy.run(kernel_params_cached(PAPER), T, np.zeros(3), 1, RESIDUAL_TOL, SINGULAR_TOL, out, 2)


def test_arrays_of_the_wrong_layout_are_refused_before_the_call():
    T = np.asfortranarray(_targets(PAPER, 10, 5))
    called = []
    face = snapshot.NativeFace(lambda *args: called.append(args))
    out = (np.empty((10, 2)), np.empty((4, 10)), np.empty((4, 10), np.int64))
    with pytest.raises(ValueError, match="C-contiguous"):
        face.run(kernel_params_cached(PAPER), T, np.zeros(3), 1, RESIDUAL_TOL, SINGULAR_TOL, out, 1)
    assert called == []


def test_with_numba_jit_disabled_the_saved_code_is_not_used(folder, monkeypatch):
    monkeypatch.setattr(saved, "_LOADED", {})
    monkeypatch.setattr(saved, "folders", lambda: [folder])
    assert saved.load("face", None, snapshot.ARGTYPES) is not None
    monkeypatch.setattr(saved, "_LOADED", {})
    monkeypatch.setenv("NUMBA_DISABLE_JIT", "1")
    assert saved.load("face", None, snapshot.ARGTYPES) is None


def test_inside_bypassed_and_interpreted_the_saved_code_is_not_used():
    from ntheo_pin.solve.kernels import interpreted

    with saved.bypassed():
        assert saved.load("face", None, snapshot.ARGTYPES) is None
        assert snapshot.face_kernel() is None
    with interpreted():
        assert snapshot.face_kernel() is None
