"""Hostile files: output onto input, abandoned temporaries, owner and mode, sizes, bad numbers.

An output onto an input, the temporaries of a killed writer, inputs over the
size limit, numbers out of range (``experiment --seed -1``, a ``.npy`` header
with a negative dimension), the owner and mode of a replaced file and
``res.targets``.  In process through ``ntheo_pin.cli.main``
(captured by capsys), or a child process where a process must die without
cleaning up.  No wall-clock assertion; no sleep.
"""

from __future__ import annotations

import os
import re
import signal
import struct
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from helpers import run_cli, temporaries

from ntheo_pin import Theodolite
from ntheo_pin.files import atomic

ROOT = Path(__file__).resolve().parents[1]
EX = ROOT / "docs" / "example"
PAN_TILT = ROOT / "tests" / "data" / "pan_tilt.urdf"
CHAIN = ["--joints", "head_pan", "head_tilt", "--frame", "camera_link", "--axis", "x"]
TARGETS = "x,y,z\n1000,2000,500\n-3000,1500,800\n"


def env() -> dict:
    return dict(
        os.environ,
        PYTHONPATH=os.pathsep.join([str(ROOT)] + [p for p in os.environ.get("PYTHONPATH", "").split(os.pathsep) if p]),
    )


@pytest.fixture
def targets(tmp_path) -> Path:
    p = tmp_path / "t.csv"
    p.write_text(TARGETS)
    return p


# =================================== an output onto one of the command's inputs
def _refused(rc, out, err, path: Path, before: bytes) -> None:
    assert rc == 2, err
    assert "is the input" in err, err
    assert "the same file" in err, err
    assert out == "", "work was done before the refusal"
    assert path.read_bytes() == before, f"{path} was modified"
    assert temporaries(path.parent) == []


def test_aim_output_onto_its_targets(targets, capsys):
    before = targets.read_bytes()
    _refused(*run_cli(["aim", targets, "-o", targets], capsys), targets, before)


def test_aim_output_onto_its_targets_through_a_symlink(targets, tmp_path, capsys):
    link = tmp_path / "link.csv"
    link.symlink_to(targets)
    before = targets.read_bytes()
    _refused(*run_cli(["aim", targets, "-o", link], capsys), targets, before)
    assert link.is_symlink()


def test_aim_output_onto_its_targets_through_a_hard_link(targets, tmp_path, capsys):
    hard = tmp_path / "hard.csv"
    os.link(targets, hard)
    before = targets.read_bytes()
    _refused(*run_cli(["aim", hard, "-o", targets], capsys), targets, before)


def test_aim_npy_output_onto_its_npy_targets(tmp_path, capsys):
    t = tmp_path / "t.npy"
    np.save(t, np.array([[1000.0, 2000.0, 500.0]]))
    before = t.read_bytes()
    _refused(*run_cli(["aim", t, "-o", t], capsys), t, before)


def test_calibrate_output_onto_its_observations(tmp_path, capsys):
    obs = tmp_path / "obs.csv"
    obs.write_bytes((EX / "obs_A.csv").read_bytes())
    before = obs.read_bytes()
    _refused(*run_cli(["calibrate", obs, "-o", obs], capsys), obs, before)


def test_calibrate_report_onto_its_observations(tmp_path, capsys):
    obs = tmp_path / "obsB.csv"
    obs.write_bytes((EX / "obs_B.csv").read_bytes())
    before = obs.read_bytes()
    rc, out, err = run_cli(["calibrate", obs, "-o", tmp_path / "rep.json", "--report", obs], capsys)
    _refused(rc, out, err, obs, before)
    assert "--report" in err
    assert not (tmp_path / "rep.json").exists()


def test_urdf_output_onto_its_instrument(tmp_path, capsys):
    inst = tmp_path / "inst.json"
    inst.write_bytes((EX / "true_A.json").read_bytes())
    before = inst.read_bytes()
    _refused(*run_cli(["urdf", "--instrument", inst, "-o", inst], capsys), inst, before)


def test_view_page_onto_its_targets(targets, capsys):
    before = targets.read_bytes()
    _refused(*run_cli(["view", targets, "--html", targets], capsys), targets, before)


def test_output_beside_the_input_is_fine(targets, tmp_path, capsys):
    rc, _, err = run_cli(["aim", targets, "-o", tmp_path / "other.csv"], capsys)
    assert rc == 0, err


# =============================================== temporaries of a killed writer
def _dead_pid() -> int:
    p = subprocess.Popen([sys.executable, "-c", "pass"])
    p.wait()
    return p.pid


def test_temporary_name_carries_pid_and_start_time(tmp_path):
    outs = atomic.Outputs()
    out = outs.add(tmp_path / "out.csv")
    assert out is not None
    out.write(b"x")
    (name,) = temporaries(tmp_path)
    m = re.fullmatch(r"\.tmp-([0-9]+)-([0-9]+)-[0-9a-f]+-out\.csv", name)
    assert m, name
    assert int(m.group(1)) == os.getpid()
    with open(f"/proc/{os.getpid()}/stat", "rb") as fh:
        start = int(fh.read().rsplit(b")", 1)[1].split()[19])
    assert int(m.group(2)) == start
    outs.discard()
    assert temporaries(tmp_path) == []


def test_a_killed_writers_temporary_is_removed_by_the_next_run(targets, tmp_path, capsys):
    dest = tmp_path / "out.csv"
    code = (
        "import os, sys; from ntheo_pin.files.atomic import Outputs; o = Outputs(); "
        "out = o.add(sys.argv[1]); out.write(b'half-written'); out.file.flush(); os._exit(9)"
    )
    left = []
    for _ in range(2):  # each killed run leaves its temporary, removes the last one
        assert subprocess.run([sys.executable, "-c", code, str(dest)], env=env(), timeout=60).returncode == 9
        left.append(temporaries(tmp_path))
    assert len(left[0]) == 1, left
    assert len(left[1]) == 1, left
    assert left[0] != left[1], left
    other = tmp_path / f".tmp-{_dead_pid()}-1-abcdef01-other.csv"  # another destination's
    other.write_bytes(b"not ours")
    rc, _, err = run_cli(["aim", targets, "-o", dest], capsys)
    assert rc == 0, err
    assert temporaries(tmp_path) == [other.name]
    assert dest.read_text().startswith("target,x,y,z")


def test_a_live_writers_temporary_is_kept(tmp_path):
    live = tmp_path / f".tmp-{os.getpid()}-{atomic._START}-abcdef01-out.csv"
    live.write_bytes(b"being written")
    dead = tmp_path / f".tmp-{_dead_pid()}-1-abcdef02-out.csv"
    dead.write_bytes(b"abandoned")
    reused = tmp_path / ".tmp-1-1-abcdef03-out.csv"  # pid 1 runs, but started at another time
    reused.write_bytes(b"abandoned, pid reused")
    atomic.atomic_write_bytes(tmp_path / "out.csv", b"new")
    left = temporaries(tmp_path)
    assert live.name in left
    assert dead.name not in left
    if atomic._process_start(1) not in (None, 1):
        assert reused.name not in left
    assert (tmp_path / "out.csv").read_bytes() == b"new"


def test_signal_right_after_the_temporary_is_created_leaves_nothing(tmp_path, monkeypatch):
    """The race of the flaky SIGHUP test: the signal's exception between creating and registering."""
    real_open = os.open

    def interrupted_open(path, flags, *a, **kw):
        fd = real_open(path, flags, *a, **kw)
        if os.path.basename(os.fspath(path)).startswith(".tmp-"):
            raise KeyboardInterrupt  # as the CLI's handler raises it, right after creation
        return fd

    monkeypatch.setattr(os, "open", interrupted_open)
    outs = atomic.Outputs()
    out = outs.add(tmp_path / "out.npy")
    assert out is not None
    with pytest.raises(KeyboardInterrupt):
        out.write(b"x")
    monkeypatch.undo()
    atomic.remove_temporaries()  # what the CLI does on the way out
    assert temporaries(tmp_path) == []


def test_signal_while_renaming_is_deferred_until_the_renames_are_done(tmp_path, monkeypatch):
    """A handler asking defer_signal during the renames holds the signal; it comes again after them."""
    seen: list[str] = []

    def handler(signum, frame):
        seen.append("held" if atomic.defer_signal(signum) else "delivered")

    real_replace = os.replace

    def replace_and_signal(a, b):
        signal.raise_signal(signal.SIGUSR1)  # a signal in the middle of the renames
        real_replace(a, b)
        seen.append("renamed")

    old = signal.signal(signal.SIGUSR1, handler)
    try:
        monkeypatch.setattr(os, "replace", replace_and_signal)
        with atomic.Outputs() as outs:
            for name in ("a.csv", "b.csv"):
                o = outs.add(tmp_path / name)
                assert o is not None
                o.write(b"x")
    finally:
        signal.signal(signal.SIGUSR1, old)
    assert seen.count("renamed") == 2
    assert seen[-1] == "delivered", seen
    assert seen.count("delivered") == 1, seen
    assert set(seen[:-1]) == {"held", "renamed"}, seen
    assert sorted(os.listdir(tmp_path)) == ["a.csv", "b.csv"]


# ============================ inputs over the size limit refused before reading
def test_huge_sparse_q0_npy_refused_before_reading(targets, tmp_path, capsys):
    q0 = tmp_path / "q0.npy"
    with open(q0, "wb") as fh:
        fh.truncate(4 << 30)  # 4 GiB, sparse
    rc, out, err = run_cli(["aim", targets, "--urdf", PAN_TILT, *CHAIN, "--q0", q0], capsys)
    assert rc == 2, err
    assert "q0.npy" in err
    assert "larger than the limit" in err
    assert out == ""


def test_q0_npy_of_the_right_length_is_read(targets, tmp_path, capsys):
    q0 = tmp_path / "q0.npy"
    np.save(q0, np.array([0.1, 0.2, 0.0, 0.0]))  # nq = 4
    rc, out, err = run_cli(["aim", targets, "--urdf", PAN_TILT, *CHAIN, "--q0", q0], capsys)
    assert rc in (0, 3), err


def test_experiment_huge_target_count_refused(capsys):
    rc, out, err = run_cli(["experiment", "--targets", "1000000000000"], capsys)
    assert rc == 2
    assert "--targets" in err
    assert "at most 100000" in err


def test_error_map_huge_monte_carlo_sample_count_refused(tmp_path, capsys):
    rc, out, err = run_cli(["error-map", "-o", tmp_path / "m.png", "--mc-samples", "1000000000"], capsys)
    assert rc == 2
    assert "--mc-samples" in err
    assert "1000000" in err
    assert not (tmp_path / "m.png").exists()


# ========================================================= numbers out of range
def test_experiment_negative_seed_exit_2(capsys):
    rc, out, err = run_cli(["experiment", "--seed", "-1"], capsys)
    assert rc == 2
    assert "--seed" in err
    assert ">= 0" in err
    assert "Traceback" not in err


def test_error_map_negative_seed_exit_2(tmp_path, capsys):
    rc, _, err = run_cli(["error-map", "-o", tmp_path / "m.png", "--seed", "-1"], capsys)
    assert rc == 2
    assert "--seed" in err


@pytest.mark.parametrize("shape", ["(-2, 3)", "(2, -3)", "(-1,)"])
def test_npy_header_with_a_negative_dimension_exit_2(tmp_path, capsys, shape):
    header = f"{{'descr': '<f8', 'fortran_order': False, 'shape': {shape}, }}".encode()
    header += b" " * (64 - (10 + len(header) + 1) % 64) + b"\n"
    f = tmp_path / "neg.npy"
    f.write_bytes(b"\x93NUMPY\x01\x00" + struct.pack("<H", len(header)) + header + b"\0" * 48)
    rc, out, err = run_cli(["aim", f, "-o", tmp_path / "o.csv"], capsys)
    assert rc == 2, err
    assert "negative dimension" in err
    assert "neg.npy" in err
    assert not (tmp_path / "o.csv").exists()


# ============================================ owner and mode of a replaced file
@pytest.mark.skipif(not hasattr(os, "geteuid") or os.geteuid() != 0, reason="needs root")
def test_root_replacing_nobodys_file_keeps_owner_and_mode(targets, tmp_path, capsys):
    out = tmp_path / "out.csv"
    out.write_text("old\n")
    os.chown(out, 65534, 65534)
    os.chmod(out, 0o600)
    rc, _, err = run_cli(["aim", targets, "-o", out], capsys)
    assert rc == 0, err
    st = out.stat()
    assert (st.st_uid, st.st_gid) == (65534, 65534)
    assert st.st_mode & 0o7777 == 0o600
    assert out.read_text().startswith("target,")


def test_replacing_keeps_the_mode(targets, tmp_path, capsys):
    out = tmp_path / "out.csv"
    out.write_text("old\n")
    os.chmod(out, 0o640)
    assert run_cli(["aim", targets, "-o", out], capsys)[0] == 0
    assert out.stat().st_mode & 0o7777 == 0o640


@pytest.mark.parametrize("kw", [{}, {"method": "linear"}, {"face": "all"}, {"backend": "numpy"}])
def test_result_targets_do_not_share_the_callers_array(kw):
    theo = Theodolite.paper()
    T = np.array([[1000.0, 2000.0, 500.0], [-3000.0, 1500.0, 800.0]])
    res = theo.aim(T, **kw)
    kept = res.targets.copy()
    T[:] = 0.0
    assert not np.shares_memory(res.targets, T)
    np.testing.assert_array_equal(res.targets, kept)


@pytest.mark.parametrize("face", [1, "all"])
def test_chain_result_targets_do_not_share_the_callers_array(face):
    from ntheo_pin import ChainAimer

    chain = ChainAimer.from_urdf(PAN_TILT, ("head_pan", "head_tilt"), "camera_link")
    T = np.array([[1.0, 2.0, 0.5]])
    res = chain.aim(T, face=face)
    T[:] = 7.0
    assert not np.shares_memory(res.targets, T)
    np.testing.assert_array_equal(res.targets[0], [1.0, 2.0, 0.5])


@pytest.mark.parametrize("shape", ["(1000000000000,)", "(-4,)", "(4, 1)"])
def test_q0_npy_header_that_lies_refused_without_allocating(targets, tmp_path, capsys, shape):
    header = f"{{'descr': '<f8', 'fortran_order': False, 'shape': {shape}, }}".encode()
    header += b" " * (64 - (10 + len(header) + 1) % 64) + b"\n"
    q0 = tmp_path / "q0.npy"
    q0.write_bytes(b"\x93NUMPY\x01\x00" + struct.pack("<H", len(header)) + header + b"\0" * 32)
    rc, out, err = run_cli(["aim", targets, "--urdf", PAN_TILT, *CHAIN, "--q0", q0], capsys)
    assert rc == 2, err
    assert "q0.npy" in err
    assert out == ""


def test_q0_npy_truncated_header_is_our_error(targets, tmp_path, capsys):
    q0 = tmp_path / "q0.npy"
    q0.write_bytes(b"\x93NUMPY\x01\x00\x76\x00{'descr': '<f8', 'fortran_order': False, 'shape': (4")
    rc, out, err = run_cli(["aim", targets, "--urdf", PAN_TILT, *CHAIN, "--q0", q0], capsys)
    assert rc == 2, err
    assert "cannot read the .npy file" in err
