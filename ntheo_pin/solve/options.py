"""The aiming contract: one validation of ``face``, ``method``, ``face_rule`` and ``verify``.

Both aiming forms, the instrument (:func:`ntheo_pin.solve.dispatch.aim`,
``Theodolite.aim``, :func:`~ntheo_pin.solve.exact.aim_exact`,
:func:`~ntheo_pin.solve.linear.aim_linear`) and the URDF chain
(``ChainAimer.aim``, ``look_at``), check their options here, so that the same
values are accepted or refused with the same :class:`~ntheo_pin.errors.SolverError`
message.

``face``
    1, 2 (the general face definition, :func:`ntheo_pin.core.kinematics.face_of`)
    or ``"all"`` (every front solution inside the limits; exact method only).
    Exactly these values: ``True``, ``1.0`` or ``numpy.int64(1)`` are refused.
``face_rule``
    ``"strict"``: every row is on the requested face, or it has no solution
    there (``unreachable``; ``out_of_limits`` when the face's solutions all lie
    outside the limits, the row then carrying the best in-limit pointing, face 0).
    ``"prefer"``: the requested face's in-limit solution, else the other face's
    (the row's ``face`` says which), else as ``"strict"``.  Ignored for
    ``face="all"``.  The instrument's default is ``"strict"``; the chain's is
    ``"prefer"`` (a robot head's limits often lie wholly on one face, as TIAGo's).
``method``
    ``"exact"`` (the default; ``None`` means it) or ``"linear"``.
``verify``
    Chain form only: ``"poe"`` or ``"pinocchio"``.
"""

from __future__ import annotations

from typing import cast

from ..core.types import Method
from ..errors import SolverError

__all__ = ["FACES", "METHODS", "FACE_RULES", "VERIFY", "check_aim_options", "check_face"]

#: Accepted ``face`` values.
FACES = (1, 2, "all")
#: Aiming methods; the first is the default.
METHODS = ("exact", "linear")
#: Accepted ``face_rule`` values.
FACE_RULES = ("strict", "prefer")
#: Accepted ``verify`` values of the chain form.
VERIFY = ("poe", "pinocchio")


def _choices(values: tuple) -> str:
    """``'a', 'b' or 'c'`` (reprs)."""
    words = [repr(v) for v in values]
    return ", ".join(words[:-1]) + " or " + words[-1]


def check_face(face: object, allowed: tuple = FACES) -> None:
    """Refuse a face not in ``allowed`` (of :data:`FACES`); ``True`` and ``1.0`` are not faces.

    Raises:
        SolverError: ``face must be 1, 2 or 'all', got ...``.
    """
    if type(face) not in (int, str) or face not in allowed:
        raise SolverError(f"face must be {_choices(allowed)}, got {face!r}")


def check_aim_options(
    face: object, method: object = None, face_rule: object = "strict", verify: object = None
) -> Method:
    """Validate the options of an aim (module docstring) and return the method (None: "exact").

    Checked in this order: face, method, ``face="all"`` with the linear method,
    face_rule, verify (None: not checked; the instrument form has no verify).

    Raises:
        SolverError: the first bad option, with the message both forms give.
    """
    check_face(face)
    if method is None:
        method = METHODS[0]
    if type(method) is not str or method not in METHODS:
        raise SolverError(f"unknown method {method!r}; use {_choices(METHODS)}")
    if face == "all" and method != "exact":
        raise SolverError("face='all' needs method='exact'")
    if type(face_rule) is not str or face_rule not in FACE_RULES:
        raise SolverError(f"unknown face_rule {face_rule!r}; use {_choices(FACE_RULES)}")
    if verify is not None and (type(verify) is not str or verify not in VERIFY):
        raise SolverError(f"unknown verify {verify!r}; use {_choices(VERIFY)}")
    return cast(Method, method)
