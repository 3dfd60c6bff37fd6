"""Tests of the Markdown doc-test runner itself (tests/doctest_md.py): matching, parsing, running, failures."""

import contextlib
import os
import sys
import threading
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent))
import doctest_md as dm  # noqa: E402


# ----------------------------------------------------------------- matching
@pytest.mark.parametrize(
    ("want", "got", "ok"),
    [
        ("a\nb", "a\nb\n", True),
        ("a  \nb", "a\nb   \n\n", True),  # trailing whitespace / blank lines
        ("a\nb", "a\nc", False),
        ("took ... s", "took 1.23 s", True),
        ("took ... s", "took 1.23 ms", False),
        ("x ... y ... z", "x 1 y 2 z", True),
        ("...", "", True),
        ("...", "anything\nat all", True),
        ("a\n...\nz", "a\nz", True),  # zero lines
        ("a\n...\nz", "a\n1\n2\nz", True),
        ("a\n...\nz", "a\n1\n2\ny", False),
        ("a\n...", "b\n1", False),
        ("", "", True),
        ("", "something", False),
        ("a.b", "axb", False),  # no regex semantics
        ("[x]", "[x]", True),
        ("a...", "a\nb", False),  # in-line ... does not cross lines
        # full-precision floats: relative 1e-9; shorter numbers exactly
        ("1,58.969514842786786,ok", "1,58.96951484278677,ok", True),
        ("1,58.969514842786786,ok", "1,58.96951494278677,ok", False),  # 1.7e-9 relative
        ("1,58.969514842786786,ok", "1,58.969514842786786,no", False),  # the text still counts
        ("r 5.084229945850415e-13", "r 5.084229945850416e-13", True),  # small: still relative
        ("r 5.084229945850415e-13", "r 3.410605131648481e-13", False),
        ("r 5.084229945850415e-13", "r 0.0", False),
        ("r 5.084229945850415e-03", "r 5.084229945850415e-04", False),
        ("x 0.5", "x 0.50000000001", False),  # short: exact
        ("x 7000.0", "x 7000.000000001", False),
        ("err 8.88e-13", "err 8.88e-13", True),  # short: the digits shown
        ("err 8.88e-13", "err 8.89e-13", False),  # third significant digit
        ("err 9.04e-14", "err 6.08e-14", False),
        ("err 2.5e-3", "err 2.6e-3", False),
        ("e   9.040000000001e-14   2e-13 |", "e  9.040000000001e-14 2e-13 |", True),  # padding follows the width
        ("e   9.040000000001e-14   2e-13 |", "e 9.040000000001e-14 2e-13|", False),
        ("e   9.04e-14   2e-13 |", "e  9.04e-14 2e-13 |", False),  # no computed float: exact text
        ("took ... s, t=1.2345678901234", "took 3 s, t=1.2345678901235", True),
        ("t=1.2345678901234", "t=abc", False),
        ("n 123456789012345", "n 123456789012346", False),  # integers: exact
    ],
)
def test_output_matches(want, got, ok):
    assert dm.output_matches(want, got) is ok


# ----------------------------------------------------------------- parsing
def write(tmp_path, text, name="p.md"):
    p = tmp_path / name
    p.write_text(text)
    return p


def test_parse_blocks_directives_and_comments(tmp_path):
    p = write(
        tmp_path,
        """# t
```console
$ echo hi
hi
```

<!-- doctest: skip timeout=5 -->

```sh
serve
```
<!--
```bash
exit 1
```
-->
~~~~python extra words
x = 1
~~~~
  ```text
  not run
  ```
""",
    )
    b = dm.parse_page(p)
    assert [(x.line, x.lang, x.kind) for x in b] == [
        (2, "console", "shell"),
        (9, "sh", "shell"),
        (17, "python", "python"),
        (20, "text", None),
    ]
    assert b[1].options == {"skip": True, "timeout": 5.0}
    assert b[3].lines == ["not run"]


@pytest.mark.parametrize(
    ("text", "msg"),
    [
        ("```bash\necho\n", "never closed"),
        ("<!-- doctest: skp -->\n```bash\n```\n", "unknown doctest directive option 'skp'"),
        ("<!-- doctest: skip -->\ntext\n```bash\n```\n", "not followed by a code fence"),
        ("<!-- doctest: skip -->\n", "end of the page"),
    ],
)
def test_parse_errors(tmp_path, text, msg):
    with pytest.raises(dm.PageError, match=msg):
        dm.parse_page(write(tmp_path, text))


def test_shell_commands_parsing(tmp_path):
    b = dm.parse_page(write(tmp_path, "```console\n$ a \\\n  b\nout\n\n$ c  # exit 3\n```\n"))[0]
    cmds = dm.parse_shell_commands(b)
    assert [(c.line, c.source, c.expected, c.status) for c in cmds] == [
        (2, "a \\\n  b", "out\n", 0),
        (6, "c  # exit 3", "", 3),
    ]


def test_pycon_wildcard_vs_continuation(tmp_path):
    page = "```pycon\n>>> for i in 1, 2:\n...     print(i)\n...\n1\n2\n>>> print(3)\n...\n```\n"
    b = dm.parse_page(write(tmp_path, page))[0]
    ex = dm.parse_examples(b)
    assert [(e.line, e.source, e.expected) for e in ex] == [
        (2, "for i in 1, 2:\n    print(i)\n\n", "1\n2"),
        (7, "print(3)\n", "..."),
    ]


def test_text_before_first_prompt_is_an_error(tmp_path):
    b = dm.parse_page(write(tmp_path, "```console\nls\n$ ls\n```\n"))[0]
    with pytest.raises(dm.PageError, match="before the first"):
        dm.parse_shell_commands(b)


# ----------------------------------------------------------------- running
def run(tmp_path, text):
    return dm.run_page(write(tmp_path, text), tmp_path / "work")


def test_cd_carries_over_but_variables_do_not(tmp_path):
    run(
        tmp_path,
        """
```console
$ mkdir -p a/b && cd a
$ export X=1; echo "${X:-unset}"
1
```
```console
$ pwd
.../work/a
$ echo "${X:-unset}"
unset
```
```python
import os
assert os.getcwd().endswith("/work/a"), os.getcwd()
os.chdir("b")
```
```console
$ basename "$PWD"
b
```
""",
    )


def test_stdout_and_stderr_merged_in_order(tmp_path):
    run(tmp_path, "```console\n$ echo 1; echo 2 >&2; echo 3\n1\n2\n3\n```\n")


def test_background_child_does_not_block(tmp_path):
    """The runner returns while a background child that shares its output still runs.

    The child (``cat GATE``) blocks until the test opens the FIFO GATE for writing, which
    it does only after the runner returned or a hang guard of 120 s ran out: a runner
    that waits for the child returns only after the release, and the test fails.
    """
    gate = tmp_path / "gate"
    os.mkfifo(gate)
    released = threading.Event()
    outcome: dict = {}

    def page():
        try:
            run(tmp_path, f"```console\n$ cat {gate} & echo started\nstarted\n```\n")
        except BaseException as exc:  # noqa: BLE001 - reported below
            outcome["error"] = exc
        outcome["returned_before_release"] = not released.is_set()

    runner = threading.Thread(target=page, daemon=True)
    runner.start()
    runner.join(timeout=120)  # a hang guard, not a measurement
    released.set()
    with contextlib.suppress(OSError):  # ENXIO: the child is gone already (killed by the runner)
        os.close(os.open(gate, os.O_WRONLY | os.O_NONBLOCK))
    runner.join(timeout=120)
    assert not runner.is_alive(), "the runner did not return even after the child was released"
    assert "error" not in outcome, outcome.get("error")
    assert outcome["returned_before_release"], "the runner waited for the background child"


def test_wrappers_first_on_path_run_this_interpreter_and_package(tmp_path):
    import ntheo_pin

    pkg = Path(ntheo_pin.__file__).resolve().parent
    run(
        tmp_path,
        f"""
```console
$ command -v ntheo
.../ntheo
$ python -c "import sys; print(sys.executable)"
{sys.executable}
$ python -c "import ntheo_pin, pathlib; print(pathlib.Path(ntheo_pin.__file__).resolve().parent)"
{pkg}
$ ntheo --version
ntheo ...
```
""",
    )


def test_python_namespace_and_doctest_exceptions(tmp_path):
    run(
        tmp_path,
        """
```python
x = 41
```
```pycon
>>> x + 1
42
>>> int("no")
Traceback (most recent call last):
  ...
ValueError: invalid literal for int() with base 10: ...
>>> import sys; print("warn", file=sys.stderr)
warn
```
""",
    )


def test_system_exit_in_block_is_a_failure_not_an_exit(tmp_path):
    with pytest.raises(dm.BlockFailure, match="raised SystemExit"):
        run(tmp_path, "```python\nraise SystemExit(3)\n```\n")


def test_python_timeout(tmp_path):
    with pytest.raises(dm.BlockFailure, match="timed out after 0.5 s"):
        run(tmp_path, "<!-- doctest: timeout=0.5 -->\n```python\nimport time\ntime.sleep(5)\n```\n")


def test_exit_option_only_for_scripts(tmp_path):
    with pytest.raises(dm.PageError, match="# exit N"):
        run(tmp_path, "<!-- doctest: exit=1 -->\n```console\n$ false\n```\n")


# ----------------------------------------------------------------- deliberately failing pages
SAMPLES = {
    "output.md": """# wrong output

```console
$ python -c "print(6 * 7)"
42
$ printf 'a\\nb\\nc\\n'
a
x
...
$ echo never reached
never reached
```

```python
print("never reached either")
```
""",
    "status.md": "# exit status\n\n```console\n$ ntheo aim missing.csv\n```\n",
    "python.md": """# Python

```python
x = [1, 2]
```

```pycon
>>> print(x)
[1, 3]
```
""",
    "raises.md": '# raises\n\n```python\nimport json\njson.loads("{not json")\n```\n',
    "script.md": "# script\n\n```bash\necho step one\nfalse\necho not reached\n```\n",
    "timeout.md": "# timeout\n\n<!-- doctest: timeout=1 -->\n```console\n$ sleep 30\n```\n",
    "malformed.md": "# bad directive\n\n<!-- doctest: skp -->\n```console\n$ true\n```\n",
}


@pytest.mark.parametrize(
    ("page", "pieces"),
    [
        (
            "output.md",
            [
                "output.md:6: output differs",
                "$ printf",
                "first difference at output line 2",
                "expected: 'x'",
                "actual:   'b'",
                "1 later command(s)",
                "1 later block(s)",
            ],
        ),
        (
            "status.md",
            [
                "status.md:4: exit status differs",
                "$ ntheo aim missing.csv",
                "exit status: expected 0, got 2",
                "missing.csv",
            ],
        ),
        ("python.md", ["python.md:8: output differs", ">>> print(x)", "| [1, 3]", "| [1, 2]"]),
        ("raises.md", ["raises.md:3: raised JSONDecodeError", 'raises.md", line 5', 'json.loads("{not json")']),
        ("script.md", ["script.md:3: script exited with status 1", "| step one"]),
        ("timeout.md", ["timeout.md:5: command timed out after 1 s", "$ sleep 30"]),
        ("malformed.md", ["malformed.md:3: unknown doctest directive option 'skp'"]),
    ],
)
def test_failing_samples_report_clearly(page, pieces, tmp_path):
    path = write(tmp_path, SAMPLES[page], page)
    with pytest.raises((dm.BlockFailure, dm.PageError)) as info:
        dm.run_page(path, tmp_path / "work")
    msg = str(info.value)
    for piece in pieces:
        assert piece in msg, msg
    assert "never reached" not in msg.split("expected output:")[0]


def test_update_writes_the_actual_outputs_and_keeps_wildcards(tmp_path):
    page = write(
        tmp_path,
        "# t\n\n```console\n$ echo a; \\\n  echo b\nold\n\n$ echo c\n...\n```\n\n"
        "```pycon\n>>> 1 + 1\n3\n>>> x = 1\n```\n",
    )
    dm.run_page(page, tmp_path / "work", update=True)
    assert page.read_text() == (
        "# t\n\n```console\n$ echo a; \\\n  echo b\na\nb\n\n$ echo c\n...\n```\n\n"
        "```pycon\n>>> 1 + 1\n2\n>>> x = 1\n```\n"
    )
    dm.run_page(page, tmp_path / "work2")  # now passes as written
