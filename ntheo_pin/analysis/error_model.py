"""Error model of the accuracy simulation: error sources, figures, distributions, JSON format.

The error sources are those of the paper's experiment (section 5):

``turntable``
    angle reading/positioning error of each axis (ALIO gimbal: +-3" accuracy).
``tracker``
    error of the laser-tracker coordinates of a point, ``a + b d`` with d the
    distance [m] from the instrument centre (the point of the horizontal axis
    nearest the vertical axis: the tracker is taken to stand at the instrument,
    the model has no tracker station), never from the base origin, so a shifted
    base frame changes nothing (AT960-LR: +-(7.5 um + 3 um/m)), per coordinate
    of the instrument frame (:func:`ntheo_pin.analysis.accuracy.instrument_frame`).
``psd``
    error of the laser-spot centroid on the PSD target, ``a + b k`` with k the
    beam range [m], per coordinate (only in the experiment: it measures the spot).
``vertical_axis``, ``horizontal_axis``, ``laser_axis``
    calibration error of each axis line: direction error [urad] and position
    error [um], each as two components perpendicular to the nominal axis (the
    components along the line do not change the line).

Distributions: ``"uniform"`` takes the value as a half-width ``a`` (sigma =
a / sqrt(3), the GUM rectangular rule for a +-a bound), ``"gaussian"`` takes it
as the standard deviation.

Figures are stored in the units of the file (um, urad, arcsec); the sigma
methods of :class:`ErrorModel` convert them to rad, m or the instrument unit.
The propagation of these errors lives in :mod:`ntheo_pin.analysis.accuracy`.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from ..core.instrument import as_float
from ..core.units import ARCSEC
from ..errors import ErrorModelError, line_of, short_repr
from ..files.jsonfile import read_data_json, read_json

__all__ = [
    "ARCSEC",
    "SOURCES",
    "AXIS_SOURCES",
    "DISTRIBUTIONS",
    "ErrorModelError",
    "ErrorModel",
    "draw",
]

#: Error sources, in budget order.
AXIS_SOURCES = ("vertical_axis", "horizontal_axis", "laser_axis")
SOURCES = ("turntable", "tracker", "psd") + AXIS_SOURCES

#: Allowed distributions and their sigma per unit value.
DISTRIBUTIONS = {"uniform": 1.0 / math.sqrt(3.0), "gaussian": 1.0}


_SECTION_KEYS = {
    "turntable": {"distribution", "theta1_arcsec", "theta2_arcsec"},
    "tracker": {"distribution", "a_um", "b_um_per_m"},
    "psd": {"distribution", "a_um", "b_um_per_m"},
    "axes": {"distribution", *AXIS_SOURCES},
}
_AXIS_KEYS = {"direction_urad", "point_um"}
_TOP_KEYS = {"comment", *_SECTION_KEYS}


@dataclass(frozen=True)
class ErrorModel:
    """Error figures of the instrument, the tracker, the PSD and the axis calibration.

    Values are half-widths for ``"uniform"`` and standard deviations for
    ``"gaussian"`` (see the module docstring); all are >= 0.

    Attributes:
        turntable_arcsec: ``(theta1, theta2)`` angle error ["].
        turntable_distribution: ``"uniform"`` or ``"gaussian"``.
        tracker_a_um, tracker_b_um_per_m: tracker point error ``a + b d`` per
            coordinate [um], d = distance of the point from the instrument centre [m].
        tracker_distribution: distribution of each coordinate error.
        psd_a_um, psd_b_um_per_m: spot centroid error ``a + b k`` per coordinate
            [um], k = beam range [m].
        psd_distribution: distribution of each coordinate error.
        axis_direction_urad: ``(vertical, horizontal, laser)`` direction error of
            each perpendicular component [urad].
        axis_point_um: ``(vertical, horizontal, laser)`` line position error of
            each perpendicular component [um].
        axes_distribution: distribution of the axis-parameter errors.
        comment: free text.
    """

    turntable_arcsec: tuple[float, float] = (0.0, 0.0)
    turntable_distribution: str = "uniform"
    tracker_a_um: float = 0.0
    tracker_b_um_per_m: float = 0.0
    tracker_distribution: str = "uniform"
    psd_a_um: float = 0.0
    psd_b_um_per_m: float = 0.0
    psd_distribution: str = "uniform"
    axis_direction_urad: tuple[float, float, float] = (0.0, 0.0, 0.0)
    axis_point_um: tuple[float, float, float] = (0.0, 0.0, 0.0)
    axes_distribution: str = "gaussian"
    comment: str = ""

    # ------------------------------------------------------------------ creation
    # complex by design: one check per field of the file format, each naming its field and line
    @classmethod
    def from_dict(  # noqa: C901
        cls,
        data: Any,
        *,
        file: str | None = None,
        text: str | None = None,
    ) -> ErrorModel:
        """Build and validate an error model from a parsed JSON object.

        Every section (``turntable``, ``tracker``, ``psd``, ``axes``) and every
        number is optional (missing = 0).

        Raises:
            ErrorModelError: naming the field (and file/line) for unknown keys,
                values that are not numbers, negative or non-finite values, and
                unknown distributions.
        """

        def err(msg: str, path: list[str]) -> ErrorModelError:
            return ErrorModelError(msg, field=".".join(path) or None, file=file, line=line_of(text, path))

        def obj(value: Any, allowed: set, path: list[str]) -> dict:
            if not isinstance(value, dict):
                raise err("must be a JSON object", path)
            unknown = sorted(set(value) - allowed)
            if unknown:
                raise err(f"unknown key(s) {unknown}; allowed: {sorted(allowed)}", path + [unknown[0]])
            return value

        def num(section: dict, key: str, path: list[str]) -> float:
            if key not in section:
                return 0.0
            x = section[key]
            p = path + [key]
            if isinstance(x, bool) or not isinstance(x, (int, float)):
                raise err(f"must be a number, got {short_repr(x)}", p)
            f = as_float(x)
            if not math.isfinite(f):
                raise err("NaN or infinity is not allowed (or a number too large for a float)", p)
            if f < 0:
                raise err(f"must be >= 0 (a half-width or a standard deviation), got {f!r}", p)
            return f

        def dist(section: dict, default: str, path: list[str]) -> str:
            d = section.get("distribution", default)
            if not isinstance(d, str) or d not in DISTRIBUTIONS:
                raise err(
                    f"unknown distribution {short_repr(d)}; use one of {sorted(DISTRIBUTIONS)}", path + ["distribution"]
                )
            return d

        top = obj(data, _TOP_KEYS, [])
        kw: dict[str, Any] = {}
        if "comment" in top:
            if not isinstance(top["comment"], str):
                raise err("must be a string", ["comment"])
            if any(0xD800 <= ord(c) <= 0xDFFF for c in top["comment"]):
                raise err("a lone surrogate (\\ud800-\\udfff) is not text", ["comment"])
            kw["comment"] = top["comment"]
        if "turntable" in top:
            s = obj(top["turntable"], _SECTION_KEYS["turntable"], ["turntable"])
            kw["turntable_arcsec"] = (num(s, "theta1_arcsec", ["turntable"]), num(s, "theta2_arcsec", ["turntable"]))
            kw["turntable_distribution"] = dist(s, "uniform", ["turntable"])
        for name in ("tracker", "psd"):
            if name in top:
                s = obj(top[name], _SECTION_KEYS[name], [name])
                kw[f"{name}_a_um"] = num(s, "a_um", [name])
                kw[f"{name}_b_um_per_m"] = num(s, "b_um_per_m", [name])
                kw[f"{name}_distribution"] = dist(s, "uniform", [name])
        if "axes" in top:
            s = obj(top["axes"], _SECTION_KEYS["axes"], ["axes"])
            kw["axes_distribution"] = dist(s, "gaussian", ["axes"])
            dirs, pts = [], []
            for ax in AXIS_SOURCES:
                a = obj(s.get(ax, {}), _AXIS_KEYS, ["axes", ax])
                dirs.append(num(a, "direction_urad", ["axes", ax]))
                pts.append(num(a, "point_um", ["axes", ax]))
            kw["axis_direction_urad"] = tuple(dirs)
            kw["axis_point_um"] = tuple(pts)
        return cls(**kw)

    @classmethod
    def from_json(cls, path: str | os.PathLike) -> ErrorModel:
        """Read an error-model JSON file (format: :meth:`to_dict`).

        Raises:
            ErrorModelError: unreadable file, invalid JSON (with line), or invalid content.
        """
        data, text = read_json(path, ErrorModelError, "error-model")
        return cls.from_dict(data, file=os.fspath(path), text=text)

    @classmethod
    def paper(cls) -> ErrorModel:
        """The default model of the paper's experiment (``data/error-model-paper.json``)."""
        data, text, file = read_data_json("error-model-paper.json")
        return cls.from_dict(data, file=file, text=text)

    @classmethod
    def zero(cls) -> ErrorModel:
        """No errors at all."""
        return cls()

    def to_dict(self) -> dict:
        """JSON-ready dict, the file format read by :meth:`from_dict`."""
        out: dict[str, Any] = {}
        if self.comment:
            out["comment"] = self.comment
        out["turntable"] = {
            "distribution": self.turntable_distribution,
            "theta1_arcsec": self.turntable_arcsec[0],
            "theta2_arcsec": self.turntable_arcsec[1],
        }
        out["tracker"] = {
            "distribution": self.tracker_distribution,
            "a_um": self.tracker_a_um,
            "b_um_per_m": self.tracker_b_um_per_m,
        }
        out["psd"] = {"distribution": self.psd_distribution, "a_um": self.psd_a_um, "b_um_per_m": self.psd_b_um_per_m}
        out["axes"] = {"distribution": self.axes_distribution}
        for i, ax in enumerate(AXIS_SOURCES):
            out["axes"][ax] = {"direction_urad": self.axis_direction_urad[i], "point_um": self.axis_point_um[i]}
        return out

    # ------------------------------------------------------------------ selection
    def only(self, source: str) -> ErrorModel:
        """The same model with every source but ``source`` set to zero (distributions kept)."""
        if source not in SOURCES:
            raise ErrorModelError(f"unknown error source {source!r}; use one of {list(SOURCES)}")
        z = ErrorModel(
            turntable_distribution=self.turntable_distribution,
            tracker_distribution=self.tracker_distribution,
            psd_distribution=self.psd_distribution,
            axes_distribution=self.axes_distribution,
            comment=self.comment,
        )
        if source == "turntable":
            return replace(z, turntable_arcsec=self.turntable_arcsec)
        if source in ("tracker", "psd"):
            return replace(
                z,
                **{
                    f"{source}_a_um": getattr(self, f"{source}_a_um"),
                    f"{source}_b_um_per_m": getattr(self, f"{source}_b_um_per_m"),
                },
            )
        i = AXIS_SOURCES.index(source)
        d = [0.0, 0.0, 0.0]
        p = [0.0, 0.0, 0.0]
        d[i], p[i] = self.axis_direction_urad[i], self.axis_point_um[i]
        return replace(z, axis_direction_urad=(d[0], d[1], d[2]), axis_point_um=(p[0], p[1], p[2]))

    # ------------------------------------------------------------------ sigmas (SI / instrument unit)
    def turntable_sigma(self) -> np.ndarray:
        """Standard deviation of the two angle errors, shape (2,) [rad]."""
        return np.asarray(self.turntable_arcsec) * ARCSEC * DISTRIBUTIONS[self.turntable_distribution]

    def point_sigma(self, source: str, distance_m: np.ndarray) -> np.ndarray:
        """Per-coordinate standard deviation [m] of ``tracker`` or ``psd`` at distances [m]."""
        a = getattr(self, f"{source}_a_um")
        b = getattr(self, f"{source}_b_um_per_m")
        s = DISTRIBUTIONS[getattr(self, f"{source}_distribution")]
        return (a + b * np.asarray(distance_m, dtype=float)) * 1e-6 * s

    def axis_sigma(self, metres_per_unit: float) -> np.ndarray:
        """Standard deviation of the 12 axis parameters (:func:`ntheo_pin.analysis.accuracy.sensitivities` order).

        Per axis ``[direction n1, direction n2, point n1, point n2]``: [rad] and
        [instrument unit].
        """
        s = DISTRIBUTIONS[self.axes_distribution]
        out = []
        for i in range(3):
            d = self.axis_direction_urad[i] * 1e-6 * s
            p = self.axis_point_um[i] * 1e-6 / metres_per_unit * s
            out += [d, d, p, p]
        return np.asarray(out)


def draw(rng: np.random.Generator, distribution: str, shape: int | tuple[int, ...]) -> np.ndarray:
    """Unit draws of a distribution: uniform on [-1, 1] or standard normal, of ``shape``."""
    if distribution == "uniform":
        return rng.uniform(-1.0, 1.0, size=shape)
    return rng.standard_normal(size=shape)
