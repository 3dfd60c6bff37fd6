"""Type aliases of the public API: faces, methods and options as literals, array-like inputs.

For type checkers and readers; nothing here runs at import time beyond the
aliases themselves (``numpy.typing`` is imported only when type checking).
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Literal

if TYPE_CHECKING:
    from numpy.typing import ArrayLike as ArrayLike
else:
    ArrayLike = object  # at run time only a name: annotations are strings (PEP 563)

__all__ = ["ArrayLike", "Face", "FaceOrAll", "FaceRule", "Method", "Backend", "TrackFace"]

#: The face of a solution: 1 or 2 (:func:`ntheo_pin.core.kinematics.face_of`).
Face = Literal[1, 2]
#: A face, or ``"all"``: every front solution (the exact method only).
FaceOrAll = Literal[1, 2, "all"]
#: Where a face has no in-limit solution: refuse (``"strict"``) or take the other face (``"prefer"``).
FaceRule = Literal["strict", "prefer"]
#: Aiming method: the closed-form all-branch solver or the paper's linear model.
Method = Literal["exact", "linear"]
#: Implementation of the solvers: the compiled kernels (``"auto"``, ``"numba"``), their source run
#: as plain Python (``"python"``: the same results, nothing compiled or loaded), the numpy reference.
Backend = Literal["auto", "numba", "python", "numpy"]
#: The face a tracker keeps: 1, 2 or ``"nearest"`` (either, the nearer).
TrackFace = Literal[1, 2, "nearest"]
