"""File input/output: atomic writes, symlinks and devices, strict CSV/NPY parsing, JSON keys."""

from __future__ import annotations

import json
import os

import numpy as np
import pytest

from ntheo_pin import InputFileError, InstrumentError, Theodolite
from ntheo_pin.cli import main
from ntheo_pin.files.atomic import atomic_write_text
from ntheo_pin.files.tables import TableWriter, read_table


def test_write_through_a_symlink_keeps_the_link(tmp_path):
    real = tmp_path / "real.csv"
    real.write_text("old\n")
    link = tmp_path / "link.csv"
    link.symlink_to(real)
    atomic_write_text(link, "new\n")
    assert link.is_symlink()
    assert real.read_text() == "new\n"


def test_special_files_are_written_not_replaced(tmp_path):
    # a FIFO stands in for /dev/null, /dev/stdout...: it must be written through, not replaced
    import stat
    import threading

    fifo = tmp_path / "pipe"
    os.mkfifo(fifo)
    got = []
    reader = threading.Thread(target=lambda: got.append(fifo.read_text()), daemon=True)
    reader.start()
    atomic_write_text(fifo, "x\n")
    reader.join(10)
    assert got == ["x\n"]
    assert stat.S_ISFIFO(os.stat(fifo).st_mode)


def test_rewrite_keeps_permissions(tmp_path):
    p = tmp_path / "a.csv"
    p.write_text("a\n")
    os.chmod(p, 0o640)
    atomic_write_text(p, "b\n")
    assert (os.stat(p).st_mode & 0o777) == 0o640


@pytest.mark.parametrize("where", ["missing-folder", "directory"])
def test_bad_output_path_fails_before_any_work(tmp_path, capsys, where):
    src = tmp_path / "t.csv"
    src.write_text("x,y,z\n1000,2000,3000\n")
    out = tmp_path / "nope" / "o.csv" if where == "missing-folder" else tmp_path
    with pytest.raises(InputFileError, match="cannot write the output"):
        TableWriter(out, ["a"])
    assert main(["aim", str(src), "-o", str(out)]) == 2
    assert "cannot write the output" in capsys.readouterr().err


def _csv(tmp_path, text, name="t.csv", mode="w"):
    p = tmp_path / name
    if mode == "wb":
        p.write_bytes(text)
    else:
        p.write_text(text)
    return p


def test_bom_crlf_whitespace_and_column_order_are_accepted(tmp_path):
    p = _csv(tmp_path, "\ufeffz , x,y,extra\r\n 3 ,1e3,2,foo\r\n", mode="w")
    t = read_table(p, ["x", "y", "z"])
    assert t["x"][0] == 1000.0
    assert t["y"][0] == 2.0
    assert t["z"][0] == 3.0


@pytest.mark.parametrize(
    ("text", "line", "words"),
    [
        ("x,y,z,x\n1,2,3,4\n", 1, "duplicate column"),
        ("x,y,z\n1_000,2,3\n", 2, "not a number"),
        ("x,y,z\n1,2,3,4\n", 2, "fields"),
        ("x,y,z\n1,2\n", 2, "column 'z'"),
        ("x,y,z\n0x10,2,3\n", 2, "not a number"),
    ],
)
def test_strict_csv(tmp_path, text, line, words):
    p = _csv(tmp_path, text)
    with pytest.raises(InputFileError) as ei:
        read_table(p, ["x", "y", "z"])
    assert ei.value.line == line
    assert words in str(ei.value)


def test_non_utf8_csv_names_the_line(tmp_path):
    p = _csv(tmp_path, b"x,y,z\n1,2,3\n4,\xff,6\n", mode="wb")
    with pytest.raises(InputFileError) as ei:
        read_table(p, ["x", "y", "z"])
    assert ei.value.line == 3
    assert "UTF-8" in str(ei.value)


def test_npy_plain_and_structured(tmp_path):
    a = np.arange(6.0).reshape(2, 3)
    np.save(tmp_path / "a.npy", a)
    t = read_table(tmp_path / "a.npy", ["x", "y", "z"])
    np.testing.assert_array_equal(t["z"], a[:, 2])
    s = np.zeros(2, dtype=[("z", "<f8"), ("x", "<f4"), ("y", "<i8"), ("name", "<U3")])
    s["x"] = [1, 2]
    np.save(tmp_path / "s.npy", s)
    t = read_table(tmp_path / "s.npy", ["x", "y", "z"])
    np.testing.assert_array_equal(t["x"], [1.0, 2.0])


@pytest.mark.parametrize(
    ("make", "words"),
    [
        (lambda: np.zeros((2, 4)), "shape (N, 3)"),
        (lambda: np.zeros((2, 3), dtype=complex), "real numbers"),
        (lambda: np.zeros(2, dtype=[("x", "<U3"), ("y", "<f8"), ("z", "<f8")]), "not a real number"),
        (lambda: np.zeros((2, 2), dtype=[("x", "<f8"), ("y", "<f8"), ("z", "<f8")]), "1-D"),
        (lambda: np.array([[1.0, np.nan, 3.0]]), "not finite"),
        (lambda: np.zeros((0, 3)), "no rows"),
    ],
)
def test_bad_npy_is_refused_naming_the_file(tmp_path, make, words):
    p = tmp_path / "b.npy"
    np.save(p, make())
    with pytest.raises(InputFileError) as ei:
        read_table(p, ["x", "y", "z"])
    assert words in str(ei.value)
    assert str(p) in str(ei.value)


def test_text_file_named_npy_is_refused(tmp_path):
    p = tmp_path / "fake.npy"
    p.write_text("x,y,z\n1,2,3\n")
    with pytest.raises(InputFileError, match="cannot read .npy"):
        read_table(p, ["x", "y", "z"])


def test_duplicate_json_keys_are_refused(tmp_path):
    d = Theodolite.paper().to_dict()
    text = json.dumps(d, indent=1).replace('"unit": "mm"', '"unit": "mm",\n "unit": "m"')
    p = tmp_path / "dup.json"
    p.write_text(text)
    with pytest.raises(InstrumentError) as ei:
        Theodolite.from_json(p)
    assert "duplicate key 'unit'" in str(ei.value)
    assert text.splitlines()[ei.value.line - 1].strip().startswith('"unit": "m"')


def test_json_with_bom_is_accepted(tmp_path):
    p = tmp_path / "bom.json"
    p.write_bytes(b"\xef\xbb\xbf" + json.dumps(Theodolite.paper().to_dict()).encode())
    assert Theodolite.from_json(p).name == "paper-table1"


def test_huge_coordinates_and_directions(tmp_path):
    d = Theodolite.paper().to_dict()
    d["laser_axis"]["point"] = [1e308, 0, 0]
    p = tmp_path / "big.json"
    p.write_text(json.dumps(d))
    with pytest.raises(InstrumentError, match="out of range"):
        Theodolite.from_json(p)
    d = Theodolite.paper().to_dict()
    d["laser_axis"]["direction"] = [1e308, 1e308, 0]
    p.write_text(json.dumps(d))
    with pytest.raises(InstrumentError, match="laser_axis.direction.*out of range"):
        Theodolite.from_json(p)
    d["laser_axis"]["direction"] = [1e-200, 1e-200, 0]  # tiny but not zero: normalised safely
    p.write_text(json.dumps(d))
    theo = Theodolite.from_json(p)
    np.testing.assert_allclose(theo.laser.direction, [2**-0.5, 2**-0.5, 0], atol=1e-16)


def test_instrument_arrays_are_read_only(paper):
    with pytest.raises(ValueError, match="read-only"):
        paper.vertical.direction[0] = 99.0


def test_forward_refuses_nan(paper):
    from ntheo_pin import SolverError

    with pytest.raises(SolverError, match="NaN"):
        paper.forward([np.nan, 0.0])


def test_face_all_rows_carry_the_target_index(tmp_path, capsys):
    src = _csv(tmp_path, "x,y,z\n1000,2000,3000\n1000,2000,3000\n")
    rc = main(["aim", str(src)])
    out = capsys.readouterr().out.splitlines()
    assert rc == 0
    assert out[0].startswith("target,")
    assert [r.split(",")[0] for r in out[1:]] == ["0", "1"]


def test_urdf_options_conflict(tmp_path, capsys):
    src = _csv(tmp_path, "x,y,z\n1,2,3\n")
    assert main(["aim", str(src), "--joints", "a", "b"]) == 2
    assert "--urdf" in capsys.readouterr().err
    assert (
        main(
            [
                "aim",
                str(src),
                "--urdf",
                "urdf/paper-table1.urdf",
                "--joints",
                "vertical",
                "horizontal",
                "--frame",
                "laser",
                "--instrument",
                "x.json",
            ]
        )
        == 2
    )
    assert "exclude" in capsys.readouterr().err


def test_npy_output_streams_many_chunks(tmp_path):
    p = tmp_path / "o.npy"
    with TableWriter(p, ["i", "x", "status"]) as w:
        for k in range(5):
            w.write(
                {
                    "i": np.arange(k * 10, k * 10 + 10),
                    "x": np.full(10, k + 0.5),
                    "status": np.array(["ok"] * 9 + ["ill_conditioned"]),
                }
            )
    a = np.load(p)
    assert a.shape == (50,)
    assert list(a["i"]) == list(range(50))
    assert a["status"][9] == "ill_conditioned"
    assert a["x"][-1] == 4.5


def test_csv_output_streams_many_chunks_and_nothing_on_error(tmp_path):
    p = tmp_path / "o.csv"
    with TableWriter(p, ["a", "b"]) as w:
        for k in range(3):
            w.write({"a": np.array([k, k]), "b": np.array([0.1, 1 / 3])})
    lines = p.read_text().splitlines()
    assert lines[0] == "a,b"
    assert len(lines) == 7
    assert lines[1] == "0,0.1"
    assert float(lines[2].split(",")[1]) == 1 / 3
    q = tmp_path / "q.csv"

    def fail_while_writing():
        with TableWriter(q, ["a"]) as w:
            w.write({"a": np.array([1])})
            raise RuntimeError("boom")

    with pytest.raises(RuntimeError, match="boom"):
        fail_while_writing()
    assert not q.exists()
    assert [f for f in os.listdir(tmp_path) if f.startswith(".tmp")] == []


def test_dev_stdout_is_the_same_stdout(tmp_path, capsys):
    src = _csv(tmp_path, "x,y,z\n1000,2000,3000\n")
    assert main(["aim", str(src), "-o", "/dev/stdout"]) == 0
    assert capsys.readouterr().out.startswith("target,x,y,z")


def test_out_of_range_target_names_file_row_and_column(tmp_path, capsys):
    src = _csv(tmp_path, "x,y,z\n1,2,3\n4,5,6\n1e13,0,1\n")
    o = tmp_path / "o.csv"
    assert main(["aim", str(src), "-o", str(o)]) == 2
    err = capsys.readouterr().err
    assert str(src) in err
    assert "column 'x'" in err
    assert "data row 3" in err
    assert not o.exists()
    # a big .npy: the row is counted in the file, not in the chunk being solved
    from ntheo_pin.cli import aim as cli

    T = np.tile([[1000.0, 2000.0, 3000.0]], (cli.CHUNK_ROWS + 10, 1))
    T[cli.CHUNK_ROWS + 5, 2] = -1e13
    np.save(tmp_path / "big.npy", T)
    assert main(["aim", str(tmp_path / "big.npy"), "-o", str(tmp_path / "o.npy")]) == 2
    assert f"data row {cli.CHUNK_ROWS + 6}" in capsys.readouterr().err


def test_closed_pipe_is_not_success(tmp_path):
    import subprocess
    import sys

    src = _csv(tmp_path, "x,y,z\n" + "1000,2000,3000\n" * 2000)
    p = subprocess.run(
        f"'{sys.executable}' -m ntheo_pin.cli aim '{src}' | true; echo ${{PIPESTATUS[0]}}",
        shell=True,
        executable="/bin/bash",
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert p.stdout.strip() == "141", p.stdout + p.stderr
