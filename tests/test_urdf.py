"""URDF generation and loading: structure, round trip, check_urdf, checked-in file, hostile XML."""

from __future__ import annotations

import math
import os
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest
from helpers import random_instrument

from ntheo_pin import InputFileError, InstrumentError, Theodolite
from ntheo_pin.cli import main
from ntheo_pin.robot.urdf import instrument_to_urdf, parse_urdf_file, parse_urdf_text

REPO = Path(__file__).resolve().parents[1]
CHECKED_IN = REPO / "urdf" / "paper-table1.urdf"

#: Round trip instrument -> URDF text -> instrument: the text holds shortest round-trip
#: floats, the laser frame goes through rpy (a few ulps), mm -> m -> mm scaling: 1e-12
#: relative to the instrument size is exact algebra with margin.
ROUND_TRIP_TOL = 1e-12


def _instruments(n, seed):
    rng = np.random.default_rng(seed)
    return [random_instrument(rng) for _ in range(n)]


def _same_instrument(a: Theodolite, b: Theodolite, tol: float) -> None:
    assert a.unit == b.unit
    assert a.name == b.name
    for x, y in ((a.vertical, b.vertical), (a.horizontal, b.horizontal), (a.laser, b.laser)):
        np.testing.assert_allclose(y.direction, x.direction, rtol=0, atol=tol)
        np.testing.assert_allclose(y.point, x.point, rtol=0, atol=tol * a.size)
    np.testing.assert_allclose(b.horizontal_limits, a.horizontal_limits, rtol=0, atol=1e-15)


def test_structure_joint_types_origins_and_axes(paper):
    robot = parse_urdf_text(instrument_to_urdf(paper))
    assert [ln.name for ln in robot.links] == ["base", "alidade", "telescope", "laser"]
    j = {x.name: x for x in robot.joints}
    assert [(x.name, x.type, x.parent, x.child) for x in robot.joints] == [
        ("vertical", "continuous", "base", "alidade"),
        ("horizontal", "revolute", "alidade", "telescope"),
        ("laser_joint", "fixed", "telescope", "laser"),
    ]
    m = paper.metres_per_unit
    # identity rotations on the joint origins: the axis is the direction, origins at the points
    np.testing.assert_allclose(j["vertical"].origin[:3, :3], np.eye(3), atol=1e-15)
    np.testing.assert_allclose(j["horizontal"].origin[:3, :3], np.eye(3), atol=1e-15)
    np.testing.assert_allclose(j["vertical"].origin[:3, 3], paper.vertical.point * m, atol=1e-16)
    np.testing.assert_allclose(
        j["vertical"].origin[:3, 3] + j["horizontal"].origin[:3, 3], paper.horizontal.point * m, atol=1e-16
    )
    np.testing.assert_allclose(j["vertical"].axis, paper.vertical.direction, atol=1e-16)
    np.testing.assert_allclose(j["horizontal"].axis, paper.horizontal.direction, atol=1e-16)
    lim = j["horizontal"].limit
    assert (lim.lower, lim.upper) == (-math.pi, math.pi)
    assert lim.effort > 0
    assert lim.velocity > 0
    # laser frame: +x is the beam (REP 103)
    R = j["laser_joint"].origin[:3, :3]
    np.testing.assert_allclose(R[:, 0], paper.laser.direction, atol=1e-14)
    np.testing.assert_allclose(R.T @ R, np.eye(3), atol=1e-14)


def test_links_have_named_visuals_of_instrument_size(paper):
    robot = parse_urdf_text(instrument_to_urdf(paper))
    names = {ln.name: [v.name for v in ln.visuals] for ln in robot.links}
    assert names == {
        "base": ["base_cylinder"],
        "alidade": ["alidade_yoke"],
        "telescope": ["telescope_tube"],
        "laser": ["laser_aperture"],
    }
    for ln in robot.links:
        g = ln.visuals[0].geometry
        dims = (
            [g.cylinder.radius, g.cylinder.length] if g.cylinder else list(g.box.size) if g.box else [g.sphere.radius]
        )
        assert all(1e-3 <= d <= 0.2 for d in dims), (ln.name, dims)  # mm..dm: desk-top size [m]


def test_urdf_lengths_are_metres_for_a_metre_instrument(paper):
    a = parse_urdf_text(instrument_to_urdf(paper))
    b = parse_urdf_text(instrument_to_urdf(paper.in_unit("m")))
    for ja, jb in zip(a.joints, b.joints, strict=True):
        np.testing.assert_allclose(jb.origin, ja.origin, rtol=0, atol=1e-15)


def test_write_then_read_round_trip_random_instruments(tmp_path):
    for i, theo in enumerate(_instruments(20, seed=3)):
        lim = (-2.0 + 0.01 * i, 1.5)
        theo = Theodolite.from_axes(
            theo.vertical.direction,
            theo.vertical.point,
            theo.horizontal.direction,
            theo.horizontal.point,
            theo.laser.direction,
            theo.laser.point,
            name=f"random-{i}",
            horizontal_limits=lim,
        )
        path = tmp_path / f"r{i}.urdf"
        theo.to_urdf(path)
        back = Theodolite.from_urdf(path)
        _same_instrument(theo, back, ROUND_TRIP_TOL)
        back_m = Theodolite.from_urdf(path, unit="m")
        np.testing.assert_allclose(
            back_m.laser.point, theo.laser.point * 1e-3, rtol=0, atol=ROUND_TRIP_TOL * theo.size * 1e-3
        )


def test_round_trip_paper_instrument(tmp_path, paper):
    path = tmp_path / "p.urdf"
    text = paper.to_urdf(path)
    assert path.read_text(encoding="utf-8") == text
    _same_instrument(paper, Theodolite.from_urdf(path), ROUND_TRIP_TOL)


def test_from_urdf_with_other_beam_axis_and_joint_frame(tmp_path, paper):
    """The laser frame's y axis is V2 made perpendicular to VL; a joint name is a frame too."""
    path = tmp_path / "p.urdf"
    paper.to_urdf(path)
    y = Theodolite.from_urdf(path, beam_axis="y")
    w2, vl = paper.horizontal.direction, paper.laser.direction
    expect = w2 - vl * (w2 @ vl)
    np.testing.assert_allclose(y.laser.direction, expect / np.linalg.norm(expect), atol=1e-12)
    j = Theodolite.from_urdf(path, laser_frame="laser_joint")
    np.testing.assert_allclose(j.laser.direction, paper.laser.direction, atol=1e-12)


@pytest.mark.skipif(
    shutil.which("check_urdf") is None and os.environ.get("CI") != "true",
    reason="check_urdf (Debian liburdfdom-tools) not installed",
)
def test_check_urdf_accepts_generated_files(tmp_path, paper):
    exe = shutil.which("check_urdf")
    assert exe is not None, "check_urdf missing in CI (scripts/install_sysdeps.sh installs it)"
    for i, theo in enumerate([paper] + _instruments(3, seed=5)):
        path = tmp_path / f"i{i}.urdf"
        theo.to_urdf(path)
        out = subprocess.run([exe, str(path)], check=False, capture_output=True, text=True, timeout=60)
        assert out.returncode == 0, out.stdout + out.stderr
        assert "Successfully Parsed XML" in out.stdout
        assert "root Link: base" in out.stdout


def test_checked_in_urdf_equals_regenerated(paper):
    assert CHECKED_IN.read_text(encoding="utf-8") == instrument_to_urdf(paper), (
        "urdf/paper-table1.urdf drifted: regenerate with `ntheo urdf -o urdf/paper-table1.urdf`"
    )


def test_awkward_instrument_name_survives_xml(tmp_path, paper):
    import dataclasses

    theo = dataclasses.replace(paper, name='a--b <&> "c"-')
    path = tmp_path / "n.urdf"
    theo.to_urdf(path)
    assert Theodolite.from_urdf(path).name == theo.name


def test_generation_is_deterministic(paper):
    assert instrument_to_urdf(paper) == instrument_to_urdf(Theodolite.paper())


def test_cli_urdf_writes_file_equal_to_library(tmp_path, capsys, paper):
    out = tmp_path / "x.urdf"
    assert main(["urdf", "-o", str(out)]) == 0
    assert out.read_text(encoding="utf-8") == instrument_to_urdf(paper)
    theo = _instruments(1, seed=9)[0]
    js = tmp_path / "i.json"
    theo.to_json(js)
    out2 = tmp_path / "y.urdf"
    assert main(["urdf", "--instrument", str(js), "-o", str(out2)]) == 0
    _same_instrument(theo, Theodolite.from_urdf(out2), ROUND_TRIP_TOL)


def test_cli_urdf_bad_instrument_exit_2_and_no_output(tmp_path, capsys):
    js = tmp_path / "bad.json"
    js.write_text('{"name": "x", "unit": "mm",\n "vertical_axis": {"direction": [0, 0, 0], "point": [0, 0, 0]}}\n')
    out = tmp_path / "never.urdf"
    assert main(["urdf", "--instrument", str(js), "-o", str(out)]) == 2
    err = capsys.readouterr().err
    assert "bad.json" in err
    assert "ntheo: error:" in err
    assert not out.exists()
    assert main(["urdf", "-o", str(tmp_path / "no" / "dir.urdf")]) == 2
    assert "dir.urdf" in capsys.readouterr().err


# ------------------------------------------------------------------ hostile and malformed input
def test_external_entity_is_not_resolved(tmp_path):
    secret = tmp_path / "secret.txt"
    secret.write_text("TOPSECRET")
    dtd = f'<!DOCTYPE robot [<!ENTITY x SYSTEM "file://{secret}">]>'
    for body in ('<robot name="&x;"><link name="base"/></robot>', '<robot name="r"><link name="base"/>&x;</robot>'):
        path = tmp_path / "xxe.urdf"
        path.write_text(f'<?xml version="1.0"?>\n{dtd}\n{body}\n')
        with pytest.raises(InputFileError, match=r"DOCTYPE|external entity") as exc:
            parse_urdf_file(path)
        assert "TOPSECRET" not in str(exc.value)
        with pytest.raises(InputFileError):
            Theodolite.from_urdf(path)


def test_billion_laughs_is_refused(tmp_path):
    ents = '<!ENTITY a "aaaaaaaaaa">' + "".join(
        f'<!ENTITY {c} "{("&" + p + ";") * 10}">' for p, c in zip("abcdefg", "bcdefgh", strict=True)
    )
    path = tmp_path / "lol.urdf"
    path.write_text(f'<?xml version="1.0"?><!DOCTYPE robot [{ents}]><robot name="&h;"/>')
    with pytest.raises(InputFileError, match=r"DOCTYPE|amplification"):
        parse_urdf_file(path)


def test_malformed_xml_names_file_and_line(tmp_path):
    path = tmp_path / "broken.urdf"
    path.write_text('<?xml version="1.0"?>\n<robot name="r">\n  <link name="base">\n</robot>\n')
    with pytest.raises(InputFileError) as exc:
        parse_urdf_file(path)
    assert exc.value.file == str(path)
    assert exc.value.line is not None
    with pytest.raises(InputFileError, match="not found"):
        parse_urdf_file(tmp_path / "missing.urdf")
    path.write_text('<robot name="r"><link name="a"/><joint name="j" type="fixed"><parent link="a"/></joint></robot>')
    with pytest.raises(InputFileError, match="child"):
        parse_urdf_file(path)
    path.write_text("<notrobot/>")
    with pytest.raises(InputFileError, match="robot"):
        parse_urdf_file(path)


def test_from_urdf_errors_list_what_exists(tmp_path, paper):
    path = tmp_path / "p.urdf"
    paper.to_urdf(path)
    with pytest.raises(InputFileError, match=r"no joint named 'pan'.*horizontal.*vertical"):
        Theodolite.from_urdf(path, vertical_joint="pan")
    with pytest.raises(InputFileError, match=r"no link or joint named 'cam'.*laser"):
        Theodolite.from_urdf(path, laser_frame="cam")
    with pytest.raises(InputFileError, match="laser_joint.*fixed"):
        Theodolite.from_urdf(path, horizontal_joint="laser_joint")
    with pytest.raises(InputFileError, match="then 'vertical'"):
        Theodolite.from_urdf(path, vertical_joint="horizontal", horizontal_joint="vertical")
    with pytest.raises(InstrumentError, match="beam"):
        Theodolite.from_urdf(path, beam_axis="w")
    # the laser frame's z is perpendicular to V2 (V2 lies in its x-y plane): a valid instrument
    assert abs(Theodolite.from_urdf(path, beam_axis="z").laser.direction @ paper.horizontal.direction) < 1e-12


def test_from_hand_written_urdf_matches_pinocchio_lines():
    """Loading a URDF not written by us: lines agree with the Pinocchio-extracted ones."""
    from ntheo_pin.robot.chain import ChainAimer

    path = REPO / "tests" / "data" / "pan_tilt.urdf"
    theo = Theodolite.from_urdf(
        path, vertical_joint="head_pan", horizontal_joint="head_tilt", laser_frame="camera_link", unit="m"
    )
    c = ChainAimer.from_urdf(path, joints=("head_pan", "head_tilt"), frame="camera_link")
    assert theo.horizontal_limits == (-0.9, 1.2)
    for a, b in ((theo.vertical, c.lines.vertical), (theo.horizontal, c.lines.horizontal)):
        np.testing.assert_allclose(a.direction, b.direction, atol=1e-12)
        # same line: the point difference is along the direction
        assert np.linalg.norm(np.cross(a.point - b.point, a.direction)) < 1e-12
    np.testing.assert_allclose(theo.laser.direction, c.lines.laser.direction, atol=1e-12)
    np.testing.assert_allclose(theo.laser.point, c.lines.laser.point, atol=1e-12)


@pytest.mark.parametrize("gap", [1e-8, 1e-6, 1e-3])
def test_nearly_parallel_vertical_and_horizontal_axes_give_a_finite_urdf(tmp_path, capsys, gap):
    # The near-parallel instrument (docs/example/instruments/near-parallel.json): vertical z, horizontal gap rad off,
    # accepted by the instrument validation (tolerance 1e-9 rad).  Before the fix the visual
    # centre divided by 1 - c^2 = 0: ZeroDivisionError, exit 1.
    theo = Theodolite.from_axes([0, 0, 1], [0, 0, 0], [gap, 0, 1], [0, 0, 10], [1, 0, 0.3], [0, 5, 10], name="nearpar")
    js = tmp_path / "np.json"
    theo.to_json(js)
    out = tmp_path / "np.urdf"
    assert main(["urdf", "--instrument", str(js), "-o", str(out)]) == 0, capsys.readouterr().err
    text = out.read_text(encoding="utf-8")
    assert "nan" not in text.lower()
    assert "inf" not in text.lower()
    _same_instrument(theo, Theodolite.from_urdf(out), ROUND_TRIP_TOL)
    # visuals stay at the instrument: every visual origin within 2 m of it (L = 0.05 m here;
    # the nearest point of nearly parallel axes would run off by |offset| / gap otherwise)
    robot = parse_urdf_file(out)
    for link in robot.links:
        for vis in link.visuals:
            assert np.all(np.isfinite(vis.origin))
            assert np.linalg.norm(vis.origin[:3, 3]) < 2.0


def test_nearly_parallel_skew_axes_keep_visuals_near_the_instrument(tmp_path):
    # Skew axes 1e-8 rad apart, 1 mm apart: their nearest points are ~100 m away along them;
    # the visual centre falls back to the foot of P1 (chain.axes_centre, max 10 sizes).
    theo = Theodolite.from_axes([0, 0, 1], [0, 0, 0], [1e-8, 0, 1], [0, 1, 10], [1, 0, 0.3], [0, 5, 10], name="skew")
    robot = parse_urdf_text(instrument_to_urdf(theo))
    base = {v.name: v for link in robot.links for v in link.visuals}["base_cylinder"]
    assert np.linalg.norm(base.origin[:3, 3]) < 1.0


# ------------------------------------------------------------------ located URDF messages
from ntheo_pin.cli import main as _cli_main  # noqa: E402

_PAN_TILT = Path(__file__).resolve().parent / "data" / "pan_tilt.urdf"
_CHAIN = ["--joints", "head_pan", "head_tilt", "--frame", "camera_link", "--axis", "x"]


def _variant(tmp_path, name, old, new):
    text = _PAN_TILT.read_text()
    assert old in text
    text = text.replace(old, new, 1)
    p = tmp_path / name
    p.write_text(text)
    return p, text


def _line_range(text, start, end):
    import re

    lines = text.splitlines()
    a = next(i for i, ln in enumerate(lines) if re.search(start, ln))
    b = next(i for i in range(a, len(lines)) if re.search(end, lines[i]))
    return range(a + 1, b + 2)


def _named_line(err, fname):
    import re

    m = re.search(re.escape(fname) + r":(\d+):", err)
    return int(m.group(1)) if m else None


def _aim(tmp_path, urdf, capsys, chain=_CHAIN):
    t = tmp_path / "T.csv"
    t.write_text("x,y,z\n1.5,0.3,1.2\n")
    rc = _cli_main(["aim", str(t), "--urdf", str(urdf), *chain])
    return rc, capsys.readouterr().err


def test_missing_link_named_with_its_line(tmp_path, capsys):
    u, text = _variant(tmp_path, "missing.urdf", '<child link="arm_link"/>', '<child link="no_such_link"/>')
    rc, err = _aim(tmp_path, u, capsys)
    assert rc == 2, err
    assert "no_such_link" in err, err
    assert "arm_joint" in err, err
    assert _named_line(err, u.name) in _line_range(text, r'joint name="arm_joint"', r"</joint>")


def test_attached_cycle_named(tmp_path, capsys):
    u, _ = _variant(
        tmp_path,
        "loop.urdf",
        "</robot>",
        '<joint name="loop" type="fixed"><parent link="camera_link"/><child link="base_link"/></joint></robot>',
    )
    rc, err = _aim(tmp_path, u, capsys)
    assert rc == 2, err
    assert u.name in err, err
    assert "cycle" in err, err
    assert "'base_link'" in err, err


@pytest.mark.parametrize("axis", ["1 0", "nan 0 1", "1 0 0 0"])
def test_bad_axis_named_with_its_line(tmp_path, capsys, axis):
    u, text = _variant(tmp_path, "badaxis.urdf", '<axis xyz="1 0 0"/>', f'<axis xyz="{axis}"/>')
    rc, err = _aim(tmp_path, u, capsys)
    assert rc == 2, err
    assert "arm_joint" in err, err
    assert "axis" in err, err
    assert _named_line(err, u.name) in _line_range(text, r'joint name="arm_joint"', r"</joint>")


def test_zero_axis_said_to_be_zero(tmp_path, capsys):
    u, text = _variant(tmp_path, "zeroaxis.urdf", '<axis xyz="0 1 0"/>', '<axis xyz="0 0 0"/>')
    rc, err = _aim(tmp_path, u, capsys)
    assert rc == 2
    assert "NaN or infinity" not in err
    assert "head_tilt" in err, err
    assert "zero" in err.lower(), err
    assert _named_line(err, u.name) in _line_range(text, r'joint name="head_tilt"', r"</joint>")


def test_directory_or_device_not_called_not_found(tmp_path, capsys):
    d = tmp_path / "robot.urdf"
    d.mkdir()
    rc, err = _aim(tmp_path, d, capsys)
    assert rc == 2, err
    assert "not found" not in err, err
    assert "directory" in err, err
    rc, err = _aim(tmp_path, "/dev/null", capsys)
    assert rc == 2, err
    assert "not found" not in err, err
    assert "/dev/null" in err, err
    with pytest.raises(InputFileError, match="directory"):
        Theodolite.from_urdf(d)
    rc, err = _aim(tmp_path, tmp_path / "none.urdf", capsys)
    assert rc == 2
    assert "URDF file not found" in err


def test_urdf_over_the_size_limit_refused_up_front(tmp_path, capsys):
    big = tmp_path / "big.urdf"
    with open(big, "wb") as fh:
        fh.write(b'<?xml version="1.0"?>\n<robot name="r">')
        fh.truncate(2 << 30)  # 2 GiB, sparse
    rc, err = _aim(tmp_path, big, capsys)
    assert rc == 2, err
    assert "too large" in err, err
    assert "limit" in err, err


def test_detached_cycle_refused_by_aim_and_from_urdf_with_the_names(tmp_path, capsys, paper):
    text = paper.to_urdf().replace(
        "</robot>",
        '<link name="ca"/><link name="cb"/>'
        '<joint name="jab" type="fixed"><parent link="ca"/><child link="cb"/></joint>'
        '<joint name="jba" type="fixed"><parent link="cb"/><child link="ca"/></joint></robot>',
    )
    c = tmp_path / "theo_cycle.urdf"
    c.write_text(text)
    rc, err = _aim(tmp_path, c, capsys, ["--joints", "vertical", "horizontal", "--frame", "laser"])
    assert rc == 2, err
    assert c.name in err, err
    assert "'ca'" in err, err
    assert "'cb'" in err, err
    from ntheo_pin import ChainAimer

    for make in (
        lambda: Theodolite.from_urdf(c),
        lambda: ChainAimer.from_urdf(c, joints=("vertical", "horizontal"), frame="laser"),
    ):
        with pytest.raises(InputFileError) as ei:
            make()
        assert "'ca'" in str(ei.value)
        assert "'cb'" in str(ei.value)


def test_iso_8859_1_urdf_accepted(tmp_path, capsys):
    text = (
        _PAN_TILT.read_text()
        .replace('<?xml version="1.0"?>', '<?xml version="1.0" encoding="ISO-8859-1"?>')
        .replace("Hand-written", "\u00c9crit \u00e0 la main")
    )
    u = tmp_path / "latin1.urdf"
    u.write_bytes(text.encode("latin-1"))
    t = tmp_path / "T.csv"
    t.write_text("x,y,z\n1.5,0.3,1.2\n")
    rc_ref = _cli_main(["aim", str(t), "--urdf", str(_PAN_TILT), *_CHAIN])
    ref = capsys.readouterr().out
    rc = _cli_main(["aim", str(t), "--urdf", str(u), *_CHAIN])
    out = capsys.readouterr().out
    assert rc == rc_ref == 0
    assert out == ref


def test_transmission_gazebo_and_mimic_are_accepted(tmp_path):
    from ntheo_pin.robot.urdf import parse_urdf_file

    text = (
        _PAN_TILT.read_text()
        .replace(
            "</robot>",
            """
  <transmission name="t"><type>x</type><joint name="wheel"><hardwareInterface>h</hardwareInterface></joint>
    <actuator name="m"/></transmission>
  <gazebo reference="base_link"><material>Gazebo/Grey</material></gazebo>
  <ros2_control name="rc" type="system"><joint name="ghost"/></ros2_control>
</robot>""",
        )
        .replace('<axis xyz="1 0 0"/>', '<axis xyz="1 0 0"/><mimic joint="head_pan" multiplier="2"/>', 1)
    )
    u = tmp_path / "ros.urdf"
    u.write_text(text)
    robot = parse_urdf_file(u)
    assert "wheel" not in [j.name for j in robot.joints]
    from ntheo_pin import ChainAimer

    ChainAimer.from_urdf(u, joints=("head_pan", "head_tilt"), frame="camera_link")
