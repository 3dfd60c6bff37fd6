"""Units: metres per instrument length unit, and the arc second.

SI inside the math (m, rad); a file's unit is declared in the file.
"""

from __future__ import annotations

import math

__all__ = ["UNITS", "ARCSEC"]

#: Metres per instrument unit.
UNITS = {"mm": 1e-3, "m": 1.0}

#: One second of arc [rad].
ARCSEC = math.pi / (180.0 * 3600.0)
