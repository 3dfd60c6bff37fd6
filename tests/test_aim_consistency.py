"""Cross-method consistency and degenerate targets (exact vs linear, laser point, huge input)."""

from __future__ import annotations

import numpy as np
import pytest
from helpers import random_instrument

from ntheo_pin import SolverError
from ntheo_pin.core.kinematics import wrap_angle


def _own_check(theo, theta, T):
    """Range and perpendicular miss from a direct construction (rotation matrices)."""

    def rot(w, t):
        W = np.array([[0, -w[2], w[1]], [w[2], 0, -w[0]], [-w[1], w[0], 0]])
        return np.eye(3) + np.sin(t) * W + (1 - np.cos(t)) * W @ W

    out = []
    for (t1, t2), x in zip(theta, T, strict=True):
        R1, R2 = rot(theo.vertical.direction, t1), rot(theo.horizontal.direction, t2)
        p = (
            R1 @ (R2 @ (theo.laser.point - theo.horizontal.point) + theo.horizontal.point - theo.vertical.point)
            + theo.vertical.point
        )
        v = R1 @ R2 @ theo.laser.direction
        d = x - p
        out.append((d @ v, np.linalg.norm(np.cross(d, v))))
    return np.array(out).reshape(-1, 2)


@pytest.mark.parametrize("method", ["exact", "linear"])
def test_target_at_a_laser_point_gets_no_degenerate_ok_row(paper, method):
    # targets placed on the moved laser point P(theta) of random poses: the range is 0 there,
    # so an `ok` row must be a genuine line (k well above rounding, residual <= 1e-9 k)
    rng = np.random.default_rng(11)
    for theo in (paper, random_instrument(rng, 10.0, 200.0)):
        th = np.stack([rng.uniform(-np.pi, np.pi, 60), rng.uniform(0.2, 2.9, 60)], axis=1)
        T, _ = theo.forward(th)
        res = theo.aim(T, face="all" if method == "exact" else 1, method=method)
        ok = res.status == "ok"
        if ok.any():
            kr = _own_check(theo, res.theta[ok], res.targets[ok])
            assert np.all(kr[:, 0] > 1e-9 * theo.size)
            assert np.all(kr[:, 1] <= 1e-9 * kr[:, 0])
        assert np.all(np.isfinite(res.theta))


def test_exact_and_linear_agree_wherever_both_are_ok():
    # strongly skewed random instruments, where one face can hold two solutions
    rng = np.random.default_rng(5)
    n_both = 0
    for _ in range(4):
        theo = random_instrument(rng, 10.0, 200.0)
        u = rng.normal(size=(3000, 3))
        u /= np.linalg.norm(u, axis=1)[:, None]
        T = u * np.exp(rng.uniform(np.log(50.0), np.log(1e6), 3000))[:, None]
        for face in (1, 2):
            ex = theo.aim(T, face=face, method="exact")
            li = theo.aim(T, face=face, method="linear")
            both = (ex.status == "ok") & (li.status == "ok")
            n_both += int(both.sum())
            d = np.abs(wrap_angle(ex.theta[both] - li.theta[both]))
            assert d.max(initial=0.0) <= 1e-12, d.max()
            # the linear method never claims `ok` where the exact solver finds no solution
            assert not np.any((li.status == "ok") & (ex.status != "ok"))
    assert n_both > 20000


def test_absurd_target_coordinates_are_refused(paper):
    with pytest.raises(SolverError, match="out of range"):
        paper.aim([[1e300, 2e300, -1e300]])
