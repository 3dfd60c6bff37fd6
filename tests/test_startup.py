"""Start-up: the kernels' cache folder (keyed on the kernel sources; per-user; in memory), the
first-run notice and ``ntheo warmup``, refused environment values, and a help that imports
nothing heavy.

Two tests compile the kernels from a cold cache (about 20 s of CPU each, more on a busy
machine): the warm-up into an empty folder, and a read-only install run by an unprivileged
user (root only: it needs ``setpriv``).
"""

from __future__ import annotations

import argparse
import importlib
import io
import os
import shutil
import stat
import subprocess
import sys
import time
import types
from pathlib import Path

import pytest

import ntheo_pin
from ntheo_pin import numba_setup
from ntheo_pin.numba_setup import NOTICE, cache_candidates, cache_key, kernel_files

PKG = Path(ntheo_pin.__file__).resolve().parent
cli_main = importlib.import_module("ntheo_pin.cli.main")  # (ntheo_pin.cli.main is also a function's name)
NOTICE_HEAD = "ntheo: compiling the aiming kernels for this machine"
PAR_ROWS = 4100  # more than one parallel chunk (2048 rows) of the kernels


def _env(**extra: str) -> dict:
    """This process's environment without the cache folder configure() set here, plus ``extra``."""
    env = {
        k: v
        for k, v in os.environ.items()
        if k
        not in (
            "NUMBA_CACHE_DIR",
            "_NTHEO_PIN_NUMBA_CACHE_DIR",
            "_NTHEO_PIN_USER_NUMBA_CACHE_DIR",
            "NUMBA_NUM_THREADS",
            "NTHEO_MAX_INPUT_BYTES",
        )
    }
    env.update(extra)
    return env


def _ntheo(args: list[str], env: dict, cwd=None, timeout: float = 600) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "ntheo_pin.cli", *args],
        env=env,
        cwd=cwd,
        capture_output=True,
        text=True,
        timeout=timeout,
    )


def _copy_package(dst: Path) -> Path:
    """The package's sources (no caches) copied to ``dst/ntheo_pin``."""
    out = dst / "ntheo_pin"
    shutil.copytree(PKG, out, ignore=shutil.ignore_patterns("__pycache__"))
    return out


# --------------------------------------------------------------------------- the cache key
def test_the_key_covers_every_kernel_module_and_what_they_import():
    files = set(kernel_files())
    imports_numba = {
        str(p.relative_to(PKG))
        for p in PKG.rglob("*.py")
        if "import numba" in p.read_text(encoding="utf-8") and p.name != "numba_setup.py"
    }
    assert imports_numba
    assert imports_numba <= files
    # constants compiled into the kernels come from these (imported by the kernel modules)
    assert {"solve/result.py", "solve/kernels/atan2.py", "core/geometry.py"} <= files
    assert not any(f.startswith("cli/") for f in files)
    assert "solve/exact.py" not in files


def test_editing_a_kernel_or_a_module_it_imports_changes_the_key(tmp_path):
    pkg = _copy_package(tmp_path)
    k0 = cache_key(pkg)
    assert k0 == cache_key(pkg)
    assert k0.split("-")[0] == ntheo_pin.__version__
    for rel, changes_key in (
        ("cli/aim.py", False),
        ("solve/exact.py", False),
        ("solve/result.py", True),
        ("solve/kernels/drivers.py", True),
        ("solve/kernels/layout.py", True),
        ("robot/_chain_kernels.py", True),
    ):
        path = pkg / rel
        text = path.read_text(encoding="utf-8")
        path.write_text(text + "\n# edited\n", encoding="utf-8")
        assert (cache_key(pkg) != k0) == changes_key, rel
        path.write_text(text, encoding="utf-8")
        assert cache_key(pkg) == k0


def test_the_folders_tried_in_order(tmp_path):
    key = "0.1.0-0123456789abcdef"
    env = {"XDG_CACHE_HOME": str(tmp_path / "xdg"), "HOME": str(tmp_path / "home")}
    assert cache_candidates(key, tmp_path / "pkg", env) == [
        tmp_path / "pkg" / "__pycache__" / f"kernels-{key}",
        tmp_path / "xdg" / "ntheo_pin" / key,
    ]
    # a relative XDG_CACHE_HOME is ignored (XDG spec): ~/.cache
    env["XDG_CACHE_HOME"] = "relative"
    assert cache_candidates(key, tmp_path / "pkg", env)[-1] == tmp_path / "home" / ".cache" / "ntheo_pin" / key
    # the user's NUMBA_CACHE_DIR is a root tried first; the value configure() set (inherited) is not
    env["NUMBA_CACHE_DIR"] = str(tmp_path / "mine")
    assert cache_candidates(key, tmp_path / "pkg", env)[0] == tmp_path / "mine" / "ntheo_pin" / key
    env["_NTHEO_PIN_NUMBA_CACHE_DIR"] = env["NUMBA_CACHE_DIR"]
    assert len(cache_candidates(key, tmp_path / "pkg", env)) == 2
    env["_NTHEO_PIN_USER_NUMBA_CACHE_DIR"] = str(tmp_path / "root")  # ... but the user's root it replaced is
    assert cache_candidates(key, tmp_path / "pkg", env)[0] == tmp_path / "root" / "ntheo_pin" / key


def test_configure_uses_the_users_root_and_a_child_does_not_nest_it(tmp_path):
    code = "from ntheo_pin.numba_setup import configure; import os; print(configure().path)"
    env = _env(NUMBA_CACHE_DIR=str(tmp_path))
    p = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True)
    assert p.returncode == 0, p.stderr
    assert p.stdout.strip() == str(tmp_path / "ntheo_pin" / cache_key())
    # a child inheriting the environment that configure() set gets the same folder
    child = subprocess.run(
        [sys.executable, "-c", f"import subprocess, sys; {code}; subprocess.run([sys.executable, '-c', {code!r}])"],
        env=env,
        capture_output=True,
        text=True,
    )
    assert child.stdout.split() == [str(tmp_path / "ntheo_pin" / cache_key())] * 2, child.stderr


def test_stale_sibling_folders_are_pruned_when_a_new_key_is_made(tmp_path):
    root = tmp_path / "ntheo_pin"
    old, recent, other = root / "0.1.0-00000000000000aa", root / "0.1.0-00000000000000bb", root / "notes"
    for d in (old, recent, other):
        d.mkdir(parents=True)
    os.utime(old, (1.0, 1.0))
    os.utime(other, (1.0, 1.0))
    numba_setup._prune(root / "0.1.0-00000000000000cc")
    assert not old.exists()
    assert recent.exists()
    assert other.exists()


# --------------------------------------------------------------------------- the notice
class _Tty(io.StringIO):
    def isatty(self) -> bool:
        return True


def _event(path: str, name: str = "kernel"):
    code = compile("def f(): pass", path, "exec").co_consts[0]
    func = types.FunctionType(code, {}, name)
    return types.SimpleNamespace(data={"dispatcher": types.SimpleNamespace(py_func=func)})


@pytest.fixture(autouse=True)
def _not_announced(monkeypatch):
    monkeypatch.setattr(numba_setup, "_announced", False)


@pytest.mark.parametrize("tty", [False, True])
def test_the_notice_comes_once_and_only_for_our_kernels(tty):
    out = _Tty() if tty else io.StringIO()
    progress = numba_setup._Progress(out, PKG)
    progress.start(_event("/elsewhere/theirs.py"))
    progress.end(_event("/elsewhere/theirs.py"))
    assert out.getvalue() == ""
    for name in ("face_serial", "_nb_quartic"):
        progress.start(_event(str(PKG / "solve" / "kernels" / "drivers.py"), name))
    progress.end(_event(str(PKG / "solve" / "kernels" / "drivers.py")))
    progress.finish()
    text = out.getvalue()
    assert text.startswith(NOTICE + "\n")
    assert text.count(NOTICE_HEAD) == 1
    if tty:  # progress lines on a terminal (overwritten), then the summary
        assert "\r  0/2 compiled, 0 s: _nb_quartic" in text
        assert text.rstrip().endswith("compiled 1 kernels in 0 s")
    else:
        assert text == NOTICE + "\n"


def test_announced_early_the_notice_is_not_repeated_at_the_first_compile():
    out = io.StringIO()
    numba_setup.announce(out, "about a minute")
    numba_setup.announce(out)
    progress = numba_setup._Progress(out, PKG)
    progress.start(_event(str(PKG / "solve" / "kernels" / "drivers.py")))
    assert out.getvalue() == NOTICE.replace("about 20 s", "about a minute") + "\n"


def test_an_empty_cache_folder_is_told_from_a_filled_one(tmp_path):
    code = (
        "from ntheo_pin.numba_setup import cache_is_empty, configure; import pathlib; "
        "print(cache_is_empty()); d = configure().path / 'solve_x'; d.mkdir(); "
        "(d / 'k.f-1.py311.nbc').touch(); print(cache_is_empty()); "
        "(d / 'k.f-1.py311.nbi').touch(); print(cache_is_empty())"
    )
    p = subprocess.run(
        [sys.executable, "-c", code], env=_env(NUMBA_CACHE_DIR=str(tmp_path)), capture_output=True, text=True
    )
    assert p.stdout.split() == ["True", "True", "False"], p.stderr


def test_the_progress_line_is_redrawn_while_a_compile_runs():
    out = _Tty()
    progress = numba_setup._Progress(out, PKG, tick_s=0.01)
    progress.start(_event(str(PKG / "solve" / "kernels" / "drivers.py"), "face_serial"))
    deadline = time.monotonic() + 10
    while out.getvalue().count("\r  0/1 compiled") < 3 and time.monotonic() < deadline:
        time.sleep(0.01)
    progress.finish()
    assert out.getvalue().count("\r  0/1 compiled") >= 3
    assert progress.ticker is not None
    assert not progress.ticker.is_alive()


def test_a_stop_signal_lost_in_a_c_callback_still_stops_the_command(tmp_path):
    # numba compiling: a SIGINT/SIGTERM can land in llvmlite's ctypes callback, where the
    # handler's exception is "ignored"; sys.unraisablehook then ends the command
    code = (
        "import os, sys\n"
        "from ntheo_pin.cli import main as m\n"
        "m = sys.modules['ntheo_pin.cli.main']\n"
        "from ntheo_pin.files.atomic import Outputs\n"
        "class Lost:\n"
        "    def __del__(self):\n"
        "        raise m.Interrupted(15)\n"
        "with m._signals_handled(), Outputs() as outs:\n"
        f"    out = outs.add({str(tmp_path / 'out.csv')!r})\n"
        "    out.file.write(b'partial')\n"
        "    x = Lost(); del x\n"
        "    print('went on', flush=True)\n"
    )
    p = subprocess.run([sys.executable, "-c", code], env=_env(), capture_output=True, text=True)
    assert p.returncode == 143, (p.stdout, p.stderr)
    assert "went on" not in p.stdout, (p.stdout, p.stderr)
    assert p.stderr == "ntheo: interrupted (SIGTERM); unfinished outputs removed\n", p.stderr
    assert os.listdir(tmp_path) == []


# --------------------------------------------------------------------------- environment
CORES = numba_setup.usable_cores()
BAD_ENV = [
    ("NUMBA_NUM_THREADS", "0"),
    ("NUMBA_NUM_THREADS", "junk"),
    ("NUMBA_NUM_THREADS", "-1"),
    ("NUMBA_NUM_THREADS", ""),
    ("NUMBA_NUM_THREADS", str(CORES + 1)),
    ("NTHEO_MAX_INPUT_BYTES", "junk"),
    ("NTHEO_MAX_INPUT_BYTES", "-5"),
    ("NTHEO_MAX_INPUT_BYTES", "0"),
]


@pytest.mark.parametrize(("var", "value"), BAD_ENV)
def test_a_bad_environment_value_is_refused_by_ntheo_aim(var, value, tmp_path):
    (tmp_path / "one.csv").write_text("x,y,z\n1000,2000,500\n")
    p = _ntheo(["aim", "one.csv"], _env(**{var: value}), cwd=tmp_path)
    assert p.returncode == 2, p.stderr
    assert p.stderr.startswith("ntheo: error: environment variable ")
    assert var in p.stderr
    assert repr(value) in p.stderr
    assert "Traceback" not in p.stderr
    assert p.stdout == ""


@pytest.mark.parametrize(("var", "value"), [("NUMBA_NUM_THREADS", "0"), ("NTHEO_MAX_INPUT_BYTES", "-5")])
def test_every_command_refuses_a_bad_environment_value(var, value, monkeypatch, capsys):
    monkeypatch.setenv(var, value)
    for name in cli_main.COMMANDS:
        assert cli_main.main([name]) == 2, name
        err = capsys.readouterr().err
        assert err.startswith(f"ntheo: error: environment variable {var}: {value!r}"), (name, err)


def test_max_input_size_overrides_a_bad_environment_value(monkeypatch, tmp_path, capsys):
    monkeypatch.setenv("NTHEO_MAX_INPUT_BYTES", "junk")
    monkeypatch.chdir(tmp_path)
    assert cli_main.main(["--max-input-size", "1M", "examples", "ex"]) == 0
    assert (tmp_path / "ex" / "targets.csv").is_file()


def test_good_thread_counts_pass():
    for value in ("1", str(CORES), f" {CORES} "):
        numba_setup.check_numba_threads(environ={"NUMBA_NUM_THREADS": value})
    numba_setup.check_numba_threads(environ={})
    # the library (configure) allows more threads than cores, as numba does
    numba_setup.check_numba_threads(False, environ={"NUMBA_NUM_THREADS": str(CORES + 3)})


# --------------------------------------------------------------------------- help
def test_help_lists_every_command_without_importing_numpy_or_numba():
    code = (
        "import sys\nfrom ntheo_pin.cli.main import main\ntry:\n    main(['--help'])\n"
        "except SystemExit:\n    pass\nprint(sorted(m for m in ('numpy', 'numba', 'ntheo_pin.solve') "
        "if m in sys.modules))\n"
    )
    p = subprocess.run([sys.executable, "-c", code], env=_env(), capture_output=True, text=True)
    assert p.returncode == 0, p.stderr
    assert p.stdout.rstrip().endswith("[]"), p.stdout
    for name in cli_main.COMMANDS:
        assert f"\n    {name} " in p.stdout, name


def _helps(parser: argparse.ArgumentParser) -> dict[str, str | None]:
    sub = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    return {a.dest: a.help for a in sub._choices_actions}


def test_the_summary_help_is_each_commands_own_read_without_importing_it():
    for name in cli_main.COMMANDS:  # each one's help is found in its source (no import fallback)
        module = cli_main._SHARED.get(name, (name, "register"))[0]
        src = (PKG / "cli" / (module.replace("-", "_") + ".py")).read_text(encoding="utf-8")
        assert name in [m.group(1) for m in cli_main._HELP_CALL.finditer(src)], name
    assert _helps(cli_main.build_parser(summary=True)) == _helps(cli_main.build_parser())


# --------------------------------------------------------------------------- cold caches
def _dispatchers() -> list[tuple[str, str]]:
    """``(module, index file name)`` of every numba dispatcher of the kernel modules (on one
    core, the parallel ones are never called: left out)."""
    from numba.core.registry import CPUDispatcher

    out = []
    for rel in kernel_files():
        mod = importlib.import_module("ntheo_pin." + rel[:-3].replace("/", "."))
        for value in vars(mod).values():
            if (
                isinstance(value, CPUDispatcher)
                and value.py_func.__module__ == mod.__name__
                and (CORES > 1 or not value.targetoptions.get("parallel"))
            ):
                f = value.py_func
                stem = Path(f.__code__.co_filename).stem
                out.append(
                    (
                        mod.__name__,
                        f"{stem}.{f.__qualname__}-{f.__code__.co_firstlineno}"
                        f".py{sys.version_info[0]}{sys.version_info[1]}.nbi",
                    )
                )
    return sorted(set(out))


def test_warmup_from_a_cold_cache_speaks_compiles_every_kernel_and_later_commands_wait_for_none(tmp_path):
    env = _env(NUMBA_CACHE_DIR=str(tmp_path / "cache"))
    p = _ntheo(["warmup"], env, cwd=tmp_path)
    assert p.returncode == 0, p.stderr
    lines = p.stderr.splitlines()
    assert lines[0] == NOTICE.replace("about 20 s", "about a minute"), p.stderr
    assert lines[-1].startswith("warmup: "), p.stderr
    assert len(lines) == 2, p.stderr
    assert str(tmp_path / "cache" / "ntheo_pin" / cache_key()) in lines[-1]
    made = {f.name for f in (tmp_path / "cache").rglob("*.nbi")}
    missing = [d for d in _dispatchers() if d[1] not in made]
    assert not missing, f"kernels ntheo warmup does not compile: {missing}"
    # the commands' paths (faces, threads, methods, limits, a URDF chain) load, never compile
    assert _ntheo(["examples", "ex"], env, cwd=tmp_path).returncode == 0
    with open(tmp_path / "many.csv", "w") as fh:
        fh.write("x,y,z\n")
        for i in range(PAR_ROWS):
            fh.write(f"{1000 + i},{2000 - i % 97},{500 + i % 13}\n")
    assert (
        _ntheo(
            ["urdf", "--instrument", "ex/instruments/table1-limited.json", "-o", "t.urdf"], env, cwd=tmp_path
        ).returncode
        == 0
    )
    runs = [
        ["aim", "many.csv", "--face", "all", "--threads", "2", "-o", "a.csv"],
        ["aim", "many.csv", "--face", "2", "-o", "b.npy"],
        ["aim", "many.csv", "--method", "linear", "--threads", "1", "-o", "c.csv"],
        [
            "aim",
            "ex/instruments/table1-limited-targets.csv",
            "--instrument",
            "ex/instruments/table1-limited.json",
            "--face",
            "all",
        ],
        [
            "aim",
            "ex/robot/tiago-head-targets.csv",
            "--urdf",
            "t.urdf",
            "--joints",
            "vertical",
            "horizontal",
            "--frame",
            "laser",
        ],
        ["reproduce"],
    ]
    for args in runs:
        r = _ntheo(args, env, cwd=tmp_path)
        assert r.returncode in (0, 3), (args, r.stderr[-2000:])
        assert NOTICE_HEAD not in r.stderr, (args, r.stderr[-2000:])


def _unprivileged() -> list[str]:
    return ["setpriv", "--reuid=65534", "--regid=65534", "--clear-groups"]


@pytest.mark.skipif(
    not hasattr(os, "geteuid") or os.geteuid() != 0 or shutil.which("setpriv") is None,
    reason="needs root and setpriv to run as an unprivileged user",
)
def test_a_read_only_install_runs_for_a_user_without_a_writable_home():
    import tempfile

    tmp_path = Path(tempfile.mkdtemp(prefix="ntheo-read-only-"))  # pytest's is root's only
    try:
        _read_only_run(tmp_path)
    finally:
        os.chmod(tmp_path, 0o755)
        for root, dirs, _ in os.walk(tmp_path):
            for name in dirs:
                os.chmod(os.path.join(root, name), 0o755)
        shutil.rmtree(tmp_path)


def _read_only_run(tmp_path: Path) -> None:
    base = tmp_path / "site"
    pkg = _copy_package(base)
    work = tmp_path / "work"
    work.mkdir()
    (work / "one.csv").write_text("x,y,z\n1000,2000,500\n")
    for root, dirs, files in os.walk(tmp_path):  # readable by all, writable by none
        for name in dirs + files:
            path = os.path.join(root, name)
            mode = os.stat(path).st_mode
            os.chmod(
                path,
                (
                    mode
                    | stat.S_IRUSR
                    | stat.S_IRGRP
                    | stat.S_IROTH
                    | (stat.S_IXUSR | stat.S_IXGRP | stat.S_IXOTH if stat.S_ISDIR(mode) else 0)
                )
                & ~(stat.S_IWUSR | stat.S_IWGRP | stat.S_IWOTH),
            )
    os.chmod(tmp_path, 0o555)
    env = _env(PYTHONPATH=str(base), HOME="/nonexistent", PYTHONDONTWRITEBYTECODE="1")
    env.pop("XDG_CACHE_HOME", None)
    code = "import ntheo_pin, sys; print(ntheo_pin.__file__)"
    where = subprocess.run(
        _unprivileged() + [sys.executable, "-c", code], env=env, cwd=work, capture_output=True, text=True
    )
    assert where.stdout.strip() == str(pkg / "__init__.py"), where.stderr
    small = subprocess.run(
        _unprivileged() + [sys.executable, "-m", "ntheo_pin.cli", "aim", "one.csv"],
        env=env,
        cwd=work,
        capture_output=True,
        text=True,
        timeout=900,
    )
    assert small.returncode == 0, small.stderr
    assert "Traceback" not in small.stderr, small.stderr
    assert numba_setup._NOTICE_MEMORY not in small.stderr  # the numpy backend: nothing compiled
    p = subprocess.run(
        _unprivileged() + [sys.executable, "-m", "ntheo_pin.cli", "aim", "one.csv", "--backend", "numba"],
        env=env,
        cwd=work,
        capture_output=True,
        text=True,
        timeout=900,
    )
    assert p.returncode == 0, p.stderr
    assert p.stdout.splitlines()[1].startswith("0,1000.0,2000.0,500.0,1,1.0988762441195"), p.stdout
    err = p.stderr.splitlines()
    assert err[0].startswith("ntheo: note: no writable folder for the compiled kernels"), p.stderr
    assert "compiled in memory for this run" in err[0]
    assert "Traceback" not in p.stderr
    assert err[1] == numba_setup._NOTICE_MEMORY, p.stderr
    assert len(err) == 2, p.stderr
