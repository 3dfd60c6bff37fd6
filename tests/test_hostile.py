"""Hostile input and interrupted runs: no corrupted output, no traceback, nothing half-written.

The output-commit helper (:mod:`ntheo_pin.files.atomic`): outputs replaced, not
appended, every path checked before any work, nothing left behind by a signal;
the bounded JSON reader (:mod:`ntheo_pin.files.jsonfile`,
:mod:`ntheo_pin.files.inputs`): huge numbers, deep nesting, endless or oversized
files refused with the file and line; the signal handling of
:func:`ntheo_pin.cli.main`.  The CSV/NPY readers are tested in test_readers.py,
the URDF messages in test_hostile_urdf.py.

Only the public surface is used: ``ntheo_pin.cli.main`` (in process, captured
with capsys/capsysbinary) or the same entry point in a subprocess
(``python -c "from ntheo_pin.cli import main; ..."``) where signals, resource
limits or peak memory matter, and ``from ntheo_pin import ...``.

"""

from __future__ import annotations

import json
import os
import re
import signal
import subprocess
import sys
import tempfile
import uuid
from pathlib import Path

import numpy as np
import pytest
from helpers import (
    OLD,
    child_env,
    named_line,
    no_traceback,
    old,
    run_cli,
    run_cli_bytes,
    run_counting_reads,
    temporaries,
    untouched,
)

from ntheo_pin import ErrorModel

ROOT = Path(__file__).resolve().parents[1]
PAN_TILT = ROOT / "tests" / "data" / "pan_tilt.urdf"
OBS_A = ROOT / "docs" / "example" / "obs_A.csv"
HORIZONTAL_LASER = ROOT / "docs" / "example" / "instruments" / "horizontal-laser.json"
TARGETS = "x,y,z\n1000,2000,500\n-3000,1500,800\n"
CHAIN = ["--joints", "head_pan", "head_tilt", "--frame", "camera_link", "--axis", "x"]


# ----------------------------------------------------------------------------- helpers
def finish(p, timeout=60):
    """(exit code, stderr text) of a spawned child; ``timeout`` only guards against a hang."""
    try:
        _, err = p.communicate(timeout=timeout)
    except subprocess.TimeoutExpired:
        p.kill()
        _, err = p.communicate()
    return p.returncode, err.decode("utf-8", "replace")


def one_error_line(err: str) -> str:
    lines = [ln for ln in err.splitlines() if ln.strip()]
    assert len(lines) == 1, f"expected one line on stderr, got {len(lines)}:\n{err[-2000:]}"
    return lines[0]


def line_range(text: str, start_pat: str, end_pat: str) -> range:
    """1-based line range from the first line matching start_pat to the next matching end_pat."""
    lines = text.splitlines()
    a = next(i for i, ln in enumerate(lines) if re.search(start_pat, ln))
    b = next(i for i in range(a, len(lines)) if re.search(end_pat, lines[i]))
    return range(a + 1, b + 2)


@pytest.fixture
def targets(tmp_path) -> Path:
    p = tmp_path / "good.csv"
    p.write_text(TARGETS)
    return p


@pytest.fixture(scope="module")
def angles_1k(tmp_path_factory) -> Path:
    """1000 rows theta1,theta2 (.npy) for `ntheo forward`."""
    rng = np.random.default_rng(0)
    n = 1000
    p = tmp_path_factory.mktemp("angles") / "ang1k.npy"
    np.save(p, np.column_stack([rng.uniform(0, 6, n), rng.uniform(0.2, 2.9, n)]))
    return p


@pytest.fixture
def shm_dir():
    d = Path("/dev/shm")
    if not (d.is_dir() and os.access(d, os.W_OK)):
        pytest.skip("/dev/shm is not a writable folder here")
    name = f"ntheo-h13-{uuid.uuid4().hex}"
    yield d, name
    for n in os.listdir(d):
        if name in n:
            os.unlink(d / n)


def test_output_under_dev_shm_is_replaced_not_appended_csv(targets, shm_dir, capsys):
    d, name = shm_dir
    out = d / f"{name}.csv"
    for _ in range(2):
        rc, _, err = run_cli(["aim", targets, "-o", out], capsys)
        assert rc == 0, err
    text = out.read_text()
    assert text.count("target,x,y,z") == 1, "second run appended a second header:\n" + text
    assert len(text.splitlines()) == 3
    assert [n for n in os.listdir(d) if name in n] == [out.name]  # no .tmp-* left


def test_output_under_dev_shm_is_replaced_not_appended_npy(targets, shm_dir, tmp_path, capsys):
    d, name = shm_dir
    out = d / f"{name}.npy"
    ref = tmp_path / "ref.npy"
    assert run_cli(["aim", targets, "-o", ref], capsys)[0] == 0
    for _ in range(2):
        rc, _, err = run_cli(["aim", targets, "-o", out], capsys)
        assert rc == 0, err
    assert out.stat().st_size == ref.stat().st_size, "trailing garbage after the .npy array"
    assert out.read_bytes() == ref.read_bytes()
    assert [n for n in os.listdir(d) if name in n] == [out.name]


def test_output_through_proc_self_cwd_is_replaced(targets, tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    for _ in range(2):
        rc, _, err = run_cli(["aim", targets, "-o", "/proc/self/cwd/y.csv"], capsys)
        assert rc == 0, err
    text = (tmp_path / "y.csv").read_text()
    assert text.count("target,x,y,z") == 1, text
    assert len(text.splitlines()) == 3
    assert temporaries(tmp_path) == []


# ==================================== every output path checked before any work
def test_calibrate_report_is_a_directory_leaves_output_untouched(tmp_path, capsys):
    a = old(tmp_path / "A.json")
    (tmp_path / "reportdir").mkdir()
    rc, out, err = run_cli(["calibrate", OBS_A, "-o", a, "--report", tmp_path / "reportdir"], capsys)
    assert rc == 2, err
    assert "reportdir" in err
    assert "directory" in err
    assert out == "", "work was done before the outputs were checked"
    untouched(a)


def test_calibrate_report_on_dev_full_leaves_output_untouched(tmp_path, capsys):
    if not os.path.exists("/dev/full"):
        pytest.skip("no /dev/full")
    a = old(tmp_path / "A.json")
    rc, out, err = run_cli(["calibrate", OBS_A, "-o", a, "--report", "/dev/full"], capsys)
    assert rc == 2, err
    assert "/dev/full" in err
    untouched(a)  # all outputs or none


def test_error_map_output_is_a_directory_leaves_csv_untouched(tmp_path, capsys, monkeypatch):
    g = old(tmp_path / "g.csv")
    (tmp_path / "map.png").mkdir()
    work = _record_error_map_work(monkeypatch)
    rc, out, err = run_cli(
        ["error-map", "-o", tmp_path / "map.png", "--csv", g, "--resolution", "3", "--mc-check", "0"], capsys
    )
    assert rc == 2, err
    assert "map.png" in err
    assert "directory" in err
    assert out == ""
    assert work == [], f"work done before the output paths were checked: {work}"
    untouched(g)
    # the same recorder sees the work of a run whose outputs are fine (it can fail)
    rc, out, err = run_cli(
        [
            "error-map",
            "-o",
            tmp_path / "map2.png",
            "--csv",
            tmp_path / "g2.csv",
            "--resolution",
            "3",
            "--mc-check",
            "0",
        ],
        capsys,
    )
    assert rc == 0, err
    assert {"load_instrument", "error_map", "plot_error_map"} <= set(work), work


def _record_error_map_work(monkeypatch) -> list[str]:
    """Record (and let run) every call of error-map's work: instrument, map, picture."""
    from ntheo_pin.cli import error_map as cmd

    calls: list[str] = []
    for name in ("load_instrument", "error_map", "plot_error_map"):
        real = getattr(cmd, name)

        def spy(*a, _real=real, _name=name, **k):
            calls.append(_name)
            return _real(*a, **k)

        monkeypatch.setattr(cmd, name, spy)
    return calls


# ======================================= a signal while the output is committed
#: The entry point in a child whose first temporary output (``.tmp-*``, created by
#: ``os.open``) or whose rename of it (``os.replace``) is a gate: the child writes one byte
#: to the descriptor ANNOUNCE and waits for a byte (or EOF) on GO before going on.  The
#: parent signals the child at that moment: no polling, no timing.
GATED_ENTRY = r"""
import os, sys
announce, go, where = int(sys.argv[1]), int(sys.argv[2]), sys.argv[3]
del sys.argv[1:4]
real_open, real_replace, gated = os.open, os.replace, []

def gate():
    gated.append(where)
    os.write(announce, b"!")
    os.close(announce)
    os.read(go, 1)

def is_temporary(path):
    return os.path.basename(os.fspath(path)).startswith(".tmp-")

def gated_open(path, flags, *args, **kw):
    fd = real_open(path, flags, *args, **kw)
    if where == "create" and not gated and flags & os.O_CREAT and is_temporary(path):
        gate()
    return fd

def gated_replace(src, dst, *args, **kw):
    if where == "rename" and not gated and is_temporary(src):
        gate()
    return real_replace(src, dst, *args, **kw)

os.open, os.replace = gated_open, gated_replace
from ntheo_pin.cli import main
sys.exit(main())
"""


def _interrupt_at(tmp_path, angles, sig, where):
    """Run `forward` into out.npy (old content there); send `sig` when the child stands
    at `where`: "create" (its temporary was just created: the signal interrupts the
    write) or "rename" (about to rename the temporary over out.npy, with the signals
    held back: the signal is handled after the commit)."""
    d = tmp_path / "dest"
    d.mkdir()
    dest = old(d / "out.npy")
    announce_r, announce_w = os.pipe()
    go_r, go_w = os.pipe()
    p = subprocess.Popen(
        [sys.executable, "-c", GATED_ENTRY, str(announce_w), str(go_r), where, "forward", str(angles), "-o", str(dest)],
        env=child_env(),
        pass_fds=(announce_w, go_r),
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
    )
    os.close(announce_w)
    os.close(go_r)
    try:
        announced = os.read(announce_r, 1)  # b"" (EOF): the child ended without the gate
        if announced:
            assert temporaries(d) != [], "the gate came before the temporary existed"
            p.send_signal(sig)
    finally:
        os.close(announce_r)
        os.close(go_w)  # lets the child go on (EOF) if it still waits
    rc, err = finish(p)
    assert announced, f"the child never created/renamed a temporary in {d} (rc {rc}): {err[-1500:]}"
    return rc, err, d, dest


def _check_interrupted(rc, err, d, code):
    assert rc == code, f"exit {rc}, expected {code}; stderr:\n{err[-2000:]}"
    no_traceback(err)
    one_error_line(err)
    assert sorted(os.listdir(d)) == ["out.npy"], f"left behind: {os.listdir(d)}"


@pytest.mark.parametrize(
    ("sig", "code"), [(signal.SIGTERM, 143), (signal.SIGHUP, 129), (signal.SIGINT, 130)], ids=["term", "hup", "int"]
)
def test_signal_while_the_output_is_written_removes_the_temporary(tmp_path, angles_1k, sig, code):
    rc, err, d, dest = _interrupt_at(tmp_path, angles_1k, sig, "create")
    _check_interrupted(rc, err, d, code)
    assert dest.read_bytes() == OLD, "the old output was replaced by an interrupted run"


@pytest.mark.parametrize(
    ("sig", "code"), [(signal.SIGTERM, 143), (signal.SIGHUP, 129), (signal.SIGINT, 130)], ids=["term", "hup", "int"]
)
def test_signal_while_the_output_is_renamed_is_held_until_it_is_complete(tmp_path, angles_1k, sig, code):
    rc, err, d, dest = _interrupt_at(tmp_path, angles_1k, sig, "rename")
    _check_interrupted(rc, err, d, code)
    assert dest.read_bytes() != OLD, "a signal held back during the rename stopped it"
    assert np.load(dest).shape == (1000,), "the output must be the new, complete file"


def test_ctrl_c_prints_one_line_not_a_traceback(tmp_path, angles_1k):
    rc, err, d, dest = _interrupt_at(tmp_path, angles_1k, signal.SIGINT, "create")
    assert rc == 130, err
    assert one_error_line(err).startswith("ntheo: interrupted (SIGINT)"), err


# ========================================== hostile JSON, NPY and spool folders
def test_empty_npy_exit_2_in_intersect(tmp_path, capsys):
    """`intersect` peeks at the .npy with its own np.load: the same EOFError escapes there."""
    src = tmp_path / "empty.npy"
    src.write_bytes(b"")
    dest = old(tmp_path / "out.csv")
    rc, out, err = run_cli(
        ["intersect", src, "--station", HORIZONTAL_LASER, "--station", HORIZONTAL_LASER, "-o", dest], capsys
    )
    assert rc == 2, err
    assert src.name in err, err
    untouched(dest)


def _instrument_json(big: str) -> str:
    return (
        '{\n  "name": "big",\n  "unit": "mm",\n'
        f'  "vertical_axis": {{"direction": [0, 0, {big}], "point": [0, 0, 0]}},\n'
        '  "horizontal_axis": {"direction": [1, 0, 0], "point": [0, 0, 0]},\n'
        '  "laser_axis": {"direction": [0, 1, 0], "point": [0, 0, 20]}\n}\n'
    )


def _error_model_json(big: str) -> tuple[str, int]:
    text = json.dumps(ErrorModel.paper().to_dict(), indent=2)
    i = text.index('"a_um": 7.5')
    return text.replace('"a_um": 7.5', f'"a_um": {big}', 1), text.count("\n", 0, i) + 1


DEEP = "[" * 100000 + "]" * 100000


@pytest.mark.parametrize("digits", [400, 5000])
@pytest.mark.parametrize("where", ["instrument", "station"])
def test_instrument_json_huge_integer_exit_2(tmp_path, capsys, digits, where):
    f = tmp_path / f"inst{digits}.json"
    f.write_text(_instrument_json("1" * digits))
    dest = old(tmp_path / "out.csv")
    (tmp_path / "t.csv").write_text(TARGETS)
    argv = (
        ["aim", tmp_path / "t.csv", "--instrument", f]
        if where == "instrument"
        else ["guide", tmp_path / "t.csv", "--station", f]
    )
    rc, out, err = run_cli(argv + ["-o", dest], capsys)
    assert rc == 2, err
    assert named_line(err, f.name) == 4, err[:500]
    if digits == 400:
        assert "vertical_axis" in err, err[:500]
    assert len(err) < 2000, "do not echo the number"
    untouched(dest)


@pytest.mark.parametrize("where", ["instrument", "station", "error-model", "q0"])
def test_json_nested_100000_deep_exit_2(tmp_path, capsys, where):
    f = tmp_path / f"deep-{where}.json"
    f.write_text(DEEP)
    (tmp_path / "t.csv").write_text(TARGETS)
    argv = {
        "instrument": ["aim", tmp_path / "t.csv", "--instrument", f],
        "station": ["guide", tmp_path / "t.csv", "--station", f],
        "error-model": ["experiment", "--targets", "1", "--error-model", f],
        "q0": ["aim", tmp_path / "t.csv", "--urdf", PAN_TILT, *CHAIN, "--q0", f],
    }[where]
    rc, out, err = run_cli(argv, capsys)
    assert rc == 2, err
    assert named_line(err, f.name) == 1, err[:500]
    assert out == ""


@pytest.mark.parametrize("digits", [400, 5000])
def test_error_model_json_huge_integer_exit_2(tmp_path, capsys, digits):
    f = tmp_path / f"em{digits}.json"
    text, line = _error_model_json("1" * digits)
    f.write_text(text)
    rc, out, err = run_cli(["experiment", "--targets", "1", "--error-model", f], capsys)
    assert rc == 2, err
    assert named_line(err, f.name) == line, err[:500]
    if digits == 400:
        assert "a_um" in err
    assert out == ""


@pytest.mark.parametrize("digits", [400, 5000])
def test_q0_json_huge_integer_exit_2(tmp_path, capsys, digits):
    f = tmp_path / f"q0_{digits}.json"
    f.write_text('{\n  "torso_lift": ' + "1" * digits + "\n}\n")
    (tmp_path / "t.csv").write_text("x,y,z\n1.5,0.3,1.2\n")
    dest = old(tmp_path / "out.csv")
    rc, out, err = run_cli(["aim", tmp_path / "t.csv", "--urdf", PAN_TILT, *CHAIN, "--q0", f, "-o", dest], capsys)
    assert rc == 2, err
    assert named_line(err, f.name) == 2, err[:500]
    assert "torso_lift" in err, err[:500]
    untouched(dest)


@pytest.mark.parametrize("char", ["\x00", "\x01", "\x1b", "\ud800"], ids=["nul", "soh", "esc", "lone_surrogate"])
def test_instrument_name_with_control_character_then_urdf_exit_2(tmp_path, capsys, char):
    data = json.loads(HORIZONTAL_LASER.read_text())
    data["name"] = "bad" + char + "name"
    f = tmp_path / "inst.json"
    f.write_text(json.dumps(data, indent=2))  # \u0000 / \ud800 escapes: valid JSON
    dest = old(tmp_path / "out.urdf")
    rc, out, err = run_cli(["urdf", "--instrument", f, "-o", dest], capsys)
    assert rc == 2, err
    assert named_line(err, f.name) == 2, err[:500]
    assert "name" in err, err[:500]
    untouched(dest)


@pytest.fixture
def full_tmpdir(tmp_path):
    """A 64 KiB tmpfs (root only); yields its path, unmounts afterwards."""
    d = tmp_path / "full"
    d.mkdir()
    r = subprocess.run(["mount", "-t", "tmpfs", "-o", "size=64k", "tmpfs", str(d)], capture_output=True)
    if r.returncode != 0:
        pytest.skip(f"cannot mount a small tmpfs: {r.stderr.decode().strip()}")
    try:
        yield d
    finally:
        subprocess.run(["umount", str(d)], capture_output=True)


@pytest.fixture(scope="module")
def angles_200k(tmp_path_factory) -> Path:
    rng = np.random.default_rng(1)
    n = 200_000
    p = tmp_path_factory.mktemp("mid") / "ang200k.npy"
    np.save(p, np.column_stack([rng.uniform(0, 6, n), rng.uniform(0.2, 2.9, n)]))
    return p


def test_full_tmpdir_while_spooling_to_a_file_exit_2_or_done(tmp_path, full_tmpdir, angles_200k, monkeypatch, capsys):
    monkeypatch.setenv("TMPDIR", str(full_tmpdir))
    monkeypatch.setattr(tempfile, "tempdir", str(full_tmpdir))
    dest = old(tmp_path / "out.csv")
    rc, out, err = run_cli(["forward", angles_200k, "-o", dest], capsys)
    assert rc in (0, 2), err[-1500:] if isinstance(rc, int) else rc
    no_traceback(err)
    if rc == 0:  # temporaries beside the destination: TMPDIR not needed at all
        assert len(dest.read_text().splitlines()) == 200_001
        assert temporaries(tmp_path) == []
    else:
        assert str(full_tmpdir) in err or "TMPDIR" in err, err
        untouched(dest)
    assert os.listdir(full_tmpdir) == []


def test_full_tmpdir_while_spooling_to_stdout_exit_2_or_done(full_tmpdir, angles_200k, monkeypatch, capsysbinary):
    monkeypatch.setenv("TMPDIR", str(full_tmpdir))
    monkeypatch.setattr(tempfile, "tempdir", str(full_tmpdir))
    rc, out, err = run_cli_bytes(["forward", angles_200k], capsysbinary)
    assert rc in (0, 2), rc
    no_traceback(err)
    if rc == 2:
        assert str(full_tmpdir) in err or "TMPDIR" in err, err
        assert out == b"", "nothing may reach stdout from a failed run"
    else:
        assert out.count(b"\n") == 200_001
    assert os.listdir(full_tmpdir) == []


# ================================= inputs too large for memory refused up front
AS_LIMIT = 3 << 30  # 3 GiB of address space: the program itself needs ~1.5 GiB


#: Bytes a refused command may read in all (its own modules' files, the other inputs);
#: the JSON size limit is 16 MiB, the refused inputs here are endless or 2 GiB.
READ_BUDGET = 64 << 20


def _refused_unread(argv, fname, tmp_path):
    """Exit 2 naming `fname`, in bounded memory, having read less than READ_BUDGET bytes."""
    rc, err, read = run_counting_reads(argv, tmp_path / "read-count", as_limit=AS_LIMIT)
    assert rc == 2, f"exit {rc}; stderr:\n{err[-1500:]}"
    no_traceback(err)
    assert "MemoryError" not in err
    assert "Cannot allocate memory" not in err, err
    assert fname in err, err
    assert read < READ_BUDGET, f"read {read} bytes: the input was read instead of refused"
    return err


@pytest.mark.parametrize("option", ["--instrument", "--q0"])
def test_json_symlink_to_dev_zero_refused(tmp_path, targets, option):
    (tmp_path / "zero.json").symlink_to("/dev/zero")
    extra = ["--urdf", PAN_TILT, *CHAIN] if option == "--q0" else []
    _refused_unread(["aim", targets, *extra, option, tmp_path / "zero.json"], "zero.json", tmp_path)


def _sparse(path: Path, size: int, head: bytes = b"") -> Path:
    with open(path, "wb") as fh:
        fh.write(head)
        fh.truncate(size)
    return path


def test_json_over_the_size_limit_refused_up_front(tmp_path, targets):
    big = _sparse(tmp_path / "big.json", 2 << 30, b'{"name": "x"')  # 2 GiB, sparse
    err = _refused_unread(["aim", targets, "--instrument", big], "big.json", tmp_path)
    assert re.search(r"limit|too large|larger than", err, re.I), err


# =================================================== '-' is the standard output
def test_urdf_dash_is_stdout(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    rc, out, err = run_cli(["urdf", "-o", "-"], capsys)
    assert rc == 0, err
    assert not (tmp_path / "-").exists(), "a file named '-' was created"
    assert out.startswith("<?xml")
    assert "<robot" in out


def test_calibrate_dash_is_stdout(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    rc, out, err = run_cli(["calibrate", OBS_A, "-o", "-"], capsys)
    assert rc == 0, err
    assert not (tmp_path / "-").exists(), "a file named '-' was created"
    assert "vertical_axis" in json.loads(out)  # the summary goes to stderr then


def test_calibrate_report_dash_is_stdout(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    rc, out, err = run_cli(["calibrate", OBS_A, "-o", "A.json", "--report", "-"], capsys)
    assert rc == 0, err
    assert not (tmp_path / "-").exists(), "a file named '-' was created"
    json.loads(out)
    assert (tmp_path / "A.json").exists()
    assert temporaries(tmp_path) == []


def test_error_map_csv_dash_is_stdout(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    rc, out, err = run_cli(["error-map", "-o", "m.png", "--csv", "-", "--resolution", "3", "--mc-check", "0"], capsys)
    assert rc == 0, err
    assert not (tmp_path / "-").exists()
    assert out.splitlines()[0].startswith("x,y,z,u,v,status")
    assert len(out.splitlines()) == 10
    assert (tmp_path / "m.png").exists()


# ============================================================================ the shared mechanism
@pytest.mark.parametrize(
    "command",
    [
        ["aim", "missing.csv"],
        ["forward", "missing.csv"],
        ["guide", "missing.csv", "--station", "missing.json"],
        ["intersect", "missing.csv", "--station", "missing.json", "--station", "missing.json"],
        ["calibrate", "missing.csv"],
        ["urdf", "--instrument", "missing.json"],
    ],
)
def test_every_command_checks_its_output_before_reading_any_input(tmp_path, monkeypatch, capsys, command):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "outdir").mkdir()
    rc, out, err = run_cli([*command, "-o", "outdir"], capsys)
    assert rc == 2, err
    assert "outdir" in err, err
    assert "directory" in err, err
    assert "missing" not in err, err
    assert out == ""
    assert temporaries(tmp_path) == []


def test_two_outputs_on_one_file_are_refused(tmp_path, capsys):
    a = old(tmp_path / "A.json")
    (tmp_path / "B.json").symlink_to(a)
    for report in (a, tmp_path / "B.json"):
        rc, out, err = run_cli(["calibrate", OBS_A, "-o", a, "--report", report], capsys)
        assert rc == 2, err
        assert "same file" in err, err
        untouched(a)
    rc, out, err = run_cli(["calibrate", OBS_A, "-o", "-", "--report", "/dev/stdout"], capsys)
    assert rc == 2, err
    assert "standard output" in err, err
    assert out == "", err


def test_error_map_png_to_stdout_but_not_to_a_terminal(tmp_path, monkeypatch, capsysbinary):
    monkeypatch.chdir(tmp_path)
    argv = ["error-map", "-o", "-", "--resolution", "3", "--mc-check", "0"]
    rc, out, err = run_cli_bytes(argv, capsysbinary)
    assert rc == 0, err
    assert out.startswith(b"\x89PNG\r\n\x1a\n")
    assert os.listdir(tmp_path) == []
    monkeypatch.setattr(sys.stdout, "isatty", lambda: True)
    rc, out, err = run_cli_bytes(argv, capsysbinary)
    assert rc == 2, err
    assert "terminal" in err, err
    assert out == b"", err


def test_output_to_a_fifo_is_written_once_not_replaced(tmp_path, targets, capsys):
    import stat
    import threading

    fifo = tmp_path / "pipe"
    os.mkfifo(fifo)
    got: list[bytes] = []
    reader = threading.Thread(target=lambda: got.append(fifo.read_bytes()), daemon=True)
    reader.start()
    rc, out, err = run_cli(["aim", targets, "-o", fifo], capsys)
    reader.join(10)
    assert rc == 0, err
    assert got
    assert got[0].decode().count("target,x,y,z") == 1
    assert len(got[0].splitlines()) == 3
    assert stat.S_ISFIFO(os.stat(fifo).st_mode)
    assert temporaries(tmp_path) == []


def test_dev_null_output_is_accepted_and_a_directory_is_named(tmp_path, targets, capsys):
    rc, out, err = run_cli(["aim", targets, "-o", "/dev/null"], capsys)
    assert rc == 0, err
    assert out == "", err
    rc, out, err = run_cli(["aim", targets, "-o", tmp_path], capsys)
    assert rc == 2, err
    assert "is a directory" in err, err


def test_json_size_limit_can_be_raised(tmp_path, targets, capsys, monkeypatch):
    inst = tmp_path / "inst.json"
    inst.write_text(HORIZONTAL_LASER.read_text() + " " * 5000)  # ~5.5 kB
    rc, out, err = run_cli(["--max-input-size", "4k", "aim", targets, "--instrument", inst], capsys)
    assert rc == 2, err
    assert "inst.json" in err, err
    assert "limit" in err, err
    rc, out, err = run_cli(["--max-input-size", "1M", "aim", targets, "--instrument", inst], capsys)
    assert rc == 0, err
    monkeypatch.setenv("NTHEO_MAX_INPUT_BYTES", "4096")
    rc, out, err = run_cli(["aim", targets, "--instrument", inst], capsys)
    assert rc == 2, err
    assert "NTHEO_MAX_INPUT_BYTES" in err, err


@pytest.mark.parametrize("where", ["directory", "device", "missing"])
def test_json_path_that_is_not_a_file_says_what_it_is(tmp_path, targets, capsys, where):
    path = {"directory": tmp_path, "device": Path("/dev/null"), "missing": tmp_path / "nope.json"}[where]
    rc, out, err = run_cli(["aim", targets, "--instrument", path], capsys)
    assert rc == 2, err
    want = {"directory": "a directory", "device": "character device", "missing": "not found"}[where]
    assert str(path) in err, err
    assert want in err, err


def test_q0_joint_name_with_lone_surrogate_exit_2(tmp_path, capsys):
    """Found by test_fuzz.py (long run): the name reached Pinocchio -> UnicodeEncodeError."""
    f = tmp_path / "q0.json"
    f.write_text('{\n  "torso_lift": 0.1,\n  "\\ud800arm_joint": 0.2\n}\n')
    (tmp_path / "t.csv").write_text("x,y,z\n1.5,0.3,1.2\n")
    dest = old(tmp_path / "out.csv")
    rc, out, err = run_cli(["aim", tmp_path / "t.csv", "--urdf", PAN_TILT, *CHAIN, "--q0", f, "-o", dest], capsys)
    assert rc == 2, err
    assert named_line(err, f.name) == 3, err[:500]
    assert "joint name" in err, err[:500]
    untouched(dest)
