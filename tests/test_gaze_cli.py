"""``ntheo gaze``: rows checked by Pinocchio's forward kinematics of the written q (built here),
CSV and NPY agreeing to the bit, exit 3 where a target is out of reach, located errors with
nothing written, the page of the whole robot, a three-joint neck by name."""

from __future__ import annotations

import csv
import math
import os

import numpy as np
import pinocchio as pin
import pytest

pytest.importorskip("pink")

from ntheo_pin.cli import main  # noqa: E402
from ntheo_pin.viz.robot import example_robot_data_share  # noqa: E402

SHARE = example_robot_data_share()
pytestmark = pytest.mark.skipif(SHARE is None, reason="example-robot-data is not installed")
TALOS = os.path.join(SHARE or "", "example-robot-data", "robots", "talos_data", "robots", "talos_reduced.urdf")
FRAME = "rgbd_rgb_optical_frame"
TORSO_HEAD = ["torso_1_joint", "torso_2_joint", "head_1_joint", "head_2_joint"]
ARGS = ["--urdf", TALOS, "--frame", FRAME, "--joints", *TORSO_HEAD]
TARGETS = "x,y,z\n1.5,1.5,1.2\n2.0,0.0,0.8\n-1.0,1.732,1.5\n"  # the last: beyond the limits


def angle_between(u, v):
    """Angle [rad] between two vectors (atan2: accurate near 0, unlike acos)."""
    return math.atan2(float(np.linalg.norm(np.cross(u, v))), float(np.dot(u, v)))


def write(tmp_path, text=TARGETS, name="t.csv"):
    p = tmp_path / name
    p.write_text(text)
    return str(p)


def rows(path):
    with open(path, newline="") as fh:
        return list(csv.DictReader(fh))


def test_rows_are_what_the_written_q_does(tmp_path, capsys):
    t = write(tmp_path)
    out = tmp_path / "out.csv"
    assert main(["gaze", t, *ARGS, "-o", str(out)]) == 3
    err = capsys.readouterr().err
    assert "2/3 targets reached" in err
    assert "out_of_limits 1" in err
    model = pin.buildModelFromUrdf(TALOS)
    data = model.createData()
    fid = model.getFrameId(FRAME)
    R = rows(out)
    assert [r["status"] for r in R] == ["ok", "ok", "out_of_limits"]
    names = [f"q_{model.names[j]}" for j in range(1, model.njoints)]
    free = {f"q_{n}" for n in TORSO_HEAD}
    for r in R:
        q = np.array([float(r[c]) for c in names])
        pin.framesForwardKinematics(model, data, q)
        M = data.oMf[fid]
        p = np.array([float(r["x"]), float(r["y"]), float(r["z"])])
        u = (p - M.translation) / np.linalg.norm(p - M.translation)
        phi = angle_between(u, M.rotation[:, 2])
        assert abs(phi - float(r["pointing_error"])) <= 1e-9
        if r["status"] == "ok":
            assert phi <= 1e-6
        assert np.all((q >= model.lowerPositionLimit) & (q <= model.upperPositionLimit))
        assert all(float(r[c]) == 0.0 for c in names if c not in free)  # the rest at neutral
    assert float(R[2]["pointing_error"]) > 1e-3


def test_npy_output_equals_the_csv_to_the_bit(tmp_path):
    t = write(tmp_path)
    assert main(["gaze", t, *ARGS, "-o", str(tmp_path / "a.csv")]) == 3
    assert main(["gaze", t, *ARGS, "-o", str(tmp_path / "a.npy")]) == 3
    A = np.load(tmp_path / "a.npy")
    for i, r in enumerate(rows(tmp_path / "a.csv")):
        for c in ("pointing_error", "q_head_2_joint", "q_torso_1_joint"):
            assert float(r[c]) == A[c][i]  # repr floats: the round trip is exact


def test_seed_starts_at_the_exact_head_answer(tmp_path):
    t = write(tmp_path, "x,y,z\n2.0,0.3,0.4\n")
    out = tmp_path / "s.csv"
    assert main(["gaze", t, *ARGS, "--seed", "head_1_joint", "head_2_joint", "-o", str(out)]) == 0
    assert rows(out)[0]["iterations"] == "0"


def test_bad_inputs_exit_2_and_write_nothing(tmp_path, capsys):
    t = write(tmp_path)
    out = tmp_path / "o.csv"
    for extra, msg in (
        (["--joints", "nope_joint"], "nope_joint"),
        (["--hold", "no_such_frame"], "no_such_frame"),
        (["--tol", "2"], "--tol"),
        (["--seed", "torso_1_joint", "torso_1_joint"], "same joint"),
    ):
        args = ARGS if extra[0] != "--joints" else ["--urdf", TALOS, "--frame", FRAME]
        assert main(["gaze", t, *args, *extra, "-o", str(out)]) == 2, extra
        assert msg in capsys.readouterr().err, extra
        assert not out.exists()
    bad = write(tmp_path, "x,y,z\n1,2,nan\n", "bad.csv")
    assert main(["gaze", bad, *ARGS, "-o", str(out)]) == 2
    assert "bad.csv" in capsys.readouterr().err
    assert not out.exists()
    assert main(["gaze", t, *ARGS, "-o", str(out), "--html", str(tmp_path / "no" / "p.html")]) == 2
    assert not out.exists()


def test_html_poses_the_whole_robot(tmp_path, capsys):
    t = write(tmp_path, "x,y,z\n1.5,1.5,1.2\n")
    page = tmp_path / "p.html"
    assert main(["gaze", t, *ARGS, "-o", str(tmp_path / "o.csv"), "--html", str(page)]) == 0
    html = page.read_text()
    assert "<html" in html.lower()
    assert "meshcat" in html.lower()
    assert len(html) > 100_000


def test_three_joint_neck_by_name(tmp_path):
    rtbdata = pytest.importorskip("rtbdata")
    urdf = os.path.join(
        os.path.dirname(rtbdata.__file__), "xacro", "val_description", "model", "robots", "valkyrie_sim.urdf"
    )
    t = write(tmp_path, "x,y,z\n1.9,0.4,1.6\n1.0,-0.4,-1.0\n")
    out = tmp_path / "v.csv"
    assert (
        main(
            [
                "gaze",
                t,
                "--urdf",
                urdf,
                "--floating-base",
                "--frame",
                "left_camera_optical_frame",
                "--joints",
                "lowerNeckPitch",
                "neckYaw",
                "upperNeckPitch",
                "-o",
                str(out),
            ]
        )
        == 0
    )
    R = rows(out)
    assert [r["status"] for r in R] == ["ok", "ok"]
    assert all(float(r["pointing_error"]) <= 1e-6 for r in R)
    assert len([c for c in R[0] if c.startswith("q_root_joint_")]) == 7
