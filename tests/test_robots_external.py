"""Robots from outside example-robot-data: URDF and xacro from pip packages, mimic joints,
refusals in robot words, and the robot view's beams and camera.

The robots come from two pip packages of the ``test`` extra (so CI runs these tests; each
is skipped, with the package named, only where it is missing):

* pybullet's ``pybullet_data``: KUKA iiwa (``kuka_iiwa/model.urdf``), Franka Panda
  (``franka_panda/panda.urdf``, one mimic finger);
* rtb-data 1.1.0 (``rtbdata/xacro/``): Fetch's head (``fetch_description/robots/fetch_camera.urdf``), and
  the xacro sources of PR2 (``pr2_description/robots/pr2.urdf.xacro``: macros, properties,
  ``$(find pr2_description)``, includes, 6 mimic joints) and UR5.

Every answer is checked with an independent Pinocchio forward kinematics built here (for a
xacro: expanded here by xacrodoc directly, then ``pin.buildModelFromXML``), never with
ntheo_pin's own lines.  Tolerances: a miss of 1e-9 relative to max(1 m, |target|) (the
solver's answers are exact to rounding; 1e-9 leaves room for the FK's own rounding); an
out-of-limits pointing no worse than a 121 x 121 grid over the limits + 1e-6 rad (the grid's
own step would allow more; the best pointing refines below it).
"""

from __future__ import annotations

import os
import shutil
import sys

import numpy as np
import pinocchio as pin
import pytest

from ntheo_pin import ChainAimer
from ntheo_pin.cli.main import main
from ntheo_pin.errors import InputFileError
from ntheo_pin.robot.hints import ChainWarning

HERE = os.path.dirname(os.path.abspath(__file__))
PTU = os.path.join(HERE, "data", "xacro")
PTU_XACRO = os.path.join(PTU, "ptu_description", "urdf", "ptu.urdf.xacro")
AXES = {"x": (1, 0, 0), "y": (0, 1, 0), "z": (0, 0, 1)}
MISS_REL = 1e-9


def _pybullet_data() -> str:
    pd = pytest.importorskip("pybullet_data", reason="pybullet (pip install pybullet) not installed")
    return pd.getDataPath()


def _rtb_xacro() -> str:
    rtb = pytest.importorskip("rtbdata", reason="rtb-data (pip install rtb-data==1.1.0) not installed")
    return os.path.join(os.path.dirname(rtb.__file__), "xacro")


def _xacrodoc():
    return pytest.importorskip("xacrodoc", reason="xacrodoc (pip install 'ntheo_pin[xacro]') not installed")


def _expand_here(path: str, packages_map: dict) -> str:
    """A xacro file expanded by xacrodoc directly (not through ntheo_pin)."""
    xd = _xacrodoc()
    from xacrodoc import packages

    packages.reset()
    cwd = os.getcwd()
    try:
        packages.update_package_cache(packages_map)
        os.chdir(os.path.dirname(path))  # xacrodoc alone takes relative includes from the cwd
        return xd.XacroDoc.from_file(path, resolve_packages=False).to_urdf_string()
    finally:
        os.chdir(cwd)
        packages.reset()


class FK:
    """The ray of a frame by Pinocchio, from a model built here."""

    def __init__(self, model, frame: str, axis: str, joints) -> None:
        self.model, self.data = model, model.createData()
        self.fid = model.getFrameId(frame)
        assert self.fid < model.nframes
        self.axis = np.array(AXES[axis], dtype=float)
        self.jq = [model.joints[model.getJointId(n)] for n in joints]

    def ray(self, q):
        pin.framesForwardKinematics(self.model, self.data, q)
        M = self.data.oMf[self.fid]
        return M.translation.copy(), M.rotation @ self.axis

    def set_head(self, q, th):
        q = q.copy()
        for j, t in zip(self.jq, th, strict=True):
            if j.nq == 2:
                q[j.idx_q : j.idx_q + 2] = np.cos(t), np.sin(t)
            else:
                q[j.idx_q] = t
        return q

    def limits(self):
        return np.array(
            [
                (-np.pi, np.pi)
                if j.nq == 2
                else (self.model.lowerPositionLimit[j.idx_q], self.model.upperPositionLimit[j.idx_q])
                for j in self.jq
            ]
        )

    def posture(self, rng):
        """Every bounded 1-dof joint at a random in-limit value, continuous ones at a random angle."""
        q = pin.neutral(self.model)
        for jid in range(1, self.model.njoints):
            j = self.model.joints[jid]
            if j.nv != 1 or j.nq == 0:
                continue
            if j.nq == 2:
                t = rng.uniform(-np.pi, np.pi)
                q[j.idx_q : j.idx_q + 2] = np.cos(t), np.sin(t)
                continue
            lo, hi = self.model.lowerPositionLimit[j.idx_q], self.model.upperPositionLimit[j.idx_q]
            if np.isfinite(lo) and np.isfinite(hi) and j.shortname() != "JointModelMimic":
                q[j.idx_q] = rng.uniform(lo, hi)
        return q


def _robots():
    """(name, path or None, builder of (chain, fk)) per robot; paths resolved lazily (skips)."""

    def pyb(rel, joints, frame, axis):
        def make():
            path = os.path.join(_pybullet_data(), rel)
            chain = ChainAimer.from_urdf(path, joints, frame, axis)
            model = pin.buildModelFromUrdf(path, mimic=chain.mimic)
            return chain, FK(model, frame, axis, joints)

        return make

    def fetch():
        path = os.path.join(_rtb_xacro(), "fetch_description", "robots", "fetch_camera.urdf")
        joints = ("head_pan_joint", "head_tilt_joint")
        chain = ChainAimer.from_urdf(path, joints, "head_camera_link", "x")
        return chain, FK(pin.buildModelFromUrdf(path, mimic=chain.mimic), "head_camera_link", "x", joints)

    def pr2():
        X = _rtb_xacro()
        _xacrodoc()
        path = os.path.join(X, "pr2_description", "robots", "pr2.urdf.xacro")
        joints = ("head_pan_joint", "head_tilt_joint")
        chain = ChainAimer.from_urdf(path, joints, "high_def_optical_frame", "z", package_dirs=[X])
        text = _expand_here(path, {"pr2_description": os.path.join(X, "pr2_description")})
        model = pin.buildModelFromXML(text, mimic=True)
        return chain, FK(model, "high_def_optical_frame", "z", joints)

    def ur5():
        X = _rtb_xacro()
        _xacrodoc()
        path = os.path.join(X, "ur_description", "urdf", "ur5_robot.urdf.xacro")
        joints = ("wrist_1_joint", "wrist_2_joint")
        chain = ChainAimer.from_urdf(path, joints, "tool0", "z", package_dirs=[f"ur_description={X}/ur_description"])
        text = _expand_here(path, {"ur_description": os.path.join(X, "ur_description")})
        return chain, FK(pin.buildModelFromXML(text), "tool0", "z", joints)

    return {
        "kuka_iiwa": pyb("kuka_iiwa/model.urdf", ("lbr_iiwa_joint_5", "lbr_iiwa_joint_6"), "lbr_iiwa_link_7", "z"),
        "panda": pyb("franka_panda/panda.urdf", ("panda_joint5", "panda_joint6"), "panda_hand", "z"),
        "fetch": fetch,
        "pr2_xacro": pr2,
        "ur5_xacro": ur5,
    }


ROBOTS = _robots()
_CACHE: dict = {}


def robot(name):
    if name not in _CACHE:
        _CACHE[name] = ROBOTS[name]()
    return _CACHE[name]


def _miss(fk, q, T):
    P, V = fk.ray(q)
    D = T - P
    return float(np.linalg.norm(np.cross(D, V))), float(D @ V)


@pytest.mark.parametrize("name", list(ROBOTS))
def test_random_reachable_targets_hit_by_independent_fk(name):
    chain, fk = robot(name)
    rng = np.random.default_rng(sum(map(ord, name)))
    lim = fk.limits()
    for _ in range(3):  # three random postures of the whole robot
        q = fk.posture(rng)
        th = rng.uniform(lim[:, 0], lim[:, 1], (40, 2))
        T = np.empty((len(th), 3))
        for i, t in enumerate(th):
            P, V = fk.ray(fk.set_head(q, t))
            T[i] = P + rng.uniform(0.5, 5.0) * V
        res = chain.aim(T, q=q)
        assert list(res.status) == ["ok"] * len(T), res.counts()
        head = {j.idx_q + k for j in fk.jq for k in range(j.nq)}
        rest = [i for i in range(fk.model.nq) if i not in head]
        for i, qi in enumerate(res.q):
            miss, k = _miss(fk, qi, T[i])
            assert miss <= MISS_REL * max(1.0, float(np.linalg.norm(T[i])))
            assert k > 0
            assert np.all(res.theta[i] >= lim[:, 0] - 1e-12)
            assert np.all(res.theta[i] <= lim[:, 1] + 1e-12)
            np.testing.assert_array_equal(qi[rest], q[rest])  # the rest of the body untouched


def _grid_best(fk, q, T, n=121):
    lim = fk.limits()
    a = np.linspace(lim[0, 0], lim[0, 1], n)
    b = np.linspace(lim[1, 0], lim[1, 1], n)
    best = np.inf
    for t1 in a:
        for t2 in b:
            P, V = fk.ray(fk.set_head(q, (t1, t2)))
            D = T - P
            best = min(best, float(np.arctan2(np.linalg.norm(np.cross(D, V)), D @ V)))
    return best


@pytest.mark.parametrize("name", ["kuka_iiwa", "panda", "fetch", "pr2_xacro"])
def test_out_of_limits_targets_point_no_worse_than_a_grid(name):
    chain, fk = robot(name)
    q = pin.neutral(fk.model)
    P, V = fk.ray(q)
    # far behind the ray's frame at rest (off the joints' axes) and far below: beyond what
    # the two joints reach (targets on the pan axis are not tested here)
    side = np.cross(V, [0.3, 0.4, 0.5])
    targets = np.array([P - 3.0 * V + 0.7 * side / np.linalg.norm(side), P + np.array([0.0, 0.7, -40.0])])
    res = chain.aim(targets, q=q)
    for i, T in enumerate(targets):
        if res.status[i] == "ok":
            miss, k = _miss(fk, res.q[i], T)
            assert miss <= MISS_REL * max(1.0, float(np.linalg.norm(T)))
            assert k > 0
            continue
        assert res.status[i] in ("out_of_limits", "unreachable")
        lim = fk.limits()
        assert np.all(res.theta[i] >= lim[:, 0] - 1e-12)
        assert np.all(res.theta[i] <= lim[:, 1] + 1e-12)
        miss, k = _miss(fk, res.q[i], T)
        err = float(np.arctan2(miss, k))
        assert err <= _grid_best(fk, q, T, 61 if name == "pr2_xacro" else 121) + 1e-6
        assert abs(err - float(res.pointing_error[i])) <= 1e-9  # the reported error is the FK's


# ----------------------------------------------------------------------------- xacro
def test_small_xacro_with_macros_properties_find_and_includes():
    _xacrodoc()
    dirs = [f"ptu_parts={PTU}/parts"]
    chain = ChainAimer.from_urdf(PTU_XACRO, ("pan", "tilt"), "cam_optical_frame", "z", package_dirs=dirs)
    # the expansion, by xacrodoc here: the same model (properties, ${pi/3} limits, macro frames)
    text = _expand_here(PTU_XACRO, {"ptu_parts": f"{PTU}/parts", "ptu_description": f"{PTU}/ptu_description"})
    model = pin.buildModelFromXML(text, mimic=True)
    assert chain.model.nq == model.nq == 3
    assert chain.mimic
    np.testing.assert_allclose(chain.limits[1], [-np.pi / 3, np.pi / 3], rtol=0, atol=1e-15)
    fk = FK(model, "cam_optical_frame", "z", ("pan", "tilt"))
    rng = np.random.default_rng(5)
    th = rng.uniform([-3, -1], [3, 1], (30, 2))
    T = np.array(
        [
            sum(fk.ray(fk.set_head(pin.neutral(model), t)) * np.array([[1.0], [d]]))
            for t, d in zip(th, rng.uniform(0.3, 4, 30), strict=True)
        ]
    )
    res = chain.aim(T)
    assert list(res.status) == ["ok"] * 30
    for i in range(30):
        miss, k = _miss(fk, res.q[i], T[i])
        assert miss <= MISS_REL * max(1.0, np.linalg.norm(T[i]))
        assert k > 0


def test_package_dir_forms_find_the_same_packages(tmp_path):
    _xacrodoc()
    # a plain folder holding the packages: 'ptu_parts' is only a folder name there (no
    # package.xml), so copy it under that name; ptu_description has a package.xml
    shutil.copytree(f"{PTU}/parts", tmp_path / "ptu_parts")
    a = ChainAimer.from_urdf(PTU_XACRO, ("pan", "tilt"), "cam_optical_frame", "z", package_dirs=[str(tmp_path)])
    b = ChainAimer.from_urdf(
        PTU_XACRO, ("pan", "tilt"), "cam_optical_frame", "z", package_dirs=[f"ptu_parts={PTU}/parts"]
    )
    np.testing.assert_array_equal(a.posture().L, b.posture().L)
    from ntheo_pin.robot.urdf_read import resolve_mesh_filename

    want = os.path.abspath(f"{PTU}/parts/meshes/camera.stl")
    assert resolve_mesh_filename("package://ptu_parts/meshes/camera.stl", None, [f"ptu_parts={PTU}/parts"]) == want
    # a package found by its package.xml name in a folder of another name
    (tmp_path / "other").mkdir()
    shutil.copytree(f"{PTU}/ptu_description", tmp_path / "other" / "renamed")
    assert resolve_mesh_filename("package://ptu_description/package.xml", None, [str(tmp_path / "other")]) == str(
        tmp_path / "other" / "renamed" / "package.xml"
    )


def test_xacro_errors_name_the_package_the_extra_and_refuse_a_doctype(tmp_path, monkeypatch):
    _xacrodoc()
    with pytest.raises(InputFileError, match=r"package 'ptu_parts'.*--package-dir ptu_parts=DIR"):
        ChainAimer.from_urdf(PTU_XACRO, ("pan", "tilt"), "cam_optical_frame", "z")
    bad = tmp_path / "x.urdf.xacro"
    bad.write_text(
        '<?xml version="1.0"?>\n<!DOCTYPE robot [<!ENTITY e "x">]>\n'
        '<robot name="r" xmlns:xacro="http://www.ros.org/wiki/xacro"><link name="a"/></robot>'
    )
    with pytest.raises(InputFileError, match="DOCTYPE"):
        ChainAimer.from_urdf(bad, ("a", "b"), "a")
    broken = tmp_path / "y.urdf.xacro"
    broken.write_text(
        '<robot name="r" xmlns:xacro="http://www.ros.org/wiki/xacro"><link name="${undefined_property}"/></robot>'
    )
    with pytest.raises(InputFileError, match=r"y\.urdf\.xacro: cannot expand xacro.*undefined_property"):
        ChainAimer.from_urdf(broken, ("a", "b"), "a")
    monkeypatch.setitem(sys.modules, "xacrodoc", None)  # as if the extra were not installed
    with pytest.raises(InputFileError, match=r"pip install 'ntheo_pin\[xacro\]'"):
        ChainAimer.from_urdf(PTU_XACRO, ("pan", "tilt"), "cam_optical_frame", "z")


def test_cli_aim_on_a_xacro_with_package_dir(tmp_path, capsys):
    _xacrodoc()
    csv = tmp_path / "t.csv"
    csv.write_text("x,y,z\n2.0,1.0,0.9\n-2.0,0.0,0.5\n")
    out = tmp_path / "o.csv"
    args = [
        "aim",
        str(csv),
        "--urdf",
        PTU_XACRO,
        "--joints",
        "pan",
        "tilt",
        "--frame",
        "cam_optical_frame",
        "--axis",
        "z",
        "-o",
        str(out),
    ]
    assert main(args + ["--package-dir", f"ptu_parts={PTU}/parts"]) == 0
    assert out.read_text().count(",ok,") == 2
    out.unlink()
    assert main(args) == 2  # $(find ptu_parts) not given
    assert "--package-dir ptu_parts=DIR" in capsys.readouterr().err
    assert not out.exists()


def test_view_of_a_xacro_draws_its_package_mesh(tmp_path, capsys):
    _xacrodoc()
    csv = tmp_path / "t.csv"
    csv.write_text("x,y,z\n2.0,1.0,0.9\n")
    page = tmp_path / "p.html"
    assert (
        main(
            [
                "view",
                str(csv),
                "--urdf",
                PTU_XACRO,
                "--joints",
                "pan",
                "tilt",
                "--frame",
                "cam_optical_frame",
                "--axis",
                "z",
                "--package-dir",
                f"ptu_parts={PTU}/parts",
                "--html",
                str(page),
            ]
        )
        == 0
    )
    err = capsys.readouterr().err
    assert "not found" not in err
    assert "4 visual geometries" in err
    assert page.stat().st_size > 1000


# ----------------------------------------------------------------------------- mimic joints
def test_q0_of_either_model_length_is_taken_and_said(tmp_path, capsys):
    _xacrodoc()
    X = _rtb_xacro()
    path = os.path.join(X, "pr2_description", "robots", "pr2.urdf.xacro")
    chain, fk = robot("pr2_xacro")
    assert chain.mimic
    assert chain.model.nq == 58
    csv = tmp_path / "t.csv"
    csv.write_text("x,y,z\n3.0,1.0,1.5\n")
    common = [
        "aim",
        str(csv),
        "--urdf",
        path,
        "--package-dir",
        X,
        "--joints",
        "head_pan_joint",
        "head_tilt_joint",
        "--frame",
        "high_def_optical_frame",
        "--axis",
        "z",
    ]
    for n, said in ((58, "mimic-aware model"), (64, "q0 has 64 values")):
        q0 = tmp_path / f"q{n}.json"
        q = pin.neutral(
            pin.buildModelFromXML(_expand_here(path, {"pr2_description": f"{X}/pr2_description"}), mimic=(n == 58))
        )
        assert q.size == n
        q0.write_text("[" + ", ".join(repr(float(v)) for v in q) + "]")
        assert main(common + ["--q0", str(q0), "-o", str(tmp_path / "o.csv")]) == 0
        assert said in capsys.readouterr().err
    with pytest.raises(InputFileError, match=r"q0: q must have shape \(58,\).*mimic joint"):
        ChainAimer.from_urdf(
            path,
            ("head_pan_joint", "head_tilt_joint"),
            "high_def_optical_frame",
            "z",
            q0=np.zeros(60),
            package_dirs=[X],
        )


def test_panda_mimic_finger_has_no_q_entry():
    chain, fk = robot("panda")
    independent = pin.buildModelFromUrdf(os.path.join(_pybullet_data(), "franka_panda/panda.urdf"))
    assert chain.mimic
    assert chain.model.nq == independent.nq - 1
    assert "1 mimic joint" in chain.model_note


# ----------------------------------------------------------------------------- robot words
@pytest.mark.parametrize(
    ("rel", "joints", "frame", "fix"),
    [
        (
            "kuka_iiwa/model.urdf",
            ("lbr_iiwa_joint_6", "lbr_iiwa_joint_7"),
            "lbr_iiwa_link_7",
            "--joints lbr_iiwa_joint_5 lbr_iiwa_joint_6",
        ),
        (
            "franka_panda/panda.urdf",
            ("panda_joint6", "panda_joint7"),
            "panda_hand",
            "--joints panda_joint5 panda_joint6",
        ),
    ],
)
def test_wrist_joints_6_7_are_refused_in_robot_words(rel, joints, frame, fix):
    path = os.path.join(_pybullet_data(), rel)
    with pytest.raises(InputFileError) as err:
        ChainAimer.from_urdf(path, joints, frame, "z")
    msg = str(err.value)
    assert f"joint '{joints[1]}' turns frame '{frame}' about its own z axis" in msg
    assert "the beam does not move" in msg
    assert "choose the two joints before it" in msg
    assert fix in msg
    assert "horizontal axis" not in msg
    ChainAimer.from_urdf(path, tuple(fix.split()[1:]), frame, "z")  # the suggestion aims


def test_optical_frame_axis_hints():
    X = _rtb_xacro()
    _xacrodoc()
    path = os.path.join(X, "pr2_description", "robots", "pr2.urdf.xacro")
    joints = ("head_pan_joint", "head_tilt_joint")
    with pytest.raises(InputFileError, match=r"optical frame \(REP 103.*use --axis z"):
        ChainAimer.from_urdf(path, joints, "high_def_optical_frame", "x", package_dirs=[X])
    with pytest.warns(ChainWarning, match=r"--axis y aims a side axis.*use --axis z"):
        ChainAimer.from_urdf(path, joints, "high_def_optical_frame", "y", package_dirs=[X])


def test_cli_prints_a_chain_warning_once(tmp_path, capsys):
    _xacrodoc()
    csv = tmp_path / "t.csv"
    csv.write_text("x,y,z\n0.5,0.0,3.0\n")
    assert main(
        [
            "aim",
            str(csv),
            "--urdf",
            PTU_XACRO,
            "--joints",
            "pan",
            "tilt",
            "--frame",
            "cam_optical_frame",
            "--axis",
            "-y",
            "--package-dir",
            f"ptu_parts={PTU}/parts",
            "-o",
            str(tmp_path / "o.csv"),
        ]
    ) in (0, 3)
    err = capsys.readouterr().err
    assert err.count("ntheo aim: warning: frame 'cam_optical_frame' is an optical frame") == 1


def test_beam_near_the_tilt_axis_is_a_warning(tmp_path):
    rot = np.radians(6.0)  # the camera's x axis 6 deg from the tilt axis (y)
    urdf = tmp_path / "near.urdf"
    urdf.write_text(f"""<robot name="near">
  <link name="base"/><link name="pan_link"/><link name="tilt_link"/><link name="cam"/>
  <joint name="pan" type="revolute"><parent link="base"/><child link="pan_link"/>
    <axis xyz="0 0 1"/><limit lower="-3" upper="3" effort="1" velocity="1"/></joint>
  <joint name="tilt" type="revolute"><parent link="pan_link"/><child link="tilt_link"/>
    <origin xyz="0 0 0.1"/><axis xyz="0 1 0"/><limit lower="-1" upper="1" effort="1" velocity="1"/></joint>
  <joint name="cam_joint" type="fixed"><parent link="tilt_link"/><child link="cam"/>
    <origin rpy="0 0 {float(np.pi / 2 - rot)!r}"/></joint>
</robot>""")
    with pytest.warns(ChainWarning, match=r"is 6 deg from the axis of joint 'tilt'"):
        ChainAimer.from_urdf(urdf, ("pan", "tilt"), "cam", "x")


@pytest.mark.parametrize(
    ("joints", "words"),
    [
        (("tilt", "pan"), "give the joint nearer the root first: --joints pan tilt"),
        (("pan", "pan"), "same joint 'pan'"),
        (("pan", "cam_blade_a_joint"), "frame 'cam_optical_frame' is not moved by joint 'cam_blade_a_joint'"),
    ],
)
def test_structure_refusals_name_joints_and_suggest(joints, words):
    _xacrodoc()
    with pytest.raises(InputFileError) as err:
        ChainAimer.from_urdf(PTU_XACRO, joints, "cam_optical_frame", "z", package_dirs=[f"ptu_parts={PTU}/parts"])
    assert words in str(err.value)


def test_missing_example_robot_data_says_pip_install(monkeypatch):
    from ntheo_pin.robot import urdf_read

    monkeypatch.setattr(urdf_read, "example_robot_data_share", lambda: None)
    with pytest.raises(InputFileError, match="pip install example-robot-data"):
        ChainAimer.from_urdf(
            "package://example-robot-data/robots/tiago_description/robots/tiago_no_hand.urdf",
            ("head_1_joint", "head_2_joint"),
            "xtion_rgb_optical_frame",
            "z",
        )


# ----------------------------------------------------------------------------- the view
def test_view_draws_best_effort_beams_and_frames_the_robot():
    from ntheo_pin.viz import robot as viz_robot

    chain, fk = robot("fetch")
    q = pin.neutral(fk.model)
    P, V = fk.ray(fk.set_head(q, (0.4, 0.3)))
    # one reachable target (on the ray of in-limit head angles), one far behind it (out of
    # reach, off the joints' axes), both about 6 m away
    side = np.cross(V, [0.3, 0.4, 0.5])
    T = np.array([P + 6.0 * V, P - 6.0 * V + 1.5 * side / np.linalg.norm(side)])
    res = chain.aim(T, q=q)
    assert res.status[0] == "ok"
    assert res.status[1] != "ok"
    gmodel = pin.GeometryModel()  # no meshes needed for the beams and the camera

    class Recorder:
        def __getitem__(self, key):
            return self

        def __getattr__(self, name):
            return lambda *a, **k: None

    scene = viz_robot.draw_robot_aimed(Recorder(), chain, res, gmodel, animate=False)
    for i in range(2):  # each beam runs along the FK ray of the returned q
        Pi, Vi = fk.ray(res.q[i])
        np.testing.assert_allclose(scene.ray_origin[i], Pi, atol=1e-12)
        np.testing.assert_allclose(scene.beam_end[i], Pi + np.linalg.norm(T[i] - Pi) * Vi, atol=1e-9)
    np.testing.assert_allclose(scene.beam_end[0], T[0], atol=1e-9)
    assert np.linalg.norm(scene.beam_end[1] - T[1]) > 1.0  # not a line to the target
    # the camera frames the robot's head, not the 6 m targets: closer than the
    # distance that frames every target
    from ntheo_pin.viz.scene import fit_distance, unit

    all_in = fit_distance(np.concatenate([T, scene.ray_origin]), unit(np.array([1.3, -1.0, 0.55])), pad=0.1)
    assert np.linalg.norm(scene.camera) < 0.75 * all_in
