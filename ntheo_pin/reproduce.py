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


def table2_errors(theo, method: str | None = None) -> dict:
    """Angle errors on the Table 2 grid [mrad].

    Each target is aimed on the face of its generating pose
    (:func:`ntheo_pin.aiming.face_of`; face 1 for every pose of the paper's
    instrument), so the comparison is on the same solution branch.

    Returns:
        Dict with ``theta{1,2}_mean`` (signed), ``theta{1,2}_mean_abs``,
        ``theta{1,2}_rmse``, ``max_abs``, ``n``, ``ok``, ``max_iterations`` and
        ``other_solution``: rows that reached the target by another solution of
        the same face (left out of the statistics).
    """
    from .aiming import face_of
    targets, th = table2_grid(theo)
    faces = face_of(theo, th)
    theta = np.zeros_like(th)
    ok = np.zeros(len(th), dtype=bool)
    iterations = np.zeros(len(th), dtype=np.int64)
    for f in (1, 2):
        rows = np.flatnonzero(faces == f)
        if rows.size:
            r = theo.aim(targets[rows], face=f, method=method)
            theta[rows], ok[rows], iterations[rows] = r.theta, r.status == "ok", r.iterations
    e = wrap_angle(theta - th) * 1e3
    # A pose near the face boundary can share its target with another solution
    # on the same face (never on the paper's grid): such a row is a valid aim,
    # just not the generating pose; count it apart instead of as an error.
    P, V = theo.forward(theta)
    D = targets - P
    k = np.einsum("ij,ij->i", D, V)
    valid = ok & (k > 0) & (np.linalg.norm(np.cross(D, V), axis=1) <= 1e-9 * np.maximum(k, theo.size))
    other = valid & (np.abs(e).max(axis=1) > 1e-3)      # > 1 urad from the generating pose
    e = e[~other]
    out = {"n": int(len(th)), "ok": int(np.count_nonzero(ok)),
           "other_solution": int(np.count_nonzero(other)),
           "max_iterations": int(iterations.max()),
           "max_abs": float(np.abs(e).max()) if e.size else 0.0}
    for i in (0, 1):
        out[f"theta{i + 1}_mean"] = float(e[:, i].mean())
        out[f"theta{i + 1}_mean_abs"] = float(np.abs(e[:, i]).mean())
        out[f"theta{i + 1}_rmse"] = float(np.sqrt((e[:, i] ** 2).mean()))
    return out
