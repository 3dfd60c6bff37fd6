"""The ``ntheo`` command line: the parser with every command, and the entry point.

Parses arguments, calls the library, formats output; no math here.  Each
command is one module of this package with ``register(subparsers)`` and
``run(args) -> int``; :data:`COMMANDS` lists them in help order.  Only the
module of the command being run is imported (``ntheo aim`` does not load the
viewer, the plots or the URDF writer); ``ntheo --help`` imports none of them
(it reads each one's ``help=`` from its source).  Exit codes: :mod:`.common`;
an unusable ``NUMBA_NUM_THREADS`` or ``NTHEO_MAX_INPUT_BYTES`` is refused (exit
2) by every command.  A kernel compiled during a command (a first run) is
announced on stderr (:func:`ntheo_pin.numba_setup.compile_notice`).

SIGINT (Ctrl-C), SIGTERM and SIGHUP stop a command cleanly: the outputs being
written are discarded (their temporaries removed; see
:mod:`ntheo_pin.files.atomic`), one line is printed on stderr, and the exit
code is 128 + the signal number (130, 143, 129), as for a process killed by it.
"""

from __future__ import annotations

import argparse
import contextlib
import os
import re
import signal
import sys
from importlib import import_module
from typing import Iterator, Sequence

from ..errors import NTheoError
from ..files.atomic import remove_temporaries
from ..files.inputs import DEFAULT_MAX_INPUT_BYTES, MAX_INPUT_BYTES_ENV, max_input_bytes, parse_size
from ..numba_setup import ESTIMATE, announce, cache_is_empty, check_numba_threads

# numpy, numba and the commands' modules are imported only for the command being run
# (their exit codes, from .common, too): `ntheo --help` lists the commands without them

__all__ = ["main", "build_parser", "COMMANDS", "Interrupted", "SIGNALS"]

#: The commands (each the name of its module in this package), in help order.
COMMANDS = ("aim", "forward", "reproduce", "demo", "urdf", "view", "gaze", "experiment", "error-map",
            "calibrate", "guide", "intersect", "track", "trace", "examples", "warmup")
#: Commands registered by another command's module: name -> (module, register function).
_SHARED = {"trace": ("track", "register_trace")}

#: Commands that aim whatever their input: on an empty kernel cache they say at once that they compile.
AIMING = ("aim", "reproduce", "demo", "view", "gaze", "experiment", "error-map", "guide", "track", "trace",
          "warmup")
#: How long a command compiles on an empty cache, where not :data:`~ntheo_pin.numba_setup.ESTIMATE`.
_ESTIMATES = {"warmup": "about a minute"}

#: A command module's ``sub.add_parser("name", help="...")``, read without importing it.
_HELP_CALL = re.compile(r'add_parser\(\s*"([\w-]+)",\s*help=((?:\s*"[^"\\\n]*")+)\s*,')


#: Signals that stop a command cleanly (exit 128 + signal number).
SIGNALS = (signal.SIGINT, signal.SIGTERM, signal.SIGHUP)


class Interrupted(KeyboardInterrupt):
    """Raised in the main thread by the handler of one of :data:`SIGNALS`.

    A KeyboardInterrupt (so a BaseException): no ``except Exception`` swallows it
    on its way out of the ``with`` blocks that discard the outputs, and a loop
    that stops on Ctrl-C (the live viewer's) stops the same way on SIGTERM or SIGHUP.
    """

    def __init__(self, signum: int) -> None:
        super().__init__(signum)
        self.signum = signum


def _size(text: str) -> int:
    try:
        return parse_size(text)
    except ValueError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None


def _signal_name(signum: int) -> str:
    try:
        return signal.Signals(signum).name
    except ValueError:
        return f"signal {signum}"


@contextlib.contextmanager
def _signals_handled() -> Iterator[None]:
    """Turn :data:`SIGNALS` into :class:`Interrupted` while a command runs.

    A second signal while the first unwinds removes the temporaries and exits
    at once.  Signals that were ignored (``nohup``) stay ignored; outside the
    main thread nothing is installed.  Where the signal lands in a callback
    from C, which cannot raise (numba compiling a kernel: llvmlite's object
    cache callback), the lost :class:`Interrupted` reaches ``sys.unraisablehook``:
    then the temporaries are removed and the process exits at once, as for a
    second signal (else a first-run compile would go on after Ctrl-C).
    """
    hit: list[int] = []

    def handler(signum: int, frame) -> None:
        if hit:
            remove_temporaries()
            os.write(2, f"ntheo: interrupted ({_signal_name(signum)})\n".encode())
            os._exit(128 + signum)
        hit.append(signum)
        raise Interrupted(signum)

    previous_hook = sys.unraisablehook

    def unraisable(info) -> None:
        if isinstance(info.exc_value, Interrupted):
            remove_temporaries()
            os.write(2, f"ntheo: interrupted ({_signal_name(info.exc_value.signum)}); unfinished "
                     "outputs removed\n".encode())
            os._exit(128 + info.exc_value.signum)
        previous_hook(info)

    old = {}
    try:
        for sig in SIGNALS:
            if signal.getsignal(sig) is not signal.SIG_IGN:
                old[sig] = signal.signal(sig, handler)
    except ValueError:          # not the main thread: leave the handlers alone
        pass
    if old:
        sys.unraisablehook = unraisable
    try:
        yield
    finally:
        for sig, h in old.items():
            signal.signal(sig, h)
        if old:
            sys.unraisablehook = previous_hook


@contextlib.contextmanager
def _input_limit(limit: int | None) -> Iterator[None]:
    """``--max-input-size``: set :data:`MAX_INPUT_BYTES_ENV` for the command, then restore it."""
    if limit is None:
        yield
        return
    saved = os.environ.get(MAX_INPUT_BYTES_ENV)
    os.environ[MAX_INPUT_BYTES_ENV] = str(limit)
    try:
        yield
    finally:
        if saved is None:
            os.environ.pop(MAX_INPUT_BYTES_ENV, None)
        else:
            os.environ[MAX_INPUT_BYTES_ENV] = saved


class _Version(argparse.Action):
    """``--version``: the installed version, read (importlib.metadata) only when asked for."""

    def __call__(self, parser, namespace, values, option_string=None) -> None:
        from importlib.metadata import version
        parser.exit(message=f"ntheo {version('ntheo_pin')}\n")


def _register(sub, name: str) -> None:
    """Add command ``name`` with all its options (its module imported)."""
    module, func = _SHARED.get(name, (name, "register"))
    getattr(import_module(f"{__package__}.{module.replace('-', '_')}"), func)(sub)


def _summary(sub, name: str) -> None:
    """Add command ``name`` with only its one-line help, read from its module's source (else imported)."""
    module = _SHARED.get(name, (name, "register"))[0]
    path = os.path.join(os.path.dirname(__file__), module.replace("-", "_") + ".py")
    try:
        with open(path, encoding="utf-8") as fh:
            found = [m for m in _HELP_CALL.finditer(fh.read()) if m.group(1) == name]
    except OSError:
        found = []
    if not found:
        _register(sub, name)
        return
    sub.add_parser(name, help="".join(re.findall(r'"([^"]*)"', found[0].group(2))))


def build_parser(commands: Sequence[str] = COMMANDS, *, summary: bool = False) -> argparse.ArgumentParser:
    """The argument parser with the commands ``commands`` (default: every one of :data:`COMMANDS`).

    ``summary``: each command with its one-line help only, its module not imported
    (enough for ``ntheo --help`` and for a missing or unknown command).
    """
    parser = argparse.ArgumentParser(
        prog="ntheo", description="Non-orthogonal shafting laser theodolite: aim, "
        "forward kinematics, URDF/Pinocchio, meshcat.")
    parser.add_argument("--version", action=_Version, nargs=0, default=argparse.SUPPRESS,
                        help="show program's version number and exit")
    parser.add_argument("--max-input-size", metavar="BYTES", type=_size, default=None,
                        help="largest JSON or URDF input file read (e.g. 64M; default "
                        f"{DEFAULT_MAX_INPUT_BYTES >> 20}M, or ${MAX_INPUT_BYTES_ENV})")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    sub.required = True
    for name in commands:
        if summary:
            _summary(sub, name)
        else:
            _register(sub, name)
    return parser


def _command_of(argv: list[str]) -> tuple[str, ...]:
    """The one command named in ``argv`` (its first word that is no option), or every command."""
    i = 0
    while i < len(argv):
        a = argv[i]
        if a == "--max-input-size":
            i += 2
            continue
        if not a.startswith("-"):
            return (a,) if a in COMMANDS else COMMANDS
        i += 1
    return COMMANDS


def _beam_axes():
    from ..robot.urdf import BEAM_AXES
    return BEAM_AXES


def _join_axis_values(argv: list[str]) -> list[str]:
    """``--axis -x`` as ``--axis=-x``: argparse takes a value starting with '-' for an option."""
    out: list[str] = []
    i = 0
    while i < len(argv):
        if argv[i] == "--axis" and i + 1 < len(argv) and argv[i + 1] in _beam_axes():
            out.append(f"--axis={argv[i + 1]}")
            i += 2
            continue
        out.append(argv[i])
        i += 1
    return out


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``ntheo`` console script; returns the exit code."""
    with _signals_handled():
        try:
            return _run(argv)
        except Interrupted as exc:
            remove_temporaries()
            print(f"ntheo: interrupted ({_signal_name(exc.signum)}); unfinished outputs removed",
                  file=sys.stderr)
            return 128 + exc.signum


def _check_environment(words: list[str]) -> None:
    """Refuse an unusable NUMBA_NUM_THREADS, or NTHEO_MAX_INPUT_BYTES unless ``--max-input-size``
    overrides it, before the command's module is imported (NTheoError naming the variable)."""
    check_numba_threads()
    if not any(w == "--max-input-size" or w.startswith("--max-input-size=") for w in words):
        max_input_bytes()


def _announce_a_first_run(command: str, words: list[str]) -> None:
    """The compile notice at once (before numba is imported) when ``command`` aims and no kernel
    is cached yet; else it comes, if at all, at the first compile."""
    if command in AIMING and not {"-h", "--help"} & set(words) and cache_is_empty():
        announce(estimate=_ESTIMATES.get(command, ESTIMATE))


def _run(argv: Sequence[str] | None) -> int:
    from ..numba_setup import compile_notice

    raw = list(sys.argv[1:] if argv is None else argv)
    commands = _command_of(raw)
    try:
        if len(commands) == 1:      # a command is named (else: help or a usage error)
            _check_environment(raw)
            _announce_a_first_run(commands[0], raw)
        words = _join_axis_values(raw)
        args = build_parser(commands, summary=len(commands) > 1).parse_args(words)
    except NTheoError as exc:
        print(f"ntheo: error: {exc}", file=sys.stderr)
        return 2                    # EXIT_INPUT (of .common, not imported yet)
    from .common import EXIT_BROKEN_PIPE, EXIT_INPUT, cli_words
    try:
        notice = (compile_notice(estimate=_ESTIMATES.get(args.command, ESTIMATE))
                  if "numba" in sys.modules else contextlib.nullcontext())
        with _input_limit(args.max_input_size), notice:
            return int(args.func(args))
    except NTheoError as exc:
        print(f"ntheo: error: {cli_words(str(exc))}", file=sys.stderr)
        return EXIT_INPUT
    except BrokenPipeError:
        # the reader went away (e.g. `| head`): stop quietly, without a second
        # error when Python flushes stdout at exit; the output was not all
        # delivered, so exit as a process killed by SIGPIPE would (128 + 13)
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        return EXIT_BROKEN_PIPE
