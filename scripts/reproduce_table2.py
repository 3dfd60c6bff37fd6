#!/usr/bin/env python3
"""Reproduce the paper's Table 2 simulation and print ours beside the paper's (mrad).

Usage: python scripts/reproduce_table2.py [--instrument FILE.json] [--method linear|exact|both]
"""

from __future__ import annotations

import sys

from ntheo_pin.cli import main as ntheo_main


def main(argv: list[str] | None = None) -> int:
    """Run ``ntheo reproduce`` with the given arguments; returns its exit code."""
    return ntheo_main(["reproduce", *(sys.argv[1:] if argv is None else argv)])


if __name__ == "__main__":
    sys.exit(main())
