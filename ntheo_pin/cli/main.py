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

import os
import signal


def _early_exit(signum: int, frame) -> None:  # pragma: no cover - start-up only
    os.write(2, f"ntheo: interrupted ({signal.Signals(signum).name})\n".encode())
    os._exit(128 + signum)


def _early_handlers() -> dict:
    """Exit at once on SIGINT/SIGTERM/SIGHUP while the imports below run (restored after them)."""
    old = {}
    try:
        for sig in (signal.SIGINT, signal.SIGTERM, signal.SIGHUP):
            if signal.getsignal(sig) is not signal.SIG_IGN:
                old[sig] = signal.signal(sig, _early_exit)
    except ValueError:  # imported outside the main thread
        pass
    return old


_STARTUP_HANDLERS = _early_handlers()

import argparse  # noqa: E402 - after the start-up handlers on purpose
import contextlib  # noqa: E402
import io  # noqa: E402
import re  # noqa: E402
import sys  # noqa: E402
from collections.abc import Iterator, Sequence  # noqa: E402
from importlib import import_module  # noqa: E402
from typing import Any  # noqa: E402

from ..errors import NTheoError  # noqa: E402
from ..files.atomic import FdWriter, defer_signal, remove_temporaries, same_file  # noqa: E402
from ..files.inputs import (  # noqa: E402
    DEFAULT_MAX_INPUT_BYTES,
    MAX_INPUT_BYTES_ENV,
    input_limit,
    max_input_bytes,
    parse_size,
    read_package_text,
)
from ..numba_setup import ESTIMATE, announce, cache_is_empty, check_numba_threads  # noqa: E402

for _sig, _handler in _STARTUP_HANDLERS.items():
    signal.signal(_sig, _handler)

#: Exit codes used before :mod:`.common` is imported (the same values: 0, 2, 141).
_EXIT_OK, _EXIT_INPUT, _EXIT_BROKEN_PIPE = 0, 2, 141

# numpy, numba and the commands' modules are imported only for the command being run
# (their exit codes, from .common, too): `ntheo --help` lists the commands without them

__all__ = ["main", "console_main", "build_parser", "COMMANDS", "Interrupted", "SIGNALS"]

#: The commands (each the name of its module in this package), in help order.
COMMANDS = (
    "aim",
    "forward",
    "reproduce",
    "demo",
    "urdf",
    "view",
    "gaze",
    "experiment",
    "error-map",
    "calibrate",
    "guide",
    "intersect",
    "track",
    "trace",
    "examples",
    "warmup",
)
#: Commands registered by another command's module: name -> (module, register function).
_SHARED = {"trace": ("track", "register_trace")}

#: Commands that aim whatever their input: on an empty kernel cache they say at once that they compile.
AIMING = ("aim", "reproduce", "demo", "view", "gaze", "experiment", "error-map", "guide", "track", "trace", "warmup")
#: Aiming commands that say themselves whether they compile (``aim``: its numpy path for a small
#: input loads no compiled kernel, which it knows once the input is read).
_SELF_ANNOUNCED = ("aim",)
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
        if defer_signal(signum):  # outputs being renamed: raised again when they are
            return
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
            os.write(
                2, f"ntheo: interrupted ({_signal_name(info.exc_value.signum)}); unfinished outputs removed\n".encode()
            )
            os._exit(128 + info.exc_value.signum)
        previous_hook(info)

    old = {}
    try:
        for sig in SIGNALS:
            if signal.getsignal(sig) is not signal.SIG_IGN:
                old[sig] = signal.signal(sig, handler)
    except ValueError:  # not the main thread: leave the handlers alone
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


class _Version(argparse.Action):
    """``--version``: the installed version, read (importlib.metadata) only when asked for."""

    def __call__(self, parser, namespace, values, option_string=None) -> None:
        from importlib.metadata import version

        parser._print_message(f"ntheo {version('ntheo_pin')}\n", sys.stdout)  # stdout, as argparse's
        parser.exit()


def _register(sub, name: str) -> None:
    """Add command ``name`` with all its options (its module imported)."""
    module, func = _SHARED.get(name, (name, "register"))
    getattr(import_module(f"{__package__}.{module.replace('-', '_')}"), func)(sub)


def _summary(sub, name: str) -> None:
    """Add command ``name`` with only its one-line help, read from its module's source (else imported)."""
    module = _SHARED.get(name, (name, "register"))[0]
    path = os.path.join(os.path.dirname(__file__), module.replace("-", "_") + ".py")
    source = read_package_text(path)
    found = [m for m in _HELP_CALL.finditer(source or "") if m.group(1) == name]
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
        prog="ntheo",
        description="Non-orthogonal shafting laser theodolite: aim, forward kinematics, URDF/Pinocchio, meshcat.",
    )
    parser.add_argument(
        "--version", action=_Version, nargs=0, default=argparse.SUPPRESS, help="show program's version number and exit"
    )
    parser.add_argument(
        "--max-input-size",
        metavar="BYTES",
        type=_size,
        default=None,
        help="largest JSON or URDF input file read (e.g. 64M; default "
        f"{DEFAULT_MAX_INPUT_BYTES >> 20}M, or ${MAX_INPUT_BYTES_ENV})",
    )
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    sub.required = True
    for name in commands:
        if summary:
            _summary(sub, name)
        else:
            _register(sub, name)
    parser.command_parsers = sub.choices  # type: ignore[attr-defined]  # usage of each command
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


#: The options and positionals that name input files, and those that name outputs
#: (argparse ``dest``s of every command): an output may not be one of the inputs.
INPUT_DESTS = (
    "targets",
    "angles",
    "observations",
    "nominal",
    "instrument",
    "initial",
    "error_model",
    "q0",
    "urdf",
    "station",
)
OUTPUT_DESTS = ("output", "report", "html", "csv")


def _paths(args: argparse.Namespace, dests: Sequence[str]) -> list[tuple[str, str]]:
    """``(dest, path)`` of every file named by ``dests`` in ``args`` (``-`` and package:// left out)."""
    out = []
    for dest in dests:
        value = getattr(args, dest, None)
        for v in value if isinstance(value, list) else [value]:
            if isinstance(v, str) and v and v not in ("-",) and not v.startswith("package://"):
                out.append((dest, v))
    return out


def _refuse_output_onto_input(args: argparse.Namespace) -> None:
    """Refuse an output that is one of the inputs (``os.stat`` identity: links, hard links).

    Raises:
        NTheoError: naming both options and paths.
    """
    inputs = []
    for dest, path in _paths(args, INPUT_DESTS):
        try:
            inputs.append((dest, path, os.stat(path)))
        except OSError:
            pass  # its reader names the problem
    for odest, opath in _paths(args, OUTPUT_DESTS):
        try:
            ost = os.stat(opath)
        except OSError:
            continue
        for idest, ipath, ist in inputs:
            if same_file(ost, ist):
                raise NTheoError(
                    f"the output {_option(odest)} {opath!r} is the input "
                    f"{_option(idest)} {ipath!r} (the same file): refusing to "
                    "overwrite an input; write the output elsewhere"
                )


def _option(dest: str) -> str:
    return {
        "output": "-o",
        "targets": "TARGETS",
        "angles": "ANGLES",
        "observations": "OBSERVATIONS",
        "nominal": "NOMINAL",
    }.get(dest, "--" + dest.replace("_", "-"))


def _closed_streams() -> list[str]:
    """Names of the standard streams that are closed; their descriptors are taken by /dev/null.

    Taking them keeps a file opened later from becoming descriptor 1 (and
    receiving what is printed).
    """
    closed = []
    for fd, name in ((0, "stdin"), (1, "stdout"), (2, "stderr")):
        try:
            os.fstat(fd)
            fd_closed = False
        except OSError:
            fd_closed = True
            nfd = os.open(os.devnull, os.O_RDWR)
            if nfd != fd:
                os.dup2(nfd, fd)
                os.close(nfd)
        if getattr(sys, name) is None or (fd_closed and getattr(sys, name) is getattr(sys, f"__{name}__")):
            closed.append(name)
    return closed


def _refuse_closed(closed: list[str]) -> int:
    """Exit 2 for a closed standard output or error, the message on the stream that is left."""
    names = {"stdout": "the standard output", "stderr": "the standard error"}
    what = " and ".join(names[n] for n in closed)
    message = f"ntheo: error: {what} {'is' if len(closed) == 1 else 'are'} closed: an unusable output\n"
    for name in ("stderr", "stdout"):
        stream = getattr(sys, name)
        if name not in closed and stream is not None:
            try:
                stream.write(message)
                stream.flush()
            except (OSError, ValueError):
                continue
            break
    return _EXIT_INPUT


class _Stdout:
    """The process's standard output written through :class:`FdWriter` while a command runs.

    Only the interpreter's own ``sys.stdout`` is replaced (not a test's capture).
    :meth:`finish` flushes it and turns a failed write into the exit code.
    """

    def __init__(self) -> None:
        saved: Any = sys.stdout
        self.saved = saved
        self.raw: FdWriter | None = None
        original: Any = sys.__stdout__
        if saved is None or saved is not original:
            return
        try:
            fd = saved.fileno()
            saved.flush()
        except (OSError, ValueError):
            return
        self.raw = FdWriter(fd)
        sys.stdout = io.TextIOWrapper(
            io.BufferedWriter(self.raw, 1 << 16),
            encoding=saved.encoding,
            errors=saved.errors,
            line_buffering=bool(saved.line_buffering),
        )

    def failed(self) -> bool:
        """True once a write to the standard output failed."""
        return self.raw is not None and self.raw.error is not None

    def finish(self, rc: int) -> int:
        """Flush; the exit code: ``rc``, 141 (reader gone) or 2 (write failed: one message)."""
        if self.raw is None:
            return rc
        try:
            sys.stdout.flush()
        except OSError:
            pass  # kept in self.raw.error
        error = self.raw.error
        sys.stdout = self.saved
        if error is None:
            return rc
        if isinstance(error, BrokenPipeError):
            return _EXIT_BROKEN_PIPE
        if rc != _EXIT_INPUT:  # not yet reported
            print(f"ntheo: error: cannot write the standard output: {error.strerror or error}", file=sys.stderr)
        return _EXIT_INPUT


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``ntheo`` console script; returns the exit code."""
    with _signals_handled():
        closed = _closed_streams()
        if "stdout" in closed or "stderr" in closed:
            return _refuse_closed([n for n in closed if n != "stdin"])
        out = _Stdout()
        try:
            try:
                rc = _run(argv, out)
            except Interrupted as exc:
                remove_temporaries()
                print(f"ntheo: interrupted ({_signal_name(exc.signum)}); unfinished outputs removed", file=sys.stderr)
                rc = 128 + exc.signum
        except SystemExit as exc:  # argparse: --help, --version, a usage error
            code = exc.code if isinstance(exc.code, int) else (0 if exc.code is None else _EXIT_INPUT)
            raise SystemExit(out.finish(code)) from None
        return out.finish(rc)


def console_main() -> None:
    """The ``ntheo`` console script (and ``python -m ntheo_pin.cli``): :func:`main`, then exit.

    When the command is done and only the main thread is left, the exit handlers
    (``atexit``) run, the standard streams are flushed and the process ends at once
    (``os._exit``): the interpreter's teardown of every loaded module (numba, scipy,
    pyarrow: 0.1 s after a one-row aim, 0.3 s after a million rows, measured) is skipped.
    Anything else (a thread still running, a flush that fails) takes the usual exit.
    """
    try:
        rc = main()
    except SystemExit as exc:
        if not isinstance(exc.code, (int, type(None))):
            raise
        rc = exc.code or 0
    import atexit
    import threading

    if threading.active_count() == 1:
        atexit._run_exitfuncs()
        try:
            for stream in (sys.stdout, sys.stderr):
                if stream is not None:
                    stream.flush()
        except (OSError, ValueError):
            sys.exit(rc)  # the usual exit reports what it can
        os._exit(rc)
    sys.exit(rc)


def _parse(words: list[str], commands: tuple[str, ...]) -> argparse.Namespace:
    """The parsed arguments; an unknown option is reported with its command's usage."""
    parser = build_parser(commands, summary=len(commands) > 1)
    args, extra = parser.parse_known_args(words)
    if extra:
        sub = getattr(parser, "command_parsers", {}).get(getattr(args, "command", None))
        (sub or parser).error(f"unrecognized arguments: {' '.join(extra)}")
    return args


def _check_environment(words: list[str]) -> None:
    """Refuse an unusable NUMBA_NUM_THREADS or NTHEO_MAX_INPUT_BYTES (NTheoError naming it).

    Checked before the command's module is imported; ``--max-input-size`` overrides
    NTHEO_MAX_INPUT_BYTES.
    """
    check_numba_threads()
    if not any(w == "--max-input-size" or w.startswith("--max-input-size=") for w in words):
        max_input_bytes()


def _announce_a_first_run(command: str, words: list[str]) -> None:
    """The compile notice at once (before numba is imported) when ``command`` aims and no kernel is cached yet.

    Else it comes, if at all, at the first compile.
    """
    if command in AIMING and command not in _SELF_ANNOUNCED and not {"-h", "--help"} & set(words) and cache_is_empty():
        announce(estimate=_ESTIMATES.get(command, ESTIMATE))


def _run(argv: Sequence[str] | None, out: _Stdout) -> int:
    from ..numba_setup import compile_notice

    raw = list(sys.argv[1:] if argv is None else argv)
    commands = _command_of(raw)
    try:
        if len(commands) == 1:  # a command is named (else: help or a usage error)
            _check_environment(raw)
            _announce_a_first_run(commands[0], raw)
        words = _join_axis_values(raw)
        args = _parse(words, commands)
    except NTheoError as exc:
        print(f"ntheo: error: {exc}", file=sys.stderr)
        return _EXIT_INPUT
    from .common import EXIT_BROKEN_PIPE, EXIT_INPUT, cli_words

    try:
        _refuse_output_onto_input(args)
        kernels = args.command not in _SELF_ANNOUNCED and ("numba" in sys.modules or args.command in AIMING)
        notice = (
            compile_notice(estimate=_ESTIMATES.get(args.command, ESTIMATE)) if kernels else contextlib.nullcontext()
        )
        with input_limit(args.max_input_size), notice:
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
    except OSError:
        if out.failed():  # a print to the standard output failed: finish() says so
            return _EXIT_OK  # replaced by finish(): 2, or 141
        raise
