"""One aiming contract: the instrument form (``Theodolite.aim``, ``aim``, ``aim_exact``,
``aim_linear``) and the chain form (``ChainAimer.aim``, ``look_at``) accept and refuse the
same face / method / face_rule / verify values with the same message, and the face rule
(``"strict"`` / ``"prefer"``) gives the same rows on an instrument with limits and on the chain
built from that instrument's URDF."""

from __future__ import annotations

import numpy as np
import pytest

from ntheo_pin import ChainAimer, Theodolite, aim
from ntheo_pin.core.kinematics import wrap_angle
from ntheo_pin.errors import SolverError
from ntheo_pin.solve.exact import aim_exact
from ntheo_pin.solve.linear import aim_linear
from ntheo_pin.solve.result import AimResult

T_MM = np.array([[2000.0, 1500.0, 3000.0], [-3000.0, 400.0, 2500.0]])

#: (face, method, face_rule, verify) -> the message both forms must give (None: accepted).
CASES = [
    ((1, "exact", "strict", "poe"), None),
    ((2, "linear", "prefer", "pinocchio"), None),
    (("all", "exact", "strict", "poe"), None),
    ((1, None, "strict", "poe"), None),
    ((1.0, "exact", "strict", "poe"), "face must be 1, 2 or 'all', got 1.0"),
    ((True, "exact", "strict", "poe"), "face must be 1, 2 or 'all', got True"),
    ((np.int64(1), "exact", "strict", "poe"), "face must be 1, 2 or 'all', got np.int64(1)"),
    ((3, "exact", "strict", "poe"), "face must be 1, 2 or 'all', got 3"),
    (("1", "exact", "strict", "poe"), "face must be 1, 2 or 'all', got '1'"),
    ((1, "newton", "strict", "poe"), "unknown method 'newton'; use 'exact' or 'linear'"),
    ((1, "EXACT", "strict", "poe"), "unknown method 'EXACT'; use 'exact' or 'linear'"),
    (("all", "linear", "strict", "poe"), "face='all' needs method='exact'"),
    ((1, "exact", "nearest", "poe"), "unknown face_rule 'nearest'; use 'strict' or 'prefer'"),
    ((1, "exact", "strict", "fk"), "unknown verify 'fk'; use 'poe' or 'pinocchio'"),
]


@pytest.fixture(scope="module")
def limited(tmp_path_factory) -> tuple[Theodolite, ChainAimer]:
    """The paper's instrument with tilt limits that cut into both faces, and its URDF chain."""
    base = Theodolite.paper()
    theo = Theodolite.from_axes(
        base.vertical.direction,
        base.vertical.point,
        base.horizontal.direction,
        base.horizontal.point,
        base.laser.direction,
        base.laser.point,
        name="limited",
        horizontal_limits=(0.6, 3.6),
    )
    path = tmp_path_factory.mktemp("contract") / "limited.urdf"
    theo.to_urdf(path)
    return theo, ChainAimer.from_urdf(path, joints=("vertical", "horizontal"), frame="laser")


def _outcome(call):
    try:
        res = call()
    except SolverError as exc:
        return str(exc)
    assert isinstance(res, AimResult)
    return None


@pytest.mark.parametrize(("options", "message"), CASES)
def test_both_forms_accept_and_refuse_alike(limited, options, message):
    theo, chain = limited
    face, method, face_rule, verify = options
    chain_method = "exact" if method is None else method  # the chain's default spelt out
    instrument = _outcome(lambda: theo.aim(T_MM, face, method, face_rule=face_rule))
    function = _outcome(lambda: aim(theo, T_MM, face, method, face_rule=face_rule))
    chained = _outcome(lambda: chain.aim(T_MM * 1e-3, face, method=chain_method, face_rule=face_rule, verify=verify))
    if verify == "poe":  # the instrument form has no verify: only the chain sees a bad one
        assert instrument == function == chained == message
    else:
        assert chained == message
        assert instrument == function == (None if message and "verify" in message else message)


def test_chain_method_none_is_the_default(limited):
    theo, chain = limited
    a = chain.aim(T_MM * 1e-3, 1, method=None)
    b = chain.aim(T_MM * 1e-3, 1)
    assert a.method == b.method == "exact"
    np.testing.assert_array_equal(a.theta, b.theta)


@pytest.mark.parametrize(
    ("face", "message"),
    [
        (1.0, "face must be 1, 2 or 'all', got 1.0"),
        ("all", "face='all' needs method='exact'"),
        (5, "face must be 1, 2 or 'all', got 5"),
    ],
)
def test_method_functions_and_look_at_give_the_same_messages(limited, face, message):
    theo, chain = limited
    with pytest.raises(SolverError) as lin:
        aim_linear(theo, T_MM, face=face)
    assert str(lin.value) == message
    if face != "all":
        with pytest.raises(SolverError) as ex:
            aim_exact(theo, T_MM, face=face)
        assert str(ex.value) == message
        with pytest.raises(SolverError) as look:
            chain.look_at(T_MM[0] * 1e-3, face=face)
        assert str(look.value) == message


def test_aim_result_method_defaults_to_exact():
    z = np.zeros(0)
    res = AimResult(
        theta=np.zeros((0, 2)),
        residual=z,
        range=z,
        iterations=z,
        status=z,
        face=z,
        index=z,
        axis_distance=z,
        targets=np.zeros((0, 3)),
    )
    assert res.method == "exact"


def _targets(theo: Theodolite, n: int = 60) -> np.ndarray:
    """Targets hit by beams of both faces, with theta2 in and out of the limits (0.6, 3.6)."""
    rng = np.random.default_rng(23)
    theta = np.column_stack([rng.uniform(-np.pi, np.pi, n), rng.uniform(-np.pi, np.pi, n)])
    P, V = theo.forward(theta)
    return P + rng.uniform(1500.0, 6000.0, n)[:, None] * V


@pytest.mark.parametrize("method", ["exact", "linear"])
@pytest.mark.parametrize("face", [1, 2])
@pytest.mark.parametrize("face_rule", ["strict", "prefer"])
def test_face_rule_is_the_same_on_instrument_and_chain(limited, method, face, face_rule):
    theo, chain = limited
    T = _targets(theo)
    a = theo.aim(T, face, method, face_rule=face_rule)
    b = chain.aim(T * 1e-3, face, method=method, face_rule=face_rule)
    assert a.status.tolist() == b.status.tolist()
    np.testing.assert_array_equal(a.face, b.face)
    ok = a.ok
    assert 0 < ok.sum() < len(T)  # the limits cut: both outcomes are tested
    assert np.abs(wrap_angle(a.theta[ok] - b.theta[ok])).max() <= 1e-9
    lo, hi = theo.horizontal_limits
    assert np.all((b.theta[:, 1] >= lo - 1e-12) & (b.theta[:, 1] <= hi + 1e-12))
    bad = ~ok
    assert np.all(a.face[bad] == 0)
    assert np.all(b.face[bad] == 0)
    assert np.all(a.pointing_error[bad] > 0)
    assert np.all(b.pointing_error[bad] > 0)
    if face_rule == "strict":
        assert np.all(a.face[ok] == face)
    elif face == 2:  # the limits (0.6, 3.6) lie mostly on face 1: rows move there
        assert set(a.face[ok].tolist()) == {1, 2}


def test_prefer_keeps_every_strict_row_and_fills_others(limited):
    theo, chain = limited
    T = _targets(theo)
    for form, TT in ((theo.aim, T), (chain.aim, T * 1e-3)):
        strict = form(TT, 2, face_rule="strict")
        prefer = form(TT, 2, face_rule="prefer")
        np.testing.assert_array_equal(prefer.theta[strict.ok], strict.theta[strict.ok])
        assert prefer.ok.sum() > strict.ok.sum()
        moved = prefer.ok & ~strict.ok
        assert np.all(prefer.face[moved] == 1)


def test_look_at_takes_the_face_rule(limited):
    theo, chain = limited
    T = _targets(theo)
    strict = theo.aim(T, 2, face_rule="strict")
    prefer = theo.aim(T, 2, face_rule="prefer")
    i = int(np.flatnonzero((strict.status == "out_of_limits") & prefer.ok)[0])
    _, one = chain.look_at(T[i] * 1e-3, face=2, face_rule="strict")
    assert one.status.tolist() == ["out_of_limits"]
    assert one.face.tolist() == [0]
    _, one = chain.look_at(T[i] * 1e-3, face=2)
    assert one.status.tolist() == ["ok"]
    assert one.face.tolist() == [1]


def test_face_all_is_the_same_on_instrument_and_chain(limited):
    theo, chain = limited
    T = _targets(theo)
    a = theo.aim(T, "all")
    b = chain.aim(T * 1e-3, "all")
    assert a.index.tolist() == b.index.tolist()
    assert a.status.tolist() == b.status.tolist()
    np.testing.assert_array_equal(a.face, b.face)
    ok = a.ok
    assert np.abs(wrap_angle(a.theta[ok] - b.theta[ok])).max() <= 1e-9
    out = a.status == "out_of_limits"
    assert out.any()
    assert np.all(a.face[out] == 0)
    assert np.all(a.pointing_error[out] > 0)
    # the best in-limit pointing of either face: the same angle off on both forms
    np.testing.assert_allclose(a.pointing_error[out], b.pointing_error[out], rtol=0, atol=1e-7)


def test_cli_says_the_face_all_refusal_in_option_words(tmp_path, capsys):
    from ntheo_pin.cli.main import main

    csv = tmp_path / "t.csv"
    csv.write_text("x,y,z\n2000.0,1500.0,3000.0\n")
    rc = main(["aim", str(csv), "--face", "all", "--method", "linear"])
    err = capsys.readouterr().err
    assert rc == 2
    assert "ntheo: error: --face all needs --method exact" in err
    assert "face='all'" not in err


def test_cli_words_only_rewrites_the_python_phrases():
    from ntheo_pin.cli.common import CLI_WORDS, cli_words

    for python, cli in CLI_WORDS:
        assert cli_words(f"x: {python}") == f"x: {cli}"
        assert "=" not in cli
    assert cli_words("face must be 1, 2 or 'all', got 3") == "face must be 1, 2 or 'all', got 3"


def test_view_summary_names_the_faces_of_the_rows():
    from types import SimpleNamespace

    from ntheo_pin.cli.view import faces_text

    def res(faces, statuses):
        return SimpleNamespace(face=np.array(faces), status=np.array(statuses))

    assert faces_text(res([2, 2, 2, 2], ["ok"] * 4)) == "face 2"  # TIAGo's head, asked face 1
    assert faces_text(res([1, 2, 0], ["ok", "ok", "unreachable"])) == "faces 1 and 2"
    assert faces_text(res([0], ["out_of_limits"])) == "no face"
