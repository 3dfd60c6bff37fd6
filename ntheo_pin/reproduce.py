"""The paper's Table 2 simulation (section 4).

Poses theta1 = 0..350 deg and theta2 = 10..170 deg in 10 deg steps; at each
pose, targets on the beam at 2, 4, 6, 8 and 10 m from the moved laser point
(``T = P + k V``, eq. 11); aim at each target and compare the computed angles
with the generating ones.  Errors in mrad (theta1 compared modulo 2 pi).
"""

from __future__ import annotations

import numpy as np

from .kinematics import wrap_angle

__all__ = ["PAPER_TABLE2", "table2_grid", "table2_errors"]

#: The paper's Table 2 [mrad].
PAPER_TABLE2 = {"theta1_mean": 1.68e-11, "theta2_mean": 8.18e-15,
                "theta1_rmse": 5.95e-11, "theta2_rmse": 3.32e-11}

TABLE2_RANGES_M = (2.0, 4.0, 6.0, 8.0, 10.0)


def table2_grid(theo) -> tuple[np.ndarray, np.ndarray]:
    """Targets and generating angles of the Table 2 grid.

    Returns:
        ``(targets (3060, 3) [instrument unit], theta (3060, 2) [rad])``.
    """
    t1 = np.deg2rad(np.arange(0.0, 360.0, 10.0))
    t2 = np.deg2rad(np.arange(10.0, 171.0, 10.0))
    T1, T2 = np.meshgrid(t1, t2, indexing="ij")
    th = np.stack([T1.ravel(), T2.ravel()], axis=1)
    P, V = theo.forward(th)
    k = np.asarray(TABLE2_RANGES_M) / theo.metres_per_unit
    targets = (P[:, None, :] + k[None, :, None] * V[:, None, :]).reshape(-1, 3)
    return targets, np.repeat(th, len(k), axis=0)


def table2_errors(theo, method: str = "linear") -> dict:
    """Angle errors on the Table 2 grid [mrad].

    Returns:
        Dict with ``theta{1,2}_mean`` (signed), ``theta{1,2}_mean_abs``,
        ``theta{1,2}_rmse``, ``max_abs``, ``n``, ``ok``, ``max_iterations``.
    """
    targets, th = table2_grid(theo)
    res = theo.aim(targets, face=1, method=method)
    e = wrap_angle(res.theta - th) * 1e3
    out = {"n": int(len(th)), "ok": int(np.count_nonzero(res.status == "ok")),
           "max_iterations": int(res.iterations.max()),
           "max_abs": float(np.abs(e).max())}
    for i in (0, 1):
        out[f"theta{i + 1}_mean"] = float(e[:, i].mean())
        out[f"theta{i + 1}_mean_abs"] = float(np.abs(e[:, i]).mean())
        out[f"theta{i + 1}_rmse"] = float(np.sqrt((e[:, i] ** 2).mean()))
    return out
