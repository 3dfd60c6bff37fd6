"""Face "all" on several threads: the rows of the one-thread pass, bit for bit.

The parallel path (:func:`ntheo_pin.solve.kernels.drivers.all_parts`: one part per thread
written at two rows per target, gaps closed, the targets of a part that ran out of rows solved
after and placed behind it) against the serial one-pass kernel
(:func:`~ntheo_pin.solve.kernels.drivers.aim_all_serial_numba`), on targets with 1, 2, 3 and
4 rows, unreachable and singular ones (the kernel's codes, before the vertical-axis post-pass
of the API), a general skewed instrument, rows moved down and up in place, inputs whose rows
outgrow the first allocation, and the targets left by a part solved in parallel again.
"""

from __future__ import annotations

import numpy as np
import pytest

from ntheo_pin import Theodolite
from ntheo_pin.solve import kernels
from ntheo_pin.solve.exact import kernel_params
from ntheo_pin.solve.kernels.layout import OK_CODE, PAR_CHUNK, SINGULAR_CODE, UNREACHABLE_CODE
from ntheo_pin.solve.result import RESIDUAL_TOL, SINGULAR_TOL

drivers = kernels.load("drivers", allow_interpreted=False)

if drivers.thread_limit() < 2:  # pragma: no cover - a one-core machine runs every count serially
    pytest.skip("numba may use one thread only", allow_module_level=True)

RESULT_ARRAYS = ("theta", "residual", "range", "iterations", "status", "face", "index", "axis_distance", "targets")


def _unit(v: np.ndarray) -> np.ndarray:
    return v / np.linalg.norm(v)


def _skewed(seed: int) -> Theodolite:
    """A strongly skewed instrument (axes up to 30 deg off orthogonal, points up to 600 mm apart)."""
    rng = np.random.default_rng(seed)
    w1 = _unit(rng.normal(size=3))
    n = _unit(np.cross(w1, rng.normal(size=3)))
    d1, d2 = np.deg2rad(rng.uniform(-30.0, 30.0, 2))
    w2 = np.cos(d1) * n + np.sin(d1) * w1
    m = _unit(np.cross(w2, rng.normal(size=3)))
    vl = np.cos(d2) * m + np.sin(d2) * w2
    pts = [_unit(rng.normal(size=3)) * 600.0 * rng.uniform() ** (1 / 3) for _ in range(3)]
    return Theodolite.from_axes(w1, pts[0], w2, pts[1], vl, pts[2], unit="mm", name="skew")


def _shell(rng: np.random.Generator, n: int, centre: np.ndarray, lo: float, hi: float) -> np.ndarray:
    """``n`` targets in random directions from ``centre`` at log-uniform distances ``lo..hi``."""
    d = rng.normal(size=(n, 3))
    d /= np.linalg.norm(d, axis=1)[:, None]
    return centre + d * np.exp(rng.uniform(np.log(lo), np.log(hi), n))[:, None]


def _beam_targets(theo: Theodolite, n: int, seed: int, theta2_deg: tuple[float, float]) -> np.ndarray:
    """Targets on the beam at random poses (theta2 in ``theta2_deg``), 0.5 to 100 m away."""
    rng = np.random.default_rng(seed)
    th = np.stack([rng.uniform(-np.pi, np.pi, n), np.deg2rad(rng.uniform(*theta2_deg, n))], axis=1)
    P, V = theo.forward(th)
    return P + np.exp(rng.uniform(np.log(500.0), np.log(1e5), n))[:, None] * V


def _rows(theo: Theodolite, T: np.ndarray, threads: int | None) -> dict[str, np.ndarray]:
    return drivers.aim_all_numba(kernel_params(theo), T, None, RESIDUAL_TOL, SINGULAR_TOL, threads=threads)


def _assert_same_rows(a: dict[str, np.ndarray], b: dict[str, np.ndarray]) -> None:
    assert a.keys() == b.keys()
    for name in a:
        assert a[name].dtype == b[name].dtype, name
        assert np.array_equal(a[name], b[name], equal_nan=True), name


def _serial(theo: Theodolite, T: np.ndarray) -> dict[str, np.ndarray]:
    return drivers.aim_all_serial_numba(kernel_params(theo), T, None, RESIDUAL_TOL, SINGULAR_TOL)


@pytest.fixture
def calls(monkeypatch):
    """What the parallel path did: ``parts`` (targets left per part), ``moves`` ((src, dst, rows) of each move)."""
    seen: dict[str, list] = {"parts": [], "moves": []}
    parts, move = drivers.all_parts, drivers.move_rows

    def parts_spy(*args):
        parts(*args)
        bounds, done = args[6], args[8]
        seen["parts"].append((bounds[1:] - done[0]).tolist())

    def move_spy(src, dst, n, *cols):
        seen["moves"].append((src, dst, n))
        move(src, dst, n, *cols)

    monkeypatch.setattr(drivers, "all_parts", parts_spy)
    monkeypatch.setattr(drivers, "move_rows", move_spy)
    return seen


def _mixed(theo: Theodolite, seed: int, n: int) -> np.ndarray:
    """Targets of every kind, shuffled: shells near and far, on the vertical axis, the centre."""
    rng = np.random.default_rng(seed)
    w, p = theo.vertical.direction, theo.vertical.point
    T = np.concatenate(
        [
            _shell(rng, n, p, 100.0, 2000.0),
            _shell(rng, n // 4, p, 20.0, 1e6),
            p + np.outer(rng.uniform(-3000.0, 3000.0, 40), w),  # on the vertical axis
            p[None],
        ]
    )
    return T[rng.permutation(T.shape[0])]


def test_skewed_instrument_every_kind_of_target_same_rows_on_every_thread_count(calls):
    theo = _skewed(2)  # near targets of this one have 1 to 4 front solutions
    T = _mixed(theo, 5, 3 * PAR_CHUNK)
    one = _serial(theo, T)
    per = np.bincount(one["index"], minlength=T.shape[0])
    assert {1, 2, 3, 4} <= set(per.tolist())  # the kinds this test is about are there
    codes = set(one["code"].tolist())
    assert {OK_CODE, SINGULAR_CODE, UNREACHABLE_CODE} <= codes
    assert not np.all(one["n_front"][one["code"] == OK_CODE] == 2)  # general path rows too
    for threads in (1, 2, None):
        _assert_same_rows(one, _rows(theo, T, threads))
    assert len(calls["parts"]) >= 2  # the parallel kernel ran (threads 2 and None)


def _kinds(theo: Theodolite, seed: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Targets of ``theo`` with 3 or more rows each, with two, and with one (no front solution)."""
    rng = np.random.default_rng(seed)
    pool = _shell(rng, 4000, theo.vertical.point, 100.0, 2000.0)
    per = np.bincount(_serial(theo, pool)["index"], minlength=pool.shape[0])
    out = pool[per >= 3], pool[per == 2], pool[per == 1]
    assert min(x.shape[0] for x in out) >= 100
    return out


def test_rows_outgrowing_the_first_allocation_same_rows(calls, monkeypatch):
    theo = _skewed(2)
    many, _, _ = _kinds(theo, 7)
    rng = np.random.default_rng(8)
    T = many[rng.integers(0, many.shape[0], 3 * PAR_CHUNK + 11)]  # > 2 rows per target: the rows grow
    one = _serial(theo, T)
    assert one["index"].size > 2 * T.shape[0] + 16
    for chunk in (PAR_CHUNK, 100):  # the targets a part leaves run in parallel again, down to 100 at once
        monkeypatch.setattr(drivers, "PAR_CHUNK", chunk)
        calls["parts"].clear()
        _assert_same_rows(one, _rows(theo, T, 2))
        assert all(left > 0 for left in calls["parts"][0])  # both parts ran out of rows
        # what they left: serially (fewer than a chunk), or in parallel again (and again)
        assert len(calls["parts"]) == 1 if chunk == PAR_CHUNK else len(calls["parts"]) >= 3


@pytest.mark.parametrize("first", ["many", "single"])
def test_rows_moved_up_or_down_in_place(calls, first):
    # the first part with 3+ rows a target runs out of rows (its last targets solved after, the
    # second part moved up), or with one row a target leaves a gap (the second part moved down)
    theo = _skewed(2)
    many, two, one_row = _kinds(theo, 9)
    rng = np.random.default_rng(10)
    n = 2 * PAR_CHUNK + 301
    full = np.stack([many[rng.integers(0, many.shape[0], n)], two[rng.integers(0, two.shape[0], n)]], 1)
    a, b = full.reshape(-1, 3)[: n // 2], one_row[rng.integers(0, one_row.shape[0], n - n // 2)]
    T = np.concatenate([a, b] if first == "many" else [b, a])
    one = _serial(theo, T)
    assert one["index"].size <= 2 * n  # every row fits the first allocation
    _assert_same_rows(one, _rows(theo, T, 2))
    (moved,) = calls["moves"]
    if first == "many":
        assert calls["parts"][0][0] > 0  # the first part ran out of rows
        assert moved[1] > moved[0]
    else:
        assert calls["parts"][0][0] == 0  # the first part left a gap
        assert moved[1] < moved[0]


def test_paper_instrument_random_and_near_zenith_same_rows(calls):
    paper = Theodolite.paper()
    for theta2 in ((5.0, 175.0), (0.5, 5.0), (-3.0, 3.0)):
        T = _beam_targets(paper, 2 * PAR_CHUNK + 2049, 11, theta2)
        one = _serial(paper, T)
        assert one["index"].size == 2 * T.shape[0]
        _assert_same_rows(one, _rows(paper, T, 2))
    assert len(calls["parts"]) == 3
    assert calls["moves"] == []  # two rows a target: the parts join as written


def test_api_rows_equal_on_one_and_two_threads(paper):
    T = _mixed(paper, 3, PAR_CHUNK + 500)
    a = paper.aim(T, face="all", threads=1)
    b = paper.aim(T, face="all", threads=2)
    for name in RESULT_ARRAYS:
        assert np.array_equal(getattr(a, name), getattr(b, name)), name
    assert np.array_equal(a.pointing_error, b.pointing_error)
    assert a.extra.keys() == b.extra.keys()
    for key in a.extra:
        assert np.array_equal(a.extra[key], b.extra[key]), key
    assert set(np.unique(a.status)) >= {"ok", "unreachable"}


def test_small_inputs_and_one_thread_run_the_serial_pass(calls, paper):
    T = _beam_targets(paper, PAR_CHUNK + 1, 4, (5.0, 175.0))
    small = paper.aim(T[:PAR_CHUNK], face="all", threads=2)
    paper.aim(T, face="all", threads=1)
    assert calls["parts"] == []  # at most one chunk, or one thread: the serial pass only
    big = paper.aim(T, face="all", threads=2)
    assert len(calls["parts"]) == 1
    assert np.array_equal(big.theta[: len(small)], small.theta)


def test_wrong_constants_refused_before_any_thread_runs():
    T = np.ones((PAR_CHUNK + 1, 3))
    with pytest.raises(ValueError, match="packed constants"):
        drivers.aim_all_numba(np.zeros(3), T, None, RESIDUAL_TOL, SINGULAR_TOL, threads=2)


def test_status_names_on_threads_are_numpys_take():
    from ntheo_pin.solve.exact import STATUS_NAMES

    code = np.random.default_rng(12).integers(0, STATUS_NAMES.size, 3 * PAR_CHUNK + 5)
    for threads in (1, 2, None):
        got = drivers.status_names(code, STATUS_NAMES, threads)
        assert got.dtype == STATUS_NAMES.dtype
        assert np.array_equal(got, STATUS_NAMES[code])
    assert drivers.status_names(code[:7], STATUS_NAMES, 2).tolist() == [STATUS_NAMES[c] for c in code[:7]]
