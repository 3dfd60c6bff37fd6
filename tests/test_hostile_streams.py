"""Hostile standard streams: closed, full, short writes, non-blocking pipes, start-up signals.

A closed or full standard output, short writes, non-blocking pipes, signals
during start-up and the usage of an unknown option.  The streams are the real descriptors of a child
process (``python -c "from ntheo_pin.cli.main import main; ..."``, the import
the ``ntheo`` console script does), since a closed descriptor, ``/dev/full``
or a non-blocking pipe cannot be faked with pytest's capture; the write loop
itself is also tested in process with ``os.write`` monkeypatched to write
little at a time.  No wall-clock assertion; no sleep.
"""

from __future__ import annotations

import fcntl
import os
import subprocess
import sys
import threading
from pathlib import Path

import numpy as np
import pytest

from ntheo_pin.cli import main
from ntheo_pin.files import atomic

ROOT = Path(__file__).resolve().parents[1]
EX = ROOT / "docs" / "example"
ANGLES = ROOT / "ntheo_pin" / "data" / "examples" / "angles.csv"
ENTRY = "import sys; from ntheo_pin.cli.main import main; sys.exit(main())"
TARGETS = "x,y,z\n1000,2000,500\n-3000,1500,800\n"


def env(**extra) -> dict:
    e = dict(
        os.environ,
        PYTHONPATH=os.pathsep.join([str(ROOT)] + [p for p in os.environ.get("PYTHONPATH", "").split(os.pathsep) if p]),
    )
    e.pop("PYTHONUNBUFFERED", None)
    e.update(extra)
    return e


def child(
    argv,
    *,
    close=(),
    stdin=subprocess.DEVNULL,
    stdout=subprocess.PIPE,
    stderr=subprocess.PIPE,
    code=ENTRY,
    cwd=None,
    **kw,
):
    """Run the entry point with descriptors ``close`` closed; (rc, stdout, stderr) as text."""

    def pre():
        for fd in close:
            os.close(fd)

    p = subprocess.run(
        [sys.executable, "-c", code, *[str(a) for a in argv]],
        stdin=stdin,
        stdout=stdout,
        stderr=stderr,
        preexec_fn=pre,
        env=env(**kw),
        cwd=cwd,
        timeout=120,
    )
    dec = lambda b: b.decode("utf-8", "replace") if isinstance(b, bytes) else ""  # noqa: E731
    return p.returncode, dec(p.stdout), dec(p.stderr)


def clean(err: str) -> None:
    assert "Traceback" not in err, err[-2000:]
    assert "Exception ignored" not in err, err[-2000:]


@pytest.fixture
def targets(tmp_path) -> Path:
    p = tmp_path / "t.csv"
    p.write_text(TARGETS)
    return p


@pytest.fixture(scope="module")
def targets_npy(tmp_path_factory) -> Path:
    """4000 targets: `aim` writes 4000 rows (> 64 KiB, more than a pipe holds)."""
    rng = np.random.default_rng(1)
    p = tmp_path_factory.mktemp("npy") / "t.npy"
    np.save(
        p, np.column_stack([rng.uniform(500, 3000, 4000), rng.uniform(500, 3000, 4000), rng.uniform(-300, 300, 4000)])
    )
    return p


# ===================================================== a closed standard output
def test_closed_stdout_is_an_unusable_output(targets):
    rc, _, err = child(["aim", targets], close=(1,), stdout=None)
    assert rc == 2, err
    clean(err)
    assert err.strip() == "ntheo: error: the standard output is closed: an unusable output"


def test_closed_stderr_is_named_on_stdout(targets):
    rc, out, _ = child(["aim", targets], close=(2,), stderr=None)
    assert rc == 2
    assert out.strip() == "ntheo: error: the standard error is closed: an unusable output"


def test_closed_stdout_and_stderr_exit_2_silently(targets, tmp_path):
    rc, _, _ = child(["aim", targets, "-o", tmp_path / "o.csv"], close=(1, 2), stdout=None, stderr=None)
    assert rc == 2
    assert not (tmp_path / "o.csv").exists()


def test_closed_stdin_read_as_dash_exit_2(tmp_path):
    rc, out, err = child(["aim", "-", "-o", tmp_path / "o.csv"], close=(0,), stdin=None)
    assert rc == 2, err
    clean(err)
    assert "the standard input is closed" in err
    assert not (tmp_path / "o.csv").exists()


def test_closed_stdin_not_read_is_no_problem(targets):
    rc, out, err = child(["aim", targets], close=(0,), stdin=None)
    assert rc == 0, err
    assert out.startswith("target,x,y,z")


def test_closed_stdout_in_process_is_exit_2_named_on_stderr(targets, monkeypatch, capsys):
    monkeypatch.setattr(sys, "stdout", None)
    rc = main(["aim", str(targets)])
    assert rc == 2
    assert "standard output is closed" in capsys.readouterr().err


# =========================================== a full standard output (/dev/full)
FULL = [
    ["aim", "{t}"],
    ["forward", ANGLES],
    ["reproduce"],
    ["experiment"],
    ["experiment", "--json"],
    ["calibrate", EX / "obs_A.csv", "-o", "-"],
    ["intersect", EX / "measured_angles.csv", "--station", EX / "true_A.json", "--station", EX / "true_B.json"],
    ["examples", "{d}/ex"],
    ["demo", "--html", "{d}/demo.html"],
    ["--help"],
    ["--version"],
    ["aim", "--help"],
    ["error-map", "-o", "{d}/m.png", "--csv", "-", "--resolution", "3", "--mc-check", "0"],
    ["view", "{t}", "--html", "-"],
]


@pytest.mark.skipif(not os.path.exists("/dev/full"), reason="no /dev/full")
@pytest.mark.parametrize("argv", FULL, ids=lambda a: " ".join(str(x) for x in a)[:40])
def test_stdout_on_dev_full_is_one_message_exit_2(argv, targets, tmp_path):
    words = [str(a).format(t=targets, d=tmp_path) for a in argv]
    with open("/dev/full", "wb") as full:
        rc, _, err = child(words, stdout=full, cwd=tmp_path)
    clean(err)
    assert rc == 2, err
    errors = [ln for ln in err.splitlines() if ln.startswith("ntheo: error:")]
    assert len(errors) == 1, err
    assert "No space left on device" in errors[0]


# ========================================== short writes and non-blocking pipes
def test_unbuffered_stdout_to_head_is_not_exit_0(targets_npy):
    """`PYTHONUNBUFFERED=1 ntheo aim ok.npy | head -c 10`: a raw write wrote part of the bytes."""
    p = subprocess.Popen(
        [sys.executable, "-c", ENTRY, "aim", str(targets_npy), "-o", "-"],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        env=env(PYTHONUNBUFFERED="1"),
    )
    assert p.stdout is not None
    assert p.stderr is not None
    head = p.stdout.read(10)
    p.stdout.close()  # the reader goes away
    err = p.stderr.read().decode()
    rc = p.wait(120)
    assert len(head) == 10
    clean(err)
    assert rc == 141, f"exit {rc}: {err}"


@pytest.mark.parametrize("unbuffered", ["0", "1"])
def test_non_blocking_stdout_pipe_gets_every_byte(targets_npy, tmp_path, unbuffered):
    ref = tmp_path / "ref.csv"
    assert main(["aim", str(targets_npy), "-o", str(ref)]) == 0
    r, w = os.pipe()
    fcntl.fcntl(w, fcntl.F_SETFL, fcntl.fcntl(w, fcntl.F_GETFL) | os.O_NONBLOCK)
    env_kw = {"PYTHONUNBUFFERED": "1"} if unbuffered == "1" else {}
    p = subprocess.Popen(
        [sys.executable, "-c", ENTRY, "aim", str(targets_npy)], stdout=w, stderr=subprocess.PIPE, env=env(**env_kw)
    )
    os.close(w)
    chunks = []
    while True:  # small reads: the pipe fills, the writer gets EAGAIN
        b = os.read(r, 4096)
        if not b:
            break
        chunks.append(b)
    os.close(r)
    assert p.stderr is not None
    err = p.stderr.read().decode()
    rc = p.wait(120)
    assert rc == 0, err
    clean(err)
    assert b"".join(chunks) == ref.read_bytes()


def test_write_all_continues_short_writes(monkeypatch):
    real = os.write
    calls = []

    def short(fd, data):
        calls.append(len(data))
        return real(fd, bytes(memoryview(data)[:777]))

    r, w = os.pipe()
    data = bytes(range(256)) * 40  # 10240 bytes, fits in the pipe
    monkeypatch.setattr(os, "write", short)
    atomic.write_all(w, data)
    monkeypatch.undo()
    os.close(w)
    got = b""
    while chunk := os.read(r, 65536):
        got += chunk
    os.close(r)
    assert got == data
    assert len(calls) == -(-len(data) // 777)


def test_write_all_waits_on_a_full_non_blocking_pipe():
    r, w = os.pipe()
    os.set_blocking(w, False)
    data = os.urandom(1 << 20)  # 16 times what a Linux pipe holds
    got = bytearray()
    done = threading.Event()

    def reader():
        while chunk := os.read(r, 8192):
            got.extend(chunk)
        done.set()

    t = threading.Thread(target=reader)
    t.start()
    atomic.write_all(w, data)
    os.close(w)
    t.join(60)
    os.close(r)
    assert done.is_set()
    assert bytes(got) == data


def test_write_all_broken_pipe_is_raised():
    r, w = os.pipe()
    os.close(r)
    with pytest.raises(BrokenPipeError):
        atomic.write_all(w, b"x" * 100)
    os.close(w)


def test_fd_writer_keeps_the_error_and_drops_the_rest():
    r, w = os.pipe()
    os.close(r)
    fw = atomic.FdWriter(w)
    with pytest.raises(BrokenPipeError):
        fw.write(b"abc")
    assert isinstance(fw.error, BrokenPipeError)
    assert fw.write(b"defg") == 4  # dropped: no second error at interpreter exit
    os.close(w)


# ====================================================== signals during start-up
HOOK = """
import os, signal, sys
class Hook:
    def find_spec(self, name, path=None, target=None):
        if name == {mod!r}:
            sys.meta_path.remove(self)
            os.kill(os.getpid(), signal.{sig})
        return None
sys.meta_path.insert(0, Hook())
from ntheo_pin.cli.main import main
sys.exit(main())
"""


@pytest.mark.parametrize(("sig", "code"), [("SIGINT", 130), ("SIGTERM", 143), ("SIGHUP", 129)])
@pytest.mark.parametrize("mod", ["numpy", "ntheo_pin.cli.common"])
def test_signal_during_start_up_exits_quietly(targets, mod, sig, code):
    """The signal arrives while the command line's modules are imported (start-up)."""
    rc, out, err = child(["aim", targets], code=HOOK.format(mod=mod, sig=sig))
    clean(err)
    assert "KeyboardInterrupt" not in err, err
    assert rc == code, err
    assert out == ""


def test_signal_while_the_command_module_is_imported(targets):
    rc, out, err = child(["aim", targets], code=HOOK.format(mod="ntheo_pin.cli.aim", sig="SIGINT"))
    clean(err)
    assert rc == 130, err
    assert out == ""


def test_import_leaves_the_handlers_as_they_were():
    code = (
        "import signal; before = signal.getsignal(signal.SIGINT); "
        "import ntheo_pin.cli.main; assert signal.getsignal(signal.SIGINT) is before"
    )
    assert subprocess.run([sys.executable, "-c", code], env=env(), timeout=60).returncode == 0


# =================================================== usage of an unknown option
def test_unknown_option_prints_the_commands_usage(targets, capsys):
    with pytest.raises(SystemExit) as exc:
        main(["view", str(targets), "--no-such-option"])  # (view has --quiet now)
    err = capsys.readouterr().err
    assert exc.value.code == 2
    assert err.startswith("usage: ntheo view "), err
    assert "unrecognized arguments: --no-such-option" in err


def test_unknown_option_of_aim_prints_aims_usage(targets, capsys):
    with pytest.raises(SystemExit):
        main(["aim", str(targets), "--no-such-option"])
    assert capsys.readouterr().err.startswith("usage: ntheo aim ")
