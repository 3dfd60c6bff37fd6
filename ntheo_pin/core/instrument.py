"""Instrument description: the three axis lines of an N-theodolite.

An N-theodolite (section 2.1 of the paper) is described by three lines, each
a unit direction and a point, in one base frame at the home pose (theta = 0):

* vertical rotation axis ``(V1, P1)``, turned by theta1,
* horizontal rotation axis ``(V2, P2)``, carried by the vertical one, turned by theta2,
* laser axis ``(VL, PL)``, carried by both.

Lengths are in the instrument's ``unit`` (``"mm"`` or ``"m"``), which also
applies to target and output coordinates used with the instrument; angles are
radians.  Directions are normalised on load.

JSON format (one file per instrument)::

    {"name": "paper-table1", "unit": "mm",
     "vertical_axis":   {"direction": [0, 1, 0], "point": [0, 0.081, 0]},
     "horizontal_axis": {"direction": [0.999999, 0, -0.000328], "point": [0, 0, 0]},
     "laser_axis":      {"direction": [0.004097, 0.999991, 0.000549],
                         "point": [-0.511, 0, -19.473]},
     "horizontal_limits": [-3.141592653589793, 3.141592653589793]}

``horizontal_limits`` (radians, optional): the range of theta2 (URDF joint
limits; aiming reports solutions outside it as ``out_of_limits``).

This module only describes and validates; reading and writing files, aiming
and URDF live in the layers above (:class:`ntheo_pin.Theodolite` adds them).
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from dataclasses import dataclass, replace
from typing import Any, TypeVar

import numpy as np

from ..errors import InstrumentError, line_of, short_repr
from .kinematics import aim_jacobian, forward, spatial_jacobian
from .units import UNITS

__all__ = ["Axis", "Instrument", "UNITS", "PARALLEL_TOL", "MAX_COORD", "MAX_NAME_LENGTH", "as_float", "name_problem"]

_I = TypeVar("_I", bound="Instrument")

#: Two axes closer than this angle [rad] to parallel are rejected.
PARALLEL_TOL = 1e-9

#: Largest accepted magnitude of a coordinate in an instrument file.
MAX_COORD = 1e12

_AXES = ("vertical_axis", "horizontal_axis", "laser_axis")
_TOP_KEYS = {"name", "unit", *_AXES, "horizontal_limits"}
_REQUIRED = {"name", "unit", *_AXES}
_AXIS_KEYS = {"direction", "point"}


@dataclass(frozen=True)
class Axis:
    """A line in space: unit ``direction`` (3,) and a ``point`` (3,) on it [instrument unit]."""

    direction: np.ndarray
    point: np.ndarray

    def __post_init__(self) -> None:
        # frozen means frozen: the arrays are copied and made read-only
        for name in ("direction", "point"):
            a = np.array(getattr(self, name), dtype=float)
            a.setflags(write=False)
            object.__setattr__(self, name, a)

    def moment(self) -> np.ndarray:
        """Plücker moment ``p x direction``, the ``v`` of the unit twist (eq. 2), shape (3,)."""
        return np.cross(self.point, self.direction)


#: Longest accepted instrument name [characters].
MAX_NAME_LENGTH = 200


def name_problem(name: Any) -> str | None:
    """What is wrong with a name (of an instrument, of a joint in --q0), or None.

    A name reaches XML (URDF), HTML (the viewer) and terminals: it must be a
    non-empty string of printable characters (no control character, no lone
    surrogate, no line separator), at most :data:`MAX_NAME_LENGTH` long.
    """
    if not isinstance(name, str) or not name:
        return "must be a non-empty string"
    for ch in name:
        if not ch.isprintable():
            return (
                f"must be printable text: character U+{ord(ch):04X} (a control character, "
                "a lone surrogate or a separator) is not allowed"
            )
    if len(name) > MAX_NAME_LENGTH:
        return f"longer than {MAX_NAME_LENGTH} characters"
    return None


def as_float(x: int | float) -> float:
    """``float(x)``, with an int too large for a float as infinity (no OverflowError)."""
    try:
        return float(x)
    except OverflowError:
        return math.inf if x > 0 else -math.inf


def _angle_between_lines(a: np.ndarray, b: np.ndarray) -> float:
    """Angle [rad] between two unit directions taken as unsigned lines, in [0, pi/2]."""
    s = np.linalg.norm(np.cross(a, b))
    c = abs(float(np.dot(a, b)))
    return math.atan2(s, c)


@dataclass(frozen=True)
class Instrument:
    """An N-theodolite's three axis lines at the home pose, in one base frame (validated).

    :class:`ntheo_pin.Theodolite` is this class with aiming, files and URDF.

    Attributes:
        name: Free-form instrument name.
        unit: Length unit of the points (``"mm"`` or ``"m"``).
        vertical: Vertical rotation axis (V1, P1), turned by theta1.
        horizontal: Horizontal rotation axis (V2, P2), turned by theta2.
        laser: Laser axis (VL, PL); the beam leaves along +VL.
        horizontal_limits: (lower, upper) limits of theta2 [rad], used for URDF.
    """

    name: str
    unit: str
    vertical: Axis
    horizontal: Axis
    laser: Axis
    horizontal_limits: tuple[float, float] = (-math.pi, math.pi)

    # ------------------------------------------------------------------ creation
    # complex by design: one check per field of the file format, each naming its field and line
    @classmethod
    def from_dict(  # noqa: C901
        cls: type[_I],
        data: Any,
        *,
        file: str | None = None,
        text: str | None = None,
    ) -> _I:
        # long: one located check per field of the file format
        """Build and validate an instrument from a parsed JSON object.

        Raises:
            InstrumentError: naming the field (and ``file``/line when given) for
                missing or unknown keys, bad vectors (not length 3, NaN, inf,
                zero direction), unknown unit, parallel axes.
        """

        def err(msg: str, path: list[str]) -> InstrumentError:
            return InstrumentError(msg, field=".".join(path) or None, file=file, line=line_of(text, path))

        if not isinstance(data, dict):
            raise err("the instrument must be a JSON object", [])
        unknown = sorted(set(data) - _TOP_KEYS)
        if unknown:
            raise err(f"unknown key(s) {unknown}; allowed: {sorted(_TOP_KEYS)}", [unknown[0]])
        missing = sorted(_REQUIRED - set(data))
        if missing:
            raise err(f"missing key(s) {missing}", [missing[0]])
        name = data["name"]
        problem = name_problem(name)
        if problem:
            raise err(problem, ["name"])
        unit = data["unit"]
        if not isinstance(unit, str) or unit not in UNITS:
            raise err(f"unknown unit {short_repr(unit)}; use one of {sorted(UNITS)}", ["unit"])

        def vec(value: Any, path: list[str]) -> np.ndarray:
            if not isinstance(value, (list, tuple)) or len(value) != 3:
                raise err("must be a list of 3 numbers", path)
            out = []
            for x in value:
                if isinstance(x, bool) or not isinstance(x, (int, float)):
                    raise err(f"element {short_repr(x)} is not a number", path)
                f = as_float(x)
                if not math.isfinite(f):
                    raise err("NaN or infinity is not allowed (or a number too large for a float)", path)
                if abs(f) > MAX_COORD:
                    raise err(f"{short_repr(x)} is out of range (|value| <= {MAX_COORD:g})", path)
                out.append(f)
            return np.array(out)

        axes = {}
        for key in _AXES:
            a = data[key]
            if not isinstance(a, dict):
                raise err("must be an object with 'direction' and 'point'", [key])
            unknown = sorted(set(a) - _AXIS_KEYS)
            if unknown:
                raise err(f"unknown key(s) {unknown}; allowed: {sorted(_AXIS_KEYS)}", [key, unknown[0]])
            missing = sorted(_AXIS_KEYS - set(a))
            if missing:
                raise err(f"missing key(s) {missing}", [key, missing[0]])
            d = vec(a["direction"], [key, "direction"])
            big = float(np.abs(d).max())
            if not big > 0.0:
                raise err("direction has zero length", [key, "direction"])
            n = float(np.linalg.norm(d))
            if not (1e-150 < n < 1e150):
                d = d / big  # rescale first: no overflow or underflow in the norm
                n = float(np.linalg.norm(d))
            p = vec(a["point"], [key, "point"])
            # keep an already-unit vector bit for bit, so JSON round trips are exact
            axes[key] = Axis(d if abs(n - 1.0) <= 4e-16 else d / n, p)

        limits = (-math.pi, math.pi)
        if "horizontal_limits" in data:
            lim = data["horizontal_limits"]
            path = ["horizontal_limits"]
            if (
                not isinstance(lim, (list, tuple))
                or len(lim) != 2
                or any(isinstance(x, bool) or not isinstance(x, (int, float)) for x in lim)
            ):
                raise err("must be [lower, upper] in radians", path)
            if not all(math.isfinite(as_float(x)) for x in lim) or not lim[0] < lim[1]:
                raise err("must be finite with lower < upper", path)
            limits = (as_float(lim[0]), as_float(lim[1]))

        theo = cls(
            name=name,
            unit=unit,
            vertical=axes["vertical_axis"],
            horizontal=axes["horizontal_axis"],
            laser=axes["laser_axis"],
            horizontal_limits=limits,
        )
        if _angle_between_lines(theo.vertical.direction, theo.horizontal.direction) < PARALLEL_TOL:
            raise err("vertical and horizontal axes are parallel", ["horizontal_axis", "direction"])
        if _angle_between_lines(theo.laser.direction, theo.horizontal.direction) < PARALLEL_TOL:
            raise err("laser axis is parallel to the horizontal axis", ["laser_axis", "direction"])
        return theo

    @classmethod
    def from_axes(
        cls: type[_I],
        v1: Iterable[float],
        p1: Iterable[float],
        v2: Iterable[float],
        p2: Iterable[float],
        vl: Iterable[float],
        pl: Iterable[float],
        *,
        unit: str = "mm",
        name: str = "custom",
        horizontal_limits: Iterable[float] | None = None,
    ) -> _I:
        """Build from direction/point arrays (directions normalised, validated as JSON input)."""
        data: dict[str, Any] = {
            "name": name,
            "unit": unit,
            "vertical_axis": {"direction": list(map(float, v1)), "point": list(map(float, p1))},
            "horizontal_axis": {"direction": list(map(float, v2)), "point": list(map(float, p2))},
            "laser_axis": {"direction": list(map(float, vl)), "point": list(map(float, pl))},
        }
        if horizontal_limits is not None:
            data["horizontal_limits"] = list(horizontal_limits)
        return cls.from_dict(data)

    # ------------------------------------------------------------------ output
    def to_dict(self) -> dict:
        """JSON-ready dict; floats keep round-trip precision."""

        def ax(a: Axis) -> dict:
            return {"direction": [float(x) for x in a.direction], "point": [float(x) for x in a.point]}

        out = {
            "name": self.name,
            "unit": self.unit,
            "vertical_axis": ax(self.vertical),
            "horizontal_axis": ax(self.horizontal),
            "laser_axis": ax(self.laser),
        }
        if self.horizontal_limits != (-math.pi, math.pi):
            out["horizontal_limits"] = [float(x) for x in self.horizontal_limits]
        return out

    # ------------------------------------------------------------------ helpers
    @property
    def metres_per_unit(self) -> float:
        """Length of one instrument unit in metres (1e-3 for mm)."""
        return UNITS[self.unit]

    @property
    def size(self) -> float:
        """Characteristic size of the instrument [instrument unit].

        The largest distance between the three axis points, floored at 1 mm, used
        to make tolerances relative.
        """
        pts = np.stack([self.vertical.point, self.horizontal.point, self.laser.point])
        d = np.linalg.norm(pts[:, None, :] - pts[None, :, :], axis=-1).max()
        return max(float(d), 1e-3 / self.metres_per_unit)

    def twists(self) -> np.ndarray:
        """Unit twists of the two rotation axes at home, ``[xi1, xi2]``, shape (2, 6) (eq. 2)."""
        return np.stack(
            [
                np.concatenate([self.vertical.direction, self.vertical.moment()]),
                np.concatenate([self.horizontal.direction, self.horizontal.moment()]),
            ]
        )

    def in_unit(self: _I, unit: str) -> _I:
        """The same instrument with points expressed in another unit (same class)."""
        if unit not in UNITS:
            raise InstrumentError(f"unknown unit {unit!r}", field="unit")
        f = self.metres_per_unit / UNITS[unit]
        return replace(
            self,
            unit=unit,
            vertical=Axis(self.vertical.direction, self.vertical.point * f),
            horizontal=Axis(self.horizontal.direction, self.horizontal.point * f),
            laser=Axis(self.laser.direction, self.laser.point * f),
        )

    def moved(self: _I, shift: np.ndarray) -> _I:
        """The same instrument with every axis point moved by ``shift`` (3,) [instrument unit].

        Directions, unit, name and limits are unchanged (same class).
        """
        d = np.asarray(shift, dtype=float)
        return replace(
            self,
            vertical=Axis(self.vertical.direction, self.vertical.point + d),
            horizontal=Axis(self.horizontal.direction, self.horizontal.point + d),
            laser=Axis(self.laser.direction, self.laser.point + d),
        )

    # ------------------------------------------------------------------ kinematics
    def forward(self, theta: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Moved laser line at angles ``theta`` (eqs. 9-10); see :func:`ntheo_pin.core.kinematics.forward`."""
        return forward(self, theta)

    def spatial_jacobian(self, theta: np.ndarray) -> np.ndarray:
        """Spatial Jacobian ``[xi1, Ad(exp(xi1 theta1)) xi2]`` (eq. 17), shape (..., 6, 2)."""
        return spatial_jacobian(self, theta)

    def aim_jacobian(self, theta: np.ndarray, targets: np.ndarray) -> np.ndarray:
        """Jacobian J of eq. 22 (``r0 = J dtheta``), shape (..., 3, 2)."""
        return aim_jacobian(self, theta, targets)
