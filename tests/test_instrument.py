"""Instrument description: loading, validation errors that name the field, round trips."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from ntheo_pin import InstrumentError, Theodolite

GOOD = {
    "name": "t",
    "unit": "mm",
    "vertical_axis": {"direction": [0, 2, 0], "point": [0, 0.081, 0]},
    "horizontal_axis": {"direction": [0.999999, 0, -0.000328], "point": [0, 0, 0]},
    "laser_axis": {"direction": [0.004097, 0.999991, 0.000549], "point": [-0.511, 0, -19.473]},
}


def write(tmp_path, data, name="inst.json"):
    p = tmp_path / name
    p.write_text(json.dumps(data, indent=2) if not isinstance(data, str) else data)
    return p


def test_paper_instrument_is_table1(paper):
    # Table 1 of the paper, directions normalised on load.
    v = np.array([0.004097, 0.999991, 0.000549])
    np.testing.assert_allclose(paper.laser.direction, v / np.linalg.norm(v), rtol=0, atol=1e-15)
    np.testing.assert_array_equal(paper.laser.point, [-0.511, 0, -19.473])
    np.testing.assert_array_equal(paper.vertical.point, [0, 0.081, 0])
    assert paper.unit == "mm"
    assert paper.metres_per_unit == 1e-3


def test_directions_are_normalised(tmp_path):
    theo = Theodolite.from_json(write(tmp_path, GOOD))
    for ax in (theo.vertical, theo.horizontal, theo.laser):
        assert abs(np.linalg.norm(ax.direction) - 1.0) < 1e-15
    np.testing.assert_array_equal(theo.vertical.direction, [0, 1, 0])


def test_json_round_trip_is_exact(tmp_path, paper):
    p = tmp_path / "out.json"
    paper.to_json(p)
    back = Theodolite.from_json(p)
    for a, b in ((paper.vertical, back.vertical), (paper.horizontal, back.horizontal), (paper.laser, back.laser)):
        np.testing.assert_array_equal(a.direction, b.direction)  # repr floats round-trip
        np.testing.assert_array_equal(a.point, b.point)


def _mutate(path, value):
    d = json.loads(json.dumps(GOOD))
    node = d
    for k in path[:-1]:
        node = node[k]
    if value is KeyError:
        del node[path[-1]]
    else:
        node[path[-1]] = value
    return d


@pytest.mark.parametrize(
    ("path", "value", "field", "words"),
    [
        (["laser_axis", "point"], KeyError, "laser_axis.point", "missing"),
        (["unit"], KeyError, "unit", "missing"),
        (["colour"], "red", "colour", "unknown"),
        (["vertical_axis", "colour"], "red", "vertical_axis.colour", "unknown"),
        (["horizontal_axis", "direction"], [0, 0, 0], "horizontal_axis.direction", "zero length"),
        (["laser_axis", "point"], [0, float("nan"), 0], "laser_axis.point", "NaN"),
        (["laser_axis", "direction"], [0, float("inf"), 0], "laser_axis.direction", "infinity"),
        (["vertical_axis", "point"], [0, 1], "vertical_axis.point", "3 numbers"),
        (["vertical_axis", "point"], [0, 1, 2, 3], "vertical_axis.point", "3 numbers"),
        (["vertical_axis", "point"], [0, "a", 2], "vertical_axis.point", "not a number"),
        (["unit"], "inch", "unit", "unknown unit"),
        (["horizontal_axis", "direction"], [0, -3, 1e-12], "horizontal_axis.direction", "parallel"),
        (["laser_axis", "direction"], [1, 0, -0.000328], "laser_axis.direction", "parallel"),
    ],
)
def test_bad_instrument_is_rejected_naming_field_and_line(tmp_path, path, value, field, words):
    p = write(tmp_path, _mutate(path, value))
    with pytest.raises(InstrumentError) as ei:
        Theodolite.from_json(p)
    e = ei.value
    assert e.field == field
    assert words in str(e)
    assert str(p) in str(e)
    assert e.line is not None
    assert e.line >= 1
    # the reported line really holds the field's last key (or its parent for missing keys)
    text = p.read_text().splitlines()
    key = field.split(".")[-1] if "missing" not in words else field.split(".")[0]
    assert f'"{key}"' in text[e.line - 1] or "missing" in words


def test_parallel_vertical_horizontal_within_1e9_rad(tmp_path):
    # 1e-10 rad apart: rejected; 1e-8 rad apart: accepted
    d = _mutate(["horizontal_axis", "direction"], [0, 1, 1e-10])
    with pytest.raises(InstrumentError, match="parallel"):
        Theodolite.from_json(write(tmp_path, d))
    d = _mutate(["horizontal_axis", "direction"], [0, 1, 1e-8])
    Theodolite.from_json(write(tmp_path, d, "ok.json"))


def test_invalid_json_names_line(tmp_path):
    p = write(tmp_path, '{"name": "x",\n "unit": "mm",\n oops}\n')
    with pytest.raises(InstrumentError) as ei:
        Theodolite.from_json(p)
    assert ei.value.line == 3


def test_missing_file_is_a_clear_error(tmp_path):
    with pytest.raises(InstrumentError, match="cannot read"):
        Theodolite.from_json(tmp_path / "nope.json")


def test_unit_conversion_keeps_geometry(paper):
    m = paper.in_unit("m")
    np.testing.assert_allclose(m.laser.point * 1000.0, paper.laser.point, rtol=1e-15)
    P_mm, V_mm = paper.forward([0.3, 1.1])
    P_m, V_m = m.forward([0.3, 1.1])
    np.testing.assert_allclose(P_m * 1000.0, P_mm, rtol=0, atol=1e-12)
    np.testing.assert_allclose(V_m, V_mm, rtol=0, atol=1e-15)


def test_horizontal_limits_validated(tmp_path):
    d = dict(GOOD, horizontal_limits=[1.0, -1.0])
    with pytest.raises(InstrumentError, match="lower < upper"):
        Theodolite.from_json(write(tmp_path, d))
    d = dict(GOOD, horizontal_limits=[-1.5, 2.5])
    theo = Theodolite.from_json(write(tmp_path, d, "ok.json"))
    assert theo.horizontal_limits == (-1.5, 2.5)
    assert theo.to_dict()["horizontal_limits"] == [-1.5, 2.5]
    assert "horizontal_limits" not in Theodolite.paper().to_dict()
    assert math.isclose(Theodolite.paper().horizontal_limits[1], math.pi)
