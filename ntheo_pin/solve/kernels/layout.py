"""The kernels' data layout and constants, without numba.

The packed instrument constants, the solver's tolerances (each with its reason) and the integer
codes.

Imported by the compiled kernels (their values are compiled in) and by the numpy
code of :mod:`ntheo_pin.solve` (which must not import numba for it).

Packed instrument constants ``prm`` (float64, :data:`PRM_SIZE`), built by
:func:`ntheo_pin.solve.exact.kernel_params` and
:func:`ntheo_pin.solve.lines.line_params` for the instrument centred by
:func:`ntheo_pin.solve.result.centred` (frame: base frame translated to the
centre; instrument unit):

========================  =====  =================================================
name                      index  value
========================  =====  =================================================
``P_W1``                  0:3    w1, unit direction of the vertical (pan) axis
``P_P1``                  3:6    p1, a point of it
``P_W2``                  6:9    w2, unit direction of the horizontal (tilt) axis
``P_P2``                  9:12   p2, a point of it
``P_VL``                  12:15  VL, unit direction of the laser at home
``P_PL``                  15:18  PL, its point
``P_SIZE``                18     the characteristic size (scale of the tolerances)
``P_C``                   19     ``c = w2.VL``
``P_H0``                  20     ``h0 = w2.y0``, ``y0 = PL - P2``
``P_B``                   21     ``b = y0.VL``
``P_CENTRE``              22:25  C, the centre of the orthogonal estimate (eq. 14)
``P_N12``                 25:28  ``w1 x w2``
``P_C12``                 28     ``w1.w2``
``P_N12_SQ``              29     ``|w1 x w2|^2``
``P_FACE_A``, ``P_FACE_B``  30, 31  unit face coefficients (face 1 <=> ``A X + B Y > 0``
                                 for ``theta2 = atan2(Y, X)``)
``P_Y0_LEN``              32     ``|y0|``
``P_SN``                  33     ``sn = |w1 x w2|``
``P_NN``                  34:37  ``nn = (w1 x w2) / sn``
``P_E2``                  37:40  ``nn x w1`` (with w1 and nn an orthonormal basis)
========================  =====  =================================================

A vector's components are ``prm[P_W1]``, ``prm[P_W1 + 1]``, ``prm[P_W1 + 2]``.
"""

from __future__ import annotations

import math

import numpy as np

from ..result import STATUSES

__all__ = [
    "P_W1",
    "P_P1",
    "P_W2",
    "P_P2",
    "P_VL",
    "P_PL",
    "P_SIZE",
    "P_C",
    "P_H0",
    "P_B",
    "P_CENTRE",
    "P_N12",
    "P_C12",
    "P_N12_SQ",
    "P_FACE_A",
    "P_FACE_B",
    "P_Y0_LEN",
    "P_SN",
    "P_NN",
    "P_E2",
    "PRM_SIZE",
    "VEC",
    "AMBIGUOUS",
    "DEDUP_TOL",
    "CIRCLE_TOL",
    "CT_LO",
    "CT_HI",
    "NEWTON_TOL",
    "NEWTON_MAX",
    "FAST_STEP",
    "FAST_COS_MAX",
    "FRONT_COS_MAX",
    "EPS",
    "LEAD_TINY",
    "NEAR_REAL",
    "SQRT_FLOOR",
    "QUARTIC_ZERO",
    "SERIES_STEP",
    "ARC_SLACK",
    "WIDE_START",
    "Q_SLACK",
    "POLY_STEP",
    "BIQUADRATIC",
    "ROOT_POLISHED",
    "ROOT_ERROR",
    "ROOTS_APART",
    "FACE_CLEAR_SQ",
    "SIZE_ROUNDING",
    "RANGE_ROUNDING",
    "Q_POSITIVE",
    "HM_ROUNDING",
    "SHRINK",
    "OTHER_STEP",
    "OTHER_NEWTON_TOL",
    "LIP_SLACK",
    "PHI_ROUNDING",
    "FACE_ROUNDING",
    "PICK_MARGIN",
    "PICK_SLACK",
    "HALF_ANGLE_MIN",
    "OK_CODE",
    "UNREACHABLE_CODE",
    "SINGULAR_CODE",
    "NOT_CONVERGED_CODE",
    "OUT_OF_LIMITS_CODE",
    "FACE_NONE",
    "FACE_1",
    "FACE_2",
    "CASE_NONE",
    "CASE_CERTIFIED",
    "CASE_TWO_BRANCH",
    "CASE_REFINED",
    "HINT_ALL",
    "HINT_COUNT",
    "SIDE_UNPROVED",
    "SIDE_OTHER",
    "SIDE_SAME",
    "TURN_0",
    "TURN_PI",
    "TURN_HALF_PI",
    "TURN_MINUS_HALF_PI",
    "SLOTS",
    "PAR_CHUNK",
    "OTHER_FACE_PREF",
    "accepted",
]

# --------------------------------------------------------------------------- prm layout
#: Length of a 3-vector in ``prm``.
VEC = 3
P_W1 = 0
P_P1 = P_W1 + VEC
P_W2 = P_P1 + VEC
P_P2 = P_W2 + VEC
P_VL = P_P2 + VEC
P_PL = P_VL + VEC
P_SIZE = P_PL + VEC
P_C = P_SIZE + 1
P_H0 = P_C + 1
P_B = P_H0 + 1
P_CENTRE = P_B + 1
P_N12 = P_CENTRE + VEC
P_C12 = P_N12 + VEC
P_N12_SQ = P_C12 + 1
P_FACE_A = P_N12_SQ + 1
P_FACE_B = P_FACE_A + 1
P_Y0_LEN = P_FACE_B + 1
P_SN = P_Y0_LEN + 1
P_NN = P_SN + 1
P_E2 = P_NN + VEC
#: Length of the packed instrument constants; the entry points refuse any other (the
#: kernels do not check their indices).
PRM_SIZE = P_E2 + VEC

# --------------------------------------------------------------------------- tolerances
#: Branch ambiguity threshold (relative): polish on both branches below it.
AMBIGUOUS = 1e-6
#: Two solutions whose angles agree to this [rad] are one.
DEDUP_TOL = 1e-8
#: Quartic roots with |log|z|| above this are not near a real angle.
CIRCLE_TOL = 0.25
#: ``|z|^2`` bounds of a quartic root near the unit circle (:data:`CIRCLE_TOL`).
CT_LO, CT_HI = math.exp(-2.0 * CIRCLE_TOL), math.exp(2.0 * CIRCLE_TOL)
#: Newton: stop when the step is below this [rad] (a few ulps of pi); iteration cap.
NEWTON_TOL = 2e-15
NEWTON_MAX = 30
#: Fast path: stop Newton after a step below this [rad] (certified quadratic regime).
FAST_STEP = 1e-9
#: Fast path only where |cos(tau)| stays below this on the root arcs (two-branch case).
FAST_COS_MAX = 0.99
#: ... and below this in the usual case (certificates.front_cert: smin >= 0.014).
FRONT_COS_MAX = 0.9999
#: Unit roundoff of float64.
EPS = 2.0**-52
#: The quartic path's leading coefficient rho^2 / 2 below this fraction of F's other
#: coefficients (nearly parallel axes): the quartic in z, divided by rho^2, loses its roots
#: on the unit circle (Ferrari lost roots up to ~3e-5 in a review sweep), so F's first-degree
#: part gives Newton's starts instead (roots.degree1_starts).
LEAD_TINY = 1e-4
#: The counted paths give no answer where the quartic's complex pair ``x +- i y`` (in the
#: turned half-angle variable) has ``y < NEAR_REAL (1 + x^2)``: a target that near the edge of
#: the reachable region may have lines within the residual tolerance (the quartic path's).
NEAR_REAL = 1e-3
#: Floor of a non-negative quantity under a square root that divides (Q in Newton's step)
#: or of a denominator: clipped at 0 it would divide by zero, and any positive floor far
#: below the squares of lengths in use gives the same result.
SQRT_FLOOR = 1e-300
#: Complex Ferrari: the resolvent's square root below this is zero (a biquadratic).
QUARTIC_ZERO = 1e-300
#: Newton steps below this [rad] turn (cos, sin) by a short series instead of cos and sin
#: (its error ~ d^7 / 5040 below an ulp).
SERIES_STEP = 1e-3
#: Slack [in cos tau] of a certified root's interval: rounding of the interval's ends.
ARC_SLACK = 1e-9
#: An interval of cos tau wider than this gets one Newton step in x = cos tau before
#: the steps in tau (certificates.branch_root).
WIDE_START = 1e-7
#: Each bound of Q on a refined arc is moved out by this fraction of the largest Q (rounding).
Q_SLACK = 1e-12
#: Polynomial Newton: stop one step after a step below this times ``1 + |t|``.
POLY_STEP = 1e-8
#: Real Ferrari: ``2 m - p`` below this fraction of ``|p| + |m|`` is zero (a biquadratic).
BIQUADRATIC = 1e-12
#: A counted root whose last quartic step was below this times ``1 + |t|`` ...
ROOT_POLISHED = 1e-9
#: ... and whose error bound (coefficient errors and rounding over ``|P'|``, in tau) is
#: below this [rad] (twice the tau of t: ``5e-14 (1 + t^2)`` in t) is taken as it is; else
#: Newton on the unsquared branch equation polishes it.
ROOT_ERROR = 5e-14
#: Counted roots must be pairwise farther apart than this (squared chord of (cos, sin) tau,
#: 1e-6 rad): then they are distinct roots, each within ~1e-13 rad of its own.
ROOTS_APART = 1e-12
#: A line is clearly off the face boundary when ``(A X + B Y)^2 > FACE_CLEAR_SQ |(X, Y)|^2``
#: (the face value beyond 1e-9 of its scale).
FACE_CLEAR_SQ = 1e-18
#: A range |s| beyond this times the size ...
SIZE_ROUNDING = 1e-9
#: ... plus this times ``sqrt(max Q)`` (the rounding of ``s = -b + sigma sqrt(Q)``) is not
#: a rounded zero (the laser point itself).
RANGE_ROUNDING = 1e-12
#: At a counted root Q must exceed this fraction of its largest value: a root of F, not of
#: the clipped square root.
Q_POSITIVE = 1e-12
#: Rounding of the certified interval's ends, added to its largest |cos tau|.
HM_ROUNDING = 2e-9
#: Relative shrink of a proved lower bound (or a tolerance) against rounding: a tie is
#: "not proved".
SHRINK = 1e-9
#: Newton from the pose's mirror image stops on a step below this [rad] (other_face).
OTHER_STEP = 1e-15
#: Newton on the other front root (face selection of the proof) stops below this [rad].
OTHER_NEWTON_TOL = 1e-12
#: Relative slack of the line-speed bound (its rounding).
LIP_SLACK = 1e-6
#: Rounding of the branch function phi, relative to the size of its terms.
PHI_ROUNDING = 1e-13
#: Rounding of a face value ``A X + B Y``, relative to ``|x| |y|``.
FACE_ROUNDING = 1e-12
#: Face selection's squared angle distance of a pose within ``tol`` of its root in each
#: angle is off by less than ``4 pi tol + 2 tol^2 < PICK_MARGIN tol`` (tol < pi / 2): the
#: other solution must be farther from the estimate by more than that to prove the choice.
PICK_MARGIN = 13.0
#: Absolute slack added to that margin (rounding of the squared distances).
PICK_SLACK = 1e-9
#: The half-angle variable ``t = sin / (1 + cos)`` is used only where ``1 + cos`` exceeds this.
HALF_ANGLE_MIN = 1e-6

# --------------------------------------------------------------------------- codes
#: Status codes of the kernels: indices into :data:`~ntheo_pin.solve.result.STATUSES`.
OK_CODE = STATUSES.index("ok")
UNREACHABLE_CODE = STATUSES.index("unreachable")
SINGULAR_CODE = STATUSES.index("singular")
NOT_CONVERGED_CODE = STATUSES.index("not_converged")
OUT_OF_LIMITS_CODE = STATUSES.index("out_of_limits")

#: Faces of a line: on the boundary plane (0), face 1, face 2.
FACE_NONE, FACE_1, FACE_2 = 0, 1, 2

#: Cases of the usual certificate (certificates.front_cert): none (the quartic path);
#: certified; ``Qmin > 0`` but sigma = -1 lines may be in front (the two-branch
#: certificate); certified on refined arcs.
CASE_NONE, CASE_CERTIFIED, CASE_TWO_BRANCH, CASE_REFINED = 0, 1, 2, 3

#: Hints from the fused fast path to the general path: try every path (-1), or count the
#: lines at once (0: no certificate, or its roots failed).
HINT_ALL, HINT_COUNT = -1, 0

#: Which face a root is proved on (other_face): not proved, the other face, the same face.
SIDE_UNPROVED, SIDE_OTHER, SIDE_SAME = 0, 1, 2

#: Quarter turns ``tau0`` of the counted quartic (roots.line_count): 0, pi, pi / 2, -pi / 2.
TURN_0, TURN_PI, TURN_HALF_PI, TURN_MINUS_HALF_PI = 0, 1, 2, 3

#: Candidate slots per target on the quartic path: 4 roots, each on one or both branches.
SLOTS = 8

#: Targets per parallel task.  Fixed, so that every target is solved by the same
#: code whatever the number of threads: results are bit-identical for any count.
PAR_CHUNK = 2048

#: Selection cost of a candidate off the requested face [rad] (in-limit aiming of
#: :mod:`ntheo_pin.solve.lines`): above any sum of two wrapped angle distances (2 pi), so a
#: face's in-limit solution always wins over the other face's.
OTHER_FACE_PREF = 100.0


def accepted(res: float | np.ndarray, k: float | np.ndarray, tol: float, size: float) -> bool | np.bool_ | np.ndarray:
    """The line-acceptance test: the target is on the line at range ``k`` with residual ``res``.

    ``res <= tol max(|k|, size)`` (the target's distance from the line, relative to the
    range or the instrument's size) and ``|k| > tol size`` (not at the laser point itself,
    where every line passes).  Scalars or numpy arrays (element-wise); compiled for the
    kernels as :func:`ntheo_pin.solve.kernels.geometry.accepted`.  NaN: not accepted.
    """
    a = np.abs(k)
    return (res <= tol * np.maximum(a, size)) & (a > tol * size)
