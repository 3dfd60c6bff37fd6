"""Readers (CSV, NPY) on hostile input, streaming in bounded memory, the CSV writer's float text.

Ported from the hostile-input issue (the items of the readers): every case must end in our
InputFileError naming file, line and column, never another exception.
"""

from __future__ import annotations

import io
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from helpers import named_line, old, run_cli, run_counting_reads, untouched

from ntheo_pin.errors import InputFileError
from ntheo_pin.files import _readers
from ntheo_pin.files.tables import format_floats, iter_table, read_table


# ----------------------------------------------------------------------------- CSV, hostile
@pytest.mark.parametrize(
    "body",
    [b"x,y,z\r1000,2000,500\r-3000,1500,800\r", b"x,y,z\n1000,2000\r,500\n"],
    ids=["cr_only_line_ends", "stray_cr_in_row"],
)
def test_carriage_returns_are_our_error_with_the_line(tmp_path, capsys, body):
    src = tmp_path / "cr.csv"
    src.write_bytes(body)
    dest = old(tmp_path / "out.csv")
    rc, _, err = run_cli(["aim", src, "-o", dest], capsys)
    assert rc == 2, err
    assert named_line(err, src.name) in (1, 2), err
    assert "carriage return" in err, err
    untouched(dest)


def test_field_over_131072_characters_names_line_and_column(tmp_path, capsys):
    src = tmp_path / "long.csv"
    src.write_text("x,y,z\n1000,2000," + "5" * 140000 + "\n")
    dest = old(tmp_path / "out.csv")
    rc, _, err = run_cli(["aim", src, "-o", dest], capsys)
    assert rc == 2, err
    assert named_line(err, src.name) == 2, err[:500]
    assert "'z'" in err, err[:500]
    assert len(err) < 2000, err[:500]
    untouched(dest)


def test_huge_field_in_an_ignored_column_names_that_column(tmp_path, capsys):
    src = tmp_path / "note.csv"
    src.write_text("x,y,z,note\n1000,2000,500," + "a" * 140000 + "\n")
    rc, _, err = run_cli(["aim", src, "-o", tmp_path / "o.csv"], capsys)
    assert rc == 2, err
    assert named_line(err, src.name) == 2, err[:500]
    assert "'note'" in err, err[:500]
    assert len(err) < 2000, err[:500]


@pytest.mark.parametrize("digit", ["\u0661", "\uff11", "\u0967"], ids=["arabic_indic", "fullwidth", "devanagari"])
def test_non_ascii_digits_are_not_numbers(tmp_path, capsys, digit):
    src = tmp_path / "t.csv"
    src.write_text(f"x,y,z\n{digit}000,2000,500\n", encoding="utf-8")
    dest = old(tmp_path / "out.csv")
    rc, _, err = run_cli(["aim", src, "-o", dest], capsys)
    assert rc == 2, err
    assert named_line(err, src.name) == 2, err
    assert "'x'" in err, err
    assert "not a number" in err, err
    untouched(dest)


def test_trailing_comma_names_the_column(tmp_path):
    src = tmp_path / "t.csv"
    src.write_text("x,y,z\n1000,2000,500,\n")
    with pytest.raises(InputFileError) as ei:
        read_table(src, ["x", "y", "z"])
    assert ei.value.line == 2
    assert ei.value.column == "z"
    assert "trailing comma" in str(ei.value)


def test_dev_zero_csv_is_refused_in_bounded_memory_after_one_bounded_line(tmp_path):
    """The first line of an endless file is cut at the line limit (4 MiB), not read on."""
    (tmp_path / "zero.csv").symlink_to("/dev/zero")
    rc, err, read = run_counting_reads(
        ["aim", tmp_path / "zero.csv", "-o", tmp_path / "o.csv"], tmp_path / "read-count", as_limit=3 << 30
    )
    assert rc == 2, err[-1500:]
    assert "zero.csv" in err
    assert "Traceback" not in err
    assert "MemoryError" not in err
    assert read < 64 << 20, f"read {read} bytes of an endless input"
    assert not (tmp_path / "o.csv").exists()


# ----------------------------------------------------------------------------- NPY, hostile
def test_empty_npy_is_our_error(tmp_path, capsys):
    src = tmp_path / "empty.npy"
    src.write_bytes(b"")
    dest = old(tmp_path / "out.csv")
    rc, _, err = run_cli(["aim", src, "-o", dest], capsys)
    assert rc == 2, err
    assert src.name in err, err
    assert "empty" in err, err
    untouched(dest)


def test_npy_header_with_unbalanced_parenthesis_is_our_error(tmp_path, capsys):
    b = io.BytesIO()
    np.save(b, np.zeros((2, 3)))
    src = tmp_path / "tok.npy"
    src.write_bytes(b.getvalue().replace(b"(2, 3)", b"(2, 3"))
    rc, _, err = run_cli(["aim", src, "-o", tmp_path / "o.csv"], capsys)
    assert rc == 2, err
    assert src.name in err, err
    assert "header" in err, err


def test_npy_header_with_an_overflowing_shape_is_our_error(tmp_path, capsys):
    src = tmp_path / "over.npy"
    with open(src, "wb") as fh:
        np.lib.format.write_array_header_1_0(fh, {"descr": "<f8", "fortran_order": False, "shape": (2, 10**9, 10**9)})
        fh.write(b"\0" * 48)
    rc, _, err = run_cli(["aim", src, "-o", tmp_path / "o.csv"], capsys)
    assert rc == 2, err
    assert src.name in err, err


def _huge_npy(path: Path, n: int = 10**9) -> Path:
    with open(path, "wb") as fh:
        np.lib.format.write_array_header_1_0(fh, {"descr": "<f8", "fortran_order": False, "shape": (n, 3)})
        fh.truncate(fh.tell() + n * 24)  # sparse: 24 GB that take no disk
    return path


def test_npy_of_1e9_rows_is_refused_by_read_table_and_streamed_by_iter_table(tmp_path):
    src = _huge_npy(tmp_path / "huge.npy")
    with pytest.raises(InputFileError, match="1000000000 rows"):
        read_table(src, ["x", "y", "z"])
    # the streaming reader: two chunks in bounded memory and address space (no 24 GB map)
    code = (
        "import sys, resource; resource.setrlimit(resource.RLIMIT_AS, (3 << 30, 3 << 30)); "
        "from ntheo_pin.files.tables import iter_table; it = iter_table(sys.argv[1], ['x', 'y', 'z']); "
        "a = next(it); b = next(it); print(a[0], b[0], len(b[1]['x']))"
    )
    p = subprocess.run([sys.executable, "-c", code, str(src)], capture_output=True, text=True, timeout=120)
    assert p.returncode == 0, p.stderr[-1500:]
    assert p.stdout.split() == ["0", "262144", "262144"]


def test_fortran_order_and_structured_npy_stream_the_same_values(tmp_path):
    a = np.random.default_rng(0).normal(size=(1000, 3))
    np.save(tmp_path / "c.npy", a)
    np.save(tmp_path / "f.npy", np.asfortranarray(a))
    s = np.zeros(1000, dtype=[("z", "<f8"), ("x", "<f4"), ("y", "<f8")])
    s["x"], s["y"], s["z"] = a[:, 0], a[:, 1], a[:, 2]
    np.save(tmp_path / "s.npy", s)
    for name in ("c", "f", "s"):
        chunks = list(iter_table(tmp_path / f"{name}.npy", ["x", "y", "z"], chunk_rows=300))
        assert [c[0] for c in chunks] == [0, 300, 600, 900]
        got = np.stack([np.concatenate([c[1][k] for c in chunks]) for k in "xyz"], axis=1)
        ref = a.astype(np.float32).astype(float) if name == "s" else a
        np.testing.assert_array_equal(got[:, 0], ref[:, 0] if name == "s" else a[:, 0])
        np.testing.assert_array_equal(got[:, 1:], a[:, 1:])


# ----------------------------------------------------------------------------- CSV streaming
def test_csv_over_many_blocks_equals_numpy_and_names_a_late_bad_line(tmp_path, monkeypatch):
    monkeypatch.setattr(_readers, "BLOCK", 4096)
    rng = np.random.default_rng(1)
    a = rng.normal(size=(5000, 3)) * 10.0 ** rng.integers(-5, 8, size=(5000, 3))
    lines = ["z,x,y,note"] + [f"{r[2]!r},{r[0]!r},{r[1]!r},n{i}" for i, r in enumerate(a.tolist())]
    lines.insert(1000, "")  # blank lines are skipped
    lines.insert(3000, " , , , ")  # so are rows of blanks
    src = tmp_path / "big.csv"
    src.write_text("\r\n".join(lines) + "\r\n")
    chunks = list(iter_table(src, ["x", "y", "z"]))
    assert len(chunks) > 10
    got = np.stack([np.concatenate([c[1][k] for c in chunks]) for k in "xyz"], axis=1)
    np.testing.assert_array_equal(got, a)  # bit-exact parse
    lines[4500] = lines[4500].replace(",n", ",\u0661")  # harmless: ignored column
    lines[4600] = "1,2,abc,n"
    src.write_text("\n".join(lines) + "\n")
    with pytest.raises(InputFileError) as ei:
        list(iter_table(src, ["x", "y", "z"]))
    assert ei.value.line == 4601
    assert ei.value.column == "y"


def test_quoted_fields_spanning_lines_keep_line_numbers(tmp_path):
    src = tmp_path / "q.csv"
    src.write_text('x,y,z,note\n1,2,3,"two\nlines"\n4,5,6,plain\n7,oops,9,x\n')
    with pytest.raises(InputFileError) as ei:
        read_table(src, ["x", "y", "z"])
    assert ei.value.line == 5
    assert ei.value.column == "y"
    src.write_text('x,y,z,note\n1,2,3,"two\nlines"\n"4",5,6,plain\n')
    t = read_table(src, ["x", "y", "z"])
    assert t["x"].tolist() == [1.0, 4.0]
    assert t["z"].tolist() == [3.0, 6.0]


def test_csv_from_a_pipe_streams(tmp_path):
    code = "import sys; from ntheo_pin.cli import main; sys.exit(main(sys.argv[1:]))"
    text = "x,y,z\n" + "".join(f"{1000 + i},2000,500\n" for i in range(3000))
    p = subprocess.run(
        [sys.executable, "-c", code, "aim", "-"], input=text, capture_output=True, text=True, timeout=120
    )
    assert p.returncode == 0, p.stderr[-1500:]
    assert len(p.stdout.splitlines()) == 3001


# ----------------------------------------------------------------------------- CSV float text
def test_csv_float_text_is_repr_and_round_trips():
    rng = np.random.default_rng(7)
    bits = rng.integers(0, 2**63, 200000, dtype=np.int64).view(np.float64)
    bits.view(np.int64)[::2] ^= np.int64(-(2**63))  # flip the sign bit of every other one
    mags = 10.0 ** rng.uniform(-320, 308, 200000) * rng.choice([-1, 1], 200000)
    special = np.array(
        [
            0.0,
            -0.0,
            1.0,
            -1.0,
            100.0,
            1e16,
            1e15,
            9999999999.0,
            1e10,
            np.nan,
            np.inf,
            -np.inf,
            5e-324,
            2.2250738585072014e-308,
            1.7976931348623157e308,
            1e-4,
            1e-5,
            1e-6,
            1e-7,
            9.999999999999999e-05,
            1e22,
            123456789012345678.0,
            0.1,
            2.5e-7,
        ]
    )
    ints = rng.integers(-(10**12), 10**12, 50000).astype(float)
    for a in (bits, mags, special, ints):
        text = format_floats(a).to_pylist()
        assert text == [repr(x) for x in a.tolist()]
        back = np.array([float(t) for t in text])
        assert np.array_equal(back.view(np.int64)[~np.isnan(a)], a.view(np.int64)[~np.isnan(a)])


def test_peak_memory_of_a_streamed_csv_does_not_grow_with_rows(tmp_path):
    """ntheo aim on 400k CSV rows needs about as much memory as on 4k (one block at a time)."""
    rng = np.random.default_rng(2)

    def peak(n):
        src = tmp_path / f"t{n}.csv"
        T = rng.uniform(-1e4, 1e4, size=(n, 3))
        with open(src, "w") as fh:
            fh.write("x,y,z\n")
            np.savetxt(fh, T, fmt="%.6f", delimiter=",")
        code = "import sys; from ntheo_pin.cli import main; sys.exit(main(sys.argv[1:]))"
        p = subprocess.Popen(
            [sys.executable, "-c", code, "aim", str(src), "-o", str(tmp_path / f"o{n}.npy"), "--threads", "1"],
            stderr=subprocess.PIPE,
        )
        err = p.stderr.read()
        _, status, ru = os.wait4(p.pid, 0)
        assert os.waitstatus_to_exitcode(status) in (0, 3), err[-1500:]
        return ru.ru_maxrss / 1024.0

    small, big = peak(4000), peak(400_000)
    assert big - small < 150, (small, big)
