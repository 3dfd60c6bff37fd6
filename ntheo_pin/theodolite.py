"""The user-facing instrument: :class:`Theodolite`, the validated axis lines with aiming, files and URDF.

:class:`~ntheo_pin.core.instrument.Instrument` (the core layer) holds the three
axis lines, their validation and the forward kinematics; this subclass adds
what needs the layers above it: aiming (:mod:`ntheo_pin.solve`), reading and
writing instrument JSON files (:mod:`ntheo_pin.files`) and URDF
(:mod:`ntheo_pin.robot`).  Every function of the package that takes an
instrument accepts either class.

Example:
```python
from ntheo_pin import Theodolite
theo = Theodolite.paper()                 # Table 1 instrument, mm
P, V = theo.forward([0.1, 1.2])           # eqs. 9-10
res = theo.aim([[1000., 2000., 500.]])    # eqs. 11-24 (exact solver)
```
"""

from __future__ import annotations

import json
import os

from .core.instrument import Instrument
from .core.types import ArrayLike, Backend, FaceOrAll, FaceRule, Method
from .errors import InstrumentError
from .files.atomic import atomic_write_text
from .files.jsonfile import read_data_json, read_json
from .robot.urdf import instrument_dict_from_urdf, instrument_to_urdf
from .solve.dispatch import aim
from .solve.result import RESIDUAL_TOL, SINGULAR_TOL, AimResult

__all__ = ["Theodolite"]


class Theodolite(Instrument):
    """An N-theodolite: three axis lines at the home pose, in one base frame.

    The fields, validation and kinematics are those of
    :class:`~ntheo_pin.core.instrument.Instrument`; see its docstring for the
    JSON format.
    """

    @classmethod
    def from_json(cls, path: str | os.PathLike) -> Theodolite:
        """Read an instrument JSON file (format in :mod:`ntheo_pin.core.instrument`).

        Raises:
            InstrumentError: naming file, line and field for any invalid content.
        """
        data, text = read_json(path, InstrumentError, "instrument")
        return cls.from_dict(data, file=os.fspath(path), text=text)

    @classmethod
    def paper(cls) -> Theodolite:
        """The paper's Table 1 instrument (points in mm), the embedded default."""
        data, text, file = read_data_json("paper-table1.json")
        return cls.from_dict(data, file=file, text=text)

    def to_json(self, path: str | os.PathLike) -> None:
        """Write the instrument as JSON (atomically: no half-written file)."""
        atomic_write_text(path, json.dumps(self.to_dict(), indent=2) + "\n")

    def aim(
        self,
        targets: ArrayLike,
        face: FaceOrAll = 1,
        method: Method | None = None,
        *,
        face_rule: FaceRule = "strict",
        theta1_hint: float | ArrayLike | None = None,
        residual_tol: float = RESIDUAL_TOL,
        singular_tol: float = SINGULAR_TOL,
        backend: Backend = "auto",
        threads: int | None = None,
        step_tol: float | None = None,
        max_iter: int | None = None,
        theta0: ArrayLike | None = None,
        diagnose: bool | None = None,
    ) -> AimResult:
        """Angles that put the beam through ``targets`` (default: the exact solver).

        The arguments are those of :func:`ntheo_pin.solve.dispatch.aim`: ``targets``
        ``(N, 3)`` in the instrument unit, base frame; ``face`` 1, 2 or ``"all"``;
        ``face_rule`` ``"strict"`` or ``"prefer"`` (:mod:`ntheo_pin.solve.options`);
        ``theta1_hint`` [rad] the theta1 of targets on the vertical axis (default 0);
        the tolerances, backend and threads of the solvers; ``step_tol``,
        ``max_iter``, ``theta0``, ``diagnose`` for the linear method only.
        """
        return aim(
            self,
            targets,
            face=face,
            method=method,
            face_rule=face_rule,
            theta1_hint=theta1_hint,
            residual_tol=residual_tol,
            singular_tol=singular_tol,
            backend=backend,
            threads=threads,
            step_tol=step_tol,
            max_iter=max_iter,
            theta0=theta0,
            diagnose=diagnose,
        )

    def to_urdf(self, path: str | os.PathLike | None = None) -> str:
        """URDF text of this instrument (skewed revolute joints, metres), written to ``path`` if given."""
        return instrument_to_urdf(self, path)

    @classmethod
    def from_urdf(
        cls,
        path: str | os.PathLike,
        vertical_joint: str = "vertical",
        horizontal_joint: str = "horizontal",
        laser_frame: str = "laser",
        beam_axis: str = "x",
        unit: str = "mm",
    ) -> Theodolite:
        """Recover the axis lines from a URDF; see :func:`ntheo_pin.robot.urdf.instrument_dict_from_urdf`."""
        data = instrument_dict_from_urdf(
            path,
            vertical_joint=vertical_joint,
            horizontal_joint=horizontal_joint,
            laser_frame=laser_frame,
            beam_axis=beam_axis,
            unit=unit,
        )
        return cls.from_dict(data, file=os.fspath(path))
