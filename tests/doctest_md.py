"""doctest_md: run the code blocks of Markdown pages and check their output.

Only the standard library is used (pytest is needed only by the test module that
calls `run_page`, tests/test_docs.py: one test per page, README.md and docs/*.md).
Usage by hand, from the repository root:

    python tests/doctest_md.py README.md docs/aiming.md    # exit 1 if a page fails
    python tests/doctest_md.py --update docs/aiming.md     # write the actual outputs in

Conventions (the whole contract; a page that breaks one fails with a message)
==============================================================================

Pages and blocks
    Every fenced code block (``` or ~~~, CommonMark rules: up to 3 spaces of
    indentation, a closing fence of the same character at least as long) is found
    in page order.  Its language is the first word of the info string:

      bash, sh, shell, console   -> shell block
      python, py, pycon          -> Python block
      anything else, or none     -> not run (text, json, csv, plain ```)

    Fences inside a multi-line HTML comment are ignored.  An unclosed fence is an
    error.  The blocks of one page run in order in ONE fresh temporary directory;
    the first failing block ends the page (later blocks are reported "not run").

Directives
    An HTML comment on the line(s) right above the fence (blank lines between are
    allowed), of the form  <!-- doctest: OPTION [OPTION ...] -->  where OPTION is

      skip        do not run this block (servers, illustrative or slow commands)
      exit=N      expected exit status of a shell *script* block (default 0)
      timeout=S   seconds allowed for each command / the block (default 300)

    Unknown options, and a directive not followed by a fence, are errors.  The
    comment is invisible in rendered Markdown.

Shell blocks
    * If the block has lines starting with "$ ", each such line is a command; the
      lines after it, up to the next "$ " line, are its expected output.  A command
      line ending in a backslash continues on the next line.  Non-blank text before
      the first "$ " line is an error.  A command's expected exit status is 0, or N
      when the command line ends in the comment "# exit N" (bash ignores the
      comment, so the rendered page shows readers the status too):
          $ ntheo aim missing.csv  # exit 2
    * A block without any "$ " line is a script: it runs as one `bash -e -o
      pipefail` script and only its exit status is checked (0, or exit=N).
    * Each command (each script) is a fresh `bash` process, stdin /dev/null.
      Output compared = stdout and stderr MERGED, in the order written, as a
      reader sees it in a terminal.
    * Only the current directory carries over: after each command the runner
      records bash's $PWD, and the next command (and the next Python block) starts
      there.  Shell variables, exports and functions do NOT carry over; set them
      on the line that uses them, or use a script block.
    * Environment: the runner's environment, with first on PATH a directory of
      wrapper scripts `ntheo`, `python`, `python3`, each `exec PYTHON ...` with
      PYTHON = the interpreter running the tests (sys.executable): so `ntheo` is
      `PYTHON -m ntheo_pin.cli`, the package of THIS checkout whether it is
      installed editable (`make test`) or found through PYTHONPATH (a worktree;
      PYTHONPATH entries are made absolute).  Also COLUMNS=80, LINES=24,
      TERM=dumb, NO_COLOR=1, LC_ALL=C.UTF-8, PYTHONHASHSEED=0.
    * When a command ends, anything it left running in its process group (e.g.
      `server &`) is killed.  A command over its timeout is killed and fails.

Python blocks
    * All Python blocks of a page share ONE namespace (__name__ == "__main__"), so
      later blocks use names from earlier ones.  They run in the pytest process
      with the page's current directory as cwd (restored afterwards); a SIGALRM
      timeout applies when run from the main thread.  (The temp dir is not put on
      sys.path.)
    * A block with ">>> " lines is an interactive session: each ">>> " line (plus
      its "... " continuation lines) is compiled in "single" mode like the REPL,
      so bare expressions print their repr; the following lines up to the next
      ">>> " line are the expected output (blank lines inside output need no
      <BLANKLINE>).  A bare "..." right after a statement that is already
      complete is an output wildcard, not a continuation.  An expected output
      starting with "Traceback (most recent call last):" expects an exception:
      only its last, non-indented lines ("ValueError: msg") are compared.
      Non-blank text before the first ">>> " is an error.
    * A block without ">>> " lines is executed; it fails only if it raises.
    * Output compared = stdout and stderr merged (print, warnings, logging to
      stderr).

Comparing output (shell and Python alike)
    * Trailing whitespace of every line, and blank lines at the start and end of
      the output, are ignored on both sides.
    * The line a first run prints while numba compiles the kernels ("ntheo:
      compiling the aiming kernels ...", ntheo_pin.numba_setup) is ignored: it
      depends on the machine's cache, not on the command.
    * An expected line that is just "..." matches any number of lines (also none).
    * "..." inside an expected line matches any text within that line, e.g.
      "done in ... s" or "theta1 mean ... mrad".
    * A float printed at full precision in the expected output (a decimal point
      or an exponent, and at least 12 significant digits, as repr prints a
      computed value) matches any number within a relative 1e-9 of it: the
      last digits of a computed value may change with the CPU, the libraries
      or a reordered sum, its first nine may not.  This holds at every
      magnitude: a residual of 3.4e-13 is compared to its nine digits too, so a
      page shows what the command prints.  Other numbers ("0.5", "7000.0",
      "17", "9.04e-14") are the digits shown and match exactly.  On a line with
      such a float or a "..." a run of spaces matches any run of spaces (a
      table's column padding follows the width of its numbers).
    * Everything else must match exactly.

Failures
    The message names the page and line of the block and of the command or
    example, the command, the expected and the actual exit status, and the
    expected and actual output with the first differing line marked.
"""

from __future__ import annotations

import code
import contextlib
import io
import os
import re
import signal
import subprocess
import sys
import tempfile
import threading
import traceback
from dataclasses import dataclass, field
from functools import lru_cache
from pathlib import Path

SHELL_LANGS = {"bash", "sh", "shell", "console"}
PYTHON_LANGS = {"python", "py", "pycon"}
DEFAULT_TIMEOUT = 300.0

_FENCE_OPEN = re.compile(r"^( {0,3})(`{3,}|~{3,})\s*([^`\s]*)[^`]*$")
_DIRECTIVE = re.compile(r"^\s*<!--\s*doctest:(.*?)-->\s*$")
_EXIT_MARK = re.compile(r"\s#\s*exit\s+(\d+)\s*$")
_ELLIPSIS = "..."


class PageError(Exception):
    """The page breaks a convention (bad directive, unclosed fence, ...)."""


class BlockFailure(AssertionError):
    """A block did not do what the page says; str() is the full report."""


# --------------------------------------------------------------------------- parsing


@dataclass
class Block:
    page: Path
    line: int  # 1-based line of the opening fence
    lang: str  # first word of the info string, lower case
    lines: list[str]  # content lines, fence indentation removed
    options: dict = field(default_factory=dict)

    @property
    def kind(self) -> str | None:
        if self.lang in SHELL_LANGS:
            return "shell"
        if self.lang in PYTHON_LANGS:
            return "python"
        return None

    @property
    def where(self) -> str:
        return f"{self.page}:{self.line}"

    def content_line(self, i: int) -> int:
        """Page line number of content line i (0-based)."""
        return self.line + 1 + i


def _parse_directive(text: str, page: Path, lineno: int) -> dict:
    opts: dict = {}
    for word in text.replace(",", " ").split():
        key, _, val = word.partition("=")
        try:
            if key == "skip" and not val:
                opts["skip"] = True
            elif key == "exit" and val:
                opts["exit"] = int(val)
            elif key == "timeout" and val:
                opts["timeout"] = float(val)
            else:
                raise ValueError
        except ValueError:
            raise PageError(
                f"{page}:{lineno}: unknown doctest directive option {word!r} (known: skip, exit=N, timeout=S)"
            ) from None
    return opts


def parse_page(path: str | os.PathLike) -> list[Block]:
    """All fenced code blocks of a Markdown page, in order, with their directives."""
    page = Path(path)
    text = page.read_text(encoding="utf-8").splitlines()
    blocks: list[Block] = []
    pending: dict | None = None
    pending_line = 0
    in_comment = False
    i = 0
    while i < len(text):
        line = text[i]
        if in_comment:
            in_comment = "-->" not in line
            i += 1
            continue
        d = _DIRECTIVE.match(line)
        if d:
            opts = _parse_directive(d.group(1), page, i + 1)
            pending = {**(pending or {}), **opts}
            pending_line = pending_line or i + 1
            i += 1
            continue
        if line.lstrip().startswith("<!--") and "-->" not in line:
            in_comment = True
            i += 1
            continue
        m = _FENCE_OPEN.match(line)
        if m:
            indent, fence, lang = len(m.group(1)), m.group(2), m.group(3).lower()
            close = re.compile(r"^ {0,3}" + re.escape(fence[0]) + "{" + str(len(fence)) + r",}\s*$")
            body = []
            j = i + 1
            while j < len(text) and not close.match(text[j]):
                raw = text[j]
                # CommonMark: remove up to `indent` spaces of the fence's indentation
                k = 0
                while k < indent and k < len(raw) and raw[k] == " ":
                    k += 1
                body.append(raw[k:])
                j += 1
            if j == len(text):
                raise PageError(f"{page}:{i + 1}: fence {fence}{lang} is never closed")
            blocks.append(Block(page, i + 1, lang, body, pending or {}))
            pending, pending_line = None, 0
            i = j + 1
            continue
        if line.strip() and pending is not None:
            raise PageError(f"{page}:{pending_line}: doctest directive is not followed by a code fence")
        i += 1
    if pending is not None:
        raise PageError(f"{page}:{pending_line}: doctest directive at the end of the page")
    return blocks


# --------------------------------------------------------------------------- matching


#: The first-run compile notice (ignored: it depends on the cache, not on the command).
_COMPILE_NOTICE = "ntheo: compiling the aiming kernels for this machine"


def _normalise(text: str) -> list[str]:
    lines = [ln.rstrip() for ln in text.replace("\r\n", "\n").split("\n") if not ln.startswith(_COMPILE_NOTICE)]
    while lines and not lines[0]:
        lines.pop(0)
    while lines and not lines[-1]:
        lines.pop()
    return lines


#: A float literal: a decimal point or an exponent (integers are not floats here).
_FLOAT = re.compile(r"(?<![\w.])[-+]?(?:\d+\.\d*|\.\d+|\d+(?=[eE]))(?:[eE][-+]?\d+)?(?![\w.])")
_ANY_NUMBER = r"([-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?|nan|inf|-inf)"
FLOAT_DIGITS = 12  # significant digits that make an expected float "computed"
FLOAT_RTOL = 1e-9  # relative tolerance of such a float


def _significant_digits(token: str) -> int:
    mantissa = re.split("[eE]", token.lstrip("+-"))[0].replace(".", "")
    return len(mantissa.lstrip("0"))


@lru_cache(maxsize=4096)
def _line_pattern(pattern: str) -> tuple[re.Pattern, tuple[float, ...]]:
    """Regex of an expected line (wildcards, and a group per full-precision float) and those floats."""
    parts, floats = [], []
    for k, piece in enumerate(pattern.split(_ELLIPSIS)):
        if k:
            parts.append(".*?")
        pos = 0
        for m in _FLOAT.finditer(piece):
            if _significant_digits(m.group()) < FLOAT_DIGITS:
                continue
            parts.append(_literal(piece[pos : m.start()]) + _ANY_NUMBER)
            floats.append(float(m.group()))
            pos = m.end()
        parts.append(_literal(piece[pos:]))
    return re.compile("".join(parts), re.S), tuple(floats)


def _literal(text: str) -> str:
    """Regex of literal text in which a run of spaces is any run of spaces (column padding)."""
    return " +".join(re.escape(p) for p in re.split(" +", text))


def _close(want: float, got: float) -> bool:
    if want == got:
        return True
    return abs(want - got) <= FLOAT_RTOL * max(abs(want), abs(got))


def line_matches(want: str, got: str) -> bool:
    """One expected line against one actual line (wildcards and float tolerance of the module docstring)."""
    if want == got:
        return True
    rx, floats = _line_pattern(want)
    if not floats and _ELLIPSIS not in want:
        return False
    m = rx.fullmatch(got)
    if m is None:
        return False
    return all(_close(w, float(g)) for w, g in zip(floats, m.groups(), strict=False))


def output_matches(expected: str, actual: str) -> bool:
    """The comparison rules of the module docstring."""
    want, got = _normalise(expected), _normalise(actual)
    memo: dict = {}

    def match(i: int, j: int) -> bool:  # want[i:] against got[j:]
        key = (i, j)
        if key in memo:
            return memo[key]
        if i == len(want):
            res = j == len(got)
        elif want[i].strip() == _ELLIPSIS:
            res = any(match(i + 1, k) for k in range(j, len(got) + 1))
        elif j < len(got) and line_matches(want[i], got[j]):
            res = match(i + 1, j + 1)
        else:
            res = False
        memo[key] = res
        return res

    sys.setrecursionlimit(max(sys.getrecursionlimit(), 4 * (len(want) + len(got)) + 1000))
    return match(0, 0)


def _first_difference(expected: str, actual: str) -> str:
    """Human hint: the first expected line (without wildcards) that fails to line up."""
    want, got = _normalise(expected), _normalise(actual)
    j = 0
    for i, w in enumerate(want):
        if w.strip() == _ELLIPSIS:
            return ""  # after a line wildcard the alignment is ambiguous; show both whole
        g = got[j] if j < len(got) else None
        ok = g is not None and line_matches(w, g)
        if not ok:
            return (
                f"first difference at output line {i + 1}:\n  expected: {w!r}\n  actual:   {g!r}"
                if g is not None
                else f"first difference at output line {i + 1}:\n  expected: {w!r}\n  actual:   <end of output>"
            )
        j += 1
    if j < len(got):
        return f"first difference at output line {j + 1}:\n  expected: <end of output>\n  actual:   {got[j]!r}"
    return ""


def _indent(text: str, prefix: str = "    | ") -> str:
    lines = _normalise(text)
    return "\n".join(prefix + ln for ln in lines) if lines else prefix + "<nothing>"


def _report(
    block: Block,
    head: str,
    *,
    line: int | None,
    source: str,
    exp_status=None,
    got_status=None,
    expected: str | None = None,
    actual: str = "",
    note: str = "",
) -> str:
    at = line if line is not None else block.line
    what = "command" if block.kind == "shell" and line is not None else ("example" if line is not None else "block")
    parts = [f"{block.page}:{at}: {head}  [{what} of the ```{block.lang} block starting at line {block.line}]"]
    parts.append(_indent(source, "    "))
    if exp_status is not None and (exp_status != got_status or exp_status != 0):
        parts.append(f"exit status: expected {exp_status}, got {got_status}")
    if expected is not None:
        parts.append("expected output:\n" + _indent(expected))
        parts.append("actual output:\n" + _indent(actual))
        diff = _first_difference(expected, actual)
        if diff:
            parts.append(diff)
    elif actual.strip():
        parts.append("output:\n" + _indent(actual))
    if note:
        parts.append(note)
    return "\n".join(parts)


# --------------------------------------------------------------------------- running


@dataclass
class PageState:
    workdir: Path  # the page's temporary directory
    cwd: Path  # current directory ("cd" carries over)
    env: dict
    namespace: dict
    # --update: (first output line, number of output lines, new output) per mismatch
    updates: list | None = None


WRAPPED_COMMANDS = {"ntheo": '-m ntheo_pin.cli "$@"', "python": '"$@"', "python3": '"$@"'}


def make_bin_dir(folder: str | os.PathLike, python: str | None = None) -> Path:
    """Write the wrapper scripts ``ntheo``, ``python``, ``python3`` into ``folder``.

    Each is ``exec PYTHON ...`` with PYTHON = ``python`` (default: the running
    interpreter), so ``ntheo`` runs the package that this interpreter imports
    (this checkout: an editable install, or PYTHONPATH from a worktree).
    """
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    exe = python or sys.executable
    for name, args in WRAPPED_COMMANDS.items():
        script = folder / name
        script.write_text(f'#!/bin/sh\nexec "{exe}" {args}\n')
        script.chmod(0o755)
    return folder


def make_env(bin_dir: str | os.PathLike) -> dict:
    """The environment of every command: see "Environment" in the module docstring."""
    env = dict(os.environ)
    env["PATH"] = str(bin_dir) + os.pathsep + env.get("PATH", "/usr/bin:/bin")
    if env.get("PYTHONPATH"):  # absolute, so that it still works from the page's directory
        env["PYTHONPATH"] = os.pathsep.join(str(Path(p).resolve()) for p in env["PYTHONPATH"].split(os.pathsep) if p)
    env.update(COLUMNS="80", LINES="24", TERM="dumb", NO_COLOR="1", LC_ALL="C.UTF-8", PYTHONHASHSEED="0")
    return env


def _run_bash(state: PageState, script: str, args: list[str], timeout: float) -> tuple[int | None, str]:
    """Run bash in state.cwd; return (status or None on timeout, merged output); update cwd."""
    with tempfile.TemporaryDirectory(prefix="doctest-md-") as tmp:
        out_path, cwd_path = Path(tmp, "out"), Path(tmp, "cwd")
        env = dict(state.env, DOCTEST_MD_CWD_FILE=str(cwd_path))
        # The trap records the final directory (also after `exit`); same line as the
        # command so bash's error messages say "line 1".
        wrapped = 'trap \'printf %s "$PWD" > "$DOCTEST_MD_CWD_FILE"\' EXIT; ' + script
        with open(out_path, "wb") as out:  # a file, not a pipe: stray children can't block us
            proc = subprocess.Popen(
                ["bash", *args, "-c", wrapped],
                cwd=state.cwd,
                env=env,
                stdin=subprocess.DEVNULL,
                stdout=out,
                stderr=subprocess.STDOUT,
                start_new_session=True,
            )
            try:
                status: int | None = proc.wait(timeout=timeout)
            except subprocess.TimeoutExpired:
                status = None
            with contextlib.suppress(ProcessLookupError, PermissionError):
                os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()
        output = out_path.read_bytes().decode("utf-8", "replace")
        if cwd_path.exists():
            new = Path(cwd_path.read_text())
            if new.is_dir():
                state.cwd = new
    return status, output


@dataclass
class Command:
    line: int  # page line of the "$ " line
    source: str  # the command, without "$ " and continuation marks kept
    expected: str
    status: int

    @property
    def output_line(self) -> int:
        """Page line of the first expected-output line."""
        return self.line + self.source.count("\n") + 1


def parse_shell_commands(block: Block) -> list[Command] | None:
    """Commands of a "$ " block, or None when the block is a script."""
    if not any(ln.startswith("$ ") or ln == "$" for ln in block.lines):
        return None
    cmds: list[Command] = []
    i, n = 0, len(block.lines)
    while i < n:
        ln = block.lines[i]
        if not (ln.startswith("$ ") or ln == "$"):
            if ln.strip():
                raise PageError(
                    f"{block.page}:{block.content_line(i)}: text before the first '$ ' line in a shell block: {ln!r}"
                )
            i += 1
            continue
        start = i
        src = [ln[2:]]
        while src[-1].endswith("\\") and i + 1 < n:
            i += 1
            src.append(block.lines[i])
        i += 1
        out = []
        while i < n and not (block.lines[i].startswith("$ ") or block.lines[i] == "$"):
            out.append(block.lines[i])
            i += 1
        source = "\n".join(src)
        m = _EXIT_MARK.search(src[-1])
        status = int(m.group(1)) if m else 0
        cmds.append(Command(block.content_line(start), source, "\n".join(out), status))
    return cmds


def run_shell_block(block: Block, state: PageState) -> None:
    timeout = block.options.get("timeout", DEFAULT_TIMEOUT)
    cmds = parse_shell_commands(block)
    if cmds is None:
        script = "\n".join(block.lines)
        want = block.options.get("exit", 0)
        status, output = _run_bash(state, script, ["-e", "-o", "pipefail"], timeout)
        if status != want:
            head = f"script timed out after {timeout:g} s" if status is None else f"script exited with status {status}"
            raise BlockFailure(
                _report(block, head, line=None, source=script, exp_status=want, got_status=status, actual=output)
            )
        return
    if "exit" in block.options:
        raise PageError(
            f"{block.where}: exit=N is for script blocks; write '# exit N' at the end of the '$ ' line instead"
        )
    for k, cmd in enumerate(cmds):
        status, output = _run_bash(state, cmd.source, [], timeout)
        rest = len(cmds) - k - 1
        note = f"({rest} later command(s) of this block and the rest of the page not run)" if rest else ""
        if status is None:
            raise BlockFailure(
                _report(
                    block,
                    f"command timed out after {timeout:g} s",
                    line=cmd.line,
                    source="$ " + cmd.source,
                    actual=output,
                    note=note,
                )
            )
        if state.updates is not None and status == cmd.status and not output_matches(cmd.expected, output):
            state.updates.append((cmd.output_line, cmd.expected, output, cmd.line))
            continue
        if status != cmd.status or not output_matches(cmd.expected, output):
            head = "exit status differs" if status != cmd.status else "output differs"
            raise BlockFailure(
                _report(
                    block,
                    head,
                    line=cmd.line,
                    source="$ " + cmd.source,
                    exp_status=cmd.status,
                    got_status=status,
                    expected=cmd.expected,
                    actual=output,
                    note=note,
                )
            )


@dataclass
class Example:
    line: int
    source: str
    expected: str

    @property
    def output_line(self) -> int:
        """Page line of the first expected-output line."""
        return self.line + self.source.rstrip("\n").count("\n") + 1


def _is_complete(source: str) -> bool:
    try:
        return code.compile_command(source, "<doc>", "single") is not None
    except (SyntaxError, ValueError, OverflowError):
        return True  # let the real compile report it


def parse_examples(block: Block) -> list[Example] | None:
    """Examples of a ">>> " block, or None when the block is plain code."""
    lines = block.lines
    if not any(ln.startswith(">>> ") or ln == ">>>" for ln in lines):
        return None
    exs: list[Example] = []
    i, n = 0, len(lines)
    while i < n:
        ln = lines[i]
        if not (ln.startswith(">>> ") or ln == ">>>"):
            if ln.strip():
                raise PageError(
                    f"{block.page}:{block.content_line(i)}: text before the first '>>> ' line in a Python block: {ln!r}"
                )
            i += 1
            continue
        start = i
        src = [ln[4:]]
        i += 1
        while i < n and (lines[i].startswith("... ") or (lines[i] == "..." and not _is_complete("\n".join(src)))):
            src.append(lines[i][4:])
            i += 1
        out = []
        while i < n and not (lines[i].startswith(">>> ") or lines[i] == ">>>"):
            out.append(lines[i])
            i += 1
        exs.append(Example(block.content_line(start), "\n".join(src) + "\n", "\n".join(out)))
    return exs


class _Timeout(BaseException):
    pass


@contextlib.contextmanager
def _python_context(state: PageState, timeout: float):
    """cwd, merged stdout/stderr capture and a timeout around in-process code."""
    buf = io.StringIO()
    old_cwd = os.getcwd()
    use_alarm = threading.current_thread() is threading.main_thread() and hasattr(signal, "setitimer")
    if use_alarm:

        def on_alarm(signum, frame):
            raise _Timeout()

        old_handler = signal.signal(signal.SIGALRM, on_alarm)
        signal.setitimer(signal.ITIMER_REAL, timeout)
    os.chdir(state.cwd)
    try:
        with contextlib.redirect_stdout(buf), contextlib.redirect_stderr(buf):
            yield buf
    finally:
        if use_alarm:
            signal.setitimer(signal.ITIMER_REAL, 0)
            signal.signal(signal.SIGALRM, old_handler)
        # a block may os.chdir: keep that as the page's directory, like `cd`
        with contextlib.suppress(OSError):
            state.cwd = Path(os.getcwd())
        os.chdir(old_cwd)


def _format_exc(exc: BaseException) -> str:
    tb = exc.__traceback__
    tb = tb.tb_next if tb is not None else None  # drop the runner's own exec() frame
    return "".join(traceback.format_exception(type(exc), exc, tb))


# complex by design: one branch per block kind and output rule of the runner
def run_python_block(block: Block, state: PageState) -> None:  # noqa: C901
    timeout = block.options.get("timeout", DEFAULT_TIMEOUT)
    if "exit" in block.options:
        raise PageError(f"{block.where}: exit=N applies to shell script blocks only")
    ns = state.namespace
    examples = parse_examples(block)
    if examples is None:
        source = "\n".join(block.lines)
        try:
            with _python_context(state, timeout) as buf:
                try:
                    exec(compile("\n" * block.line + source, str(block.page), "exec"), ns)
                except _Timeout:
                    raise
                except BaseException as e:  # SystemExit too
                    err = e
                else:
                    err = None
        except _Timeout:
            raise BlockFailure(
                _report(block, f"timed out after {timeout:g} s", line=None, source=source, actual=buf.getvalue())
            ) from None
        if err is not None:
            out = buf.getvalue() + _format_exc(err)
            raise BlockFailure(_report(block, f"raised {type(err).__name__}", line=None, source=source, actual=out))
        return

    for k, ex in enumerate(examples):
        src_shown = "\n".join(
            (">>> " if j == 0 else "... ") + s for j, s in enumerate(ex.source.rstrip("\n").split("\n"))
        )
        rest = len(examples) - k - 1
        note = f"({rest} later example(s) of this block and the rest of the page not run)" if rest else ""
        err = None
        try:
            with _python_context(state, timeout) as buf:
                try:
                    exec(compile("\n" * (ex.line - 1) + ex.source, str(block.page), "single"), ns)
                except _Timeout:
                    raise
                except BaseException as e:
                    err = e
        except _Timeout:
            raise BlockFailure(
                _report(
                    block,
                    f"timed out after {timeout:g} s",
                    line=ex.line,
                    source=src_shown,
                    actual=buf.getvalue(),
                    note=note,
                )
            ) from None
        output = buf.getvalue()
        want = ex.expected
        want_lines = _normalise(want)
        if want_lines and want_lines[0].startswith("Traceback (most recent call last):"):
            if err is None:
                raise BlockFailure(
                    _report(
                        block,
                        "expected an exception, none raised",
                        line=ex.line,
                        source=src_shown,
                        expected=want,
                        actual=output,
                        note=note,
                    )
                )
            # compare the exception message lines: the non-indented lines after the header
            want_exc = "\n".join(ln for ln in want_lines[1:] if ln and not ln[0].isspace() and ln.strip() != _ELLIPSIS)
            got_exc = "".join(traceback.format_exception_only(type(err), err))
            if not output_matches(want_exc, got_exc):
                raise BlockFailure(
                    _report(
                        block,
                        "exception differs",
                        line=ex.line,
                        source=src_shown,
                        expected=want_exc,
                        actual=got_exc,
                        note=note,
                    )
                )
            continue
        if err is not None:
            output += _format_exc(err)
            if not output_matches(want, output):
                raise BlockFailure(
                    _report(
                        block,
                        f"raised {type(err).__name__}",
                        line=ex.line,
                        source=src_shown,
                        expected=want,
                        actual=output,
                        note=note,
                    )
                )
        elif state.updates is not None and not output_matches(want, output):
            state.updates.append((ex.output_line, want, output, ex.line))
        elif not output_matches(want, output):
            raise BlockFailure(
                _report(
                    block, "output differs", line=ex.line, source=src_shown, expected=want, actual=output, note=note
                )
            )


@dataclass
class PageResult:
    page: Path
    ran: int
    skipped: int
    not_run_kind: int


def run_page(
    path: str | os.PathLike, workdir: str | os.PathLike, bin_dir: str | os.PathLike | None = None, update: bool = False
) -> PageResult:
    """Run every block of the page in the (fresh, empty) directory workdir.

    ``bin_dir`` holds the wrapper commands (:func:`make_bin_dir`); by default
    they are written to ``workdir/.doctest-bin``.  Raises PageError for a
    malformed page, BlockFailure at the first failing block (its message says
    how many blocks were left unrun).  With ``update``, an output that differs
    (exit status as expected) is written into the page instead of failing:
    review the diff, and put ``...`` back for variable parts.
    """
    blocks = parse_page(path)
    workdir = Path(workdir).resolve()
    workdir.mkdir(parents=True, exist_ok=True)
    if bin_dir is None:
        bin_dir = make_bin_dir(Path(tempfile.mkdtemp(prefix="doctest-md-bin-")))
    state = PageState(workdir, workdir, make_env(bin_dir), {"__name__": "__main__"}, [] if update else None)
    ran = skipped = other = 0
    runnable = [b for b in blocks if b.kind]
    for block in blocks:
        if block.kind is None:
            other += 1
            continue
        if block.options.get("skip"):
            skipped += 1
            continue
        try:
            (run_shell_block if block.kind == "shell" else run_python_block)(block, state)
        except BlockFailure as f:
            left = sum(1 for b in runnable if b.line > block.line and not b.options.get("skip"))
            msg = str(f)
            if left:
                msg += f"\n({left} later block(s) of {block.page} not run; page directory: {state.workdir})"
            else:
                msg += f"\n(page directory: {state.workdir})"
            raise BlockFailure(msg) from None
        ran += 1
    if state.updates:
        _write_updates(Path(path), state.updates)
    return PageResult(Path(path), ran, skipped, other)


def _write_updates(page: Path, updates: list) -> None:
    """Replace the expected outputs of ``updates`` by the actual ones in the page file."""
    lines = page.read_text(encoding="utf-8").split("\n")
    for first, expected, actual, prompt in sorted(updates, reverse=True):
        old = expected.split("\n") if expected else []
        while old and not old[-1].strip():  # keep the blank lines before the next command
            old.pop()
        new = [ln.rstrip() for ln in _normalise(actual)]
        indent = re.match(r"^ *", lines[prompt - 1]).group(0)  # the prompt line's indentation
        lines[first - 1 : first - 1 + len(old)] = [indent + ln if ln else ln for ln in new]
    page.write_text("\n".join(lines), encoding="utf-8")


def main(argv: list[str] | None = None) -> int:
    pages = sys.argv[1:] if argv is None else list(argv)
    update = "--update" in pages
    pages = [p for p in pages if p != "--update"]
    if not pages:
        print(__doc__)
        return 2
    failed = 0
    for p in pages:
        with tempfile.TemporaryDirectory(prefix="doctest-md-page-") as tmp:
            try:
                r = run_page(p, tmp, update=update)
                print(f"ok    {p}: {r.ran} block(s) run, {r.skipped} skipped")
            except (BlockFailure, PageError) as e:
                failed += 1
                print(f"FAIL  {p}\n{e}\n")
    print(f"{len(pages) - failed} passed, {failed} failed")
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
