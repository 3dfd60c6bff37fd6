"""Shared fixtures; shared helper functions are in helpers.py."""

from __future__ import annotations

import pytest

from ntheo_pin import Theodolite


@pytest.fixture
def paper() -> Theodolite:
    return Theodolite.paper()
