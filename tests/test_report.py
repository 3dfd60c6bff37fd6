"""The exit-3 summary line on stderr (``--quiet`` silences it) and the terminal-only progress bar."""

from __future__ import annotations

import io

import numpy as np
import pytest

from ntheo_pin.cli import report
from ntheo_pin.cli.main import main


def test_status_counts_accumulate_over_chunks_and_list_ok_last():
    c = report.StatusCounts(np.array(["ok", "singular", "ok"]))
    c.add(["unreachable", "unreachable", "ok"])
    assert (c.total, c.not_ok) == (6, 3)
    assert c.text() == "unreachable 2, singular 1, ok 3"


@pytest.fixture
def hard_targets(tmp_path):
    p = tmp_path / "t.csv"
    p.write_text("x,y,z\n2000,1500,3000\n0,5000,0\n5,0,0\n")
    return str(p)


def test_aim_exit_3_prints_one_summary_line_on_stderr(hard_targets, capsys):
    assert main(["aim", hard_targets, "-o", hard_targets + ".out.csv"]) == 3
    assert capsys.readouterr().err == (
        "ntheo aim: 2 of 3 targets not ok (unreachable 2, ok 1); exit 3\n"
    )  # (0, 5000, 0): no beam meets the axis
    assert main(["aim", hard_targets, "--face", "all", "-o", hard_targets + ".out.csv"]) == 3
    assert capsys.readouterr().err == ("ntheo aim: 2 of 4 rows not ok (unreachable 2, ok 2); exit 3\n")


def test_quiet_silences_the_summary_and_exit_0_prints_none(hard_targets, tmp_path, capsys):
    assert main(["aim", hard_targets, "--quiet", "-o", str(tmp_path / "a.csv")]) == 3
    assert capsys.readouterr().err == ""
    good = tmp_path / "good.csv"
    good.write_text("x,y,z\n2000,1500,3000\n")
    assert main(["aim", str(good), "-o", str(tmp_path / "b.csv")]) == 0
    assert capsys.readouterr().err == ""


def test_intersect_exit_3_counts_point_statuses(capsys, tmp_path):
    from ntheo_pin.cli.examples import example_files

    for rel in ("calibration/mismatch/A.json", "calibration/mismatch/B.json", "calibration/mismatch/mismatch.csv"):
        (tmp_path / rel.rsplit("/", 1)[1]).write_bytes(example_files()[rel])
    d = str(tmp_path)
    assert (
        main(
            [
                "intersect",
                f"{d}/mismatch.csv",
                "--station",
                f"{d}/A.json",
                "--station",
                f"{d}/B.json",
                "-o",
                f"{d}/p.csv",
            ]
        )
        == 3
    )
    assert capsys.readouterr().err == "ntheo intersect: 1 of 1 points not ok (inconsistent 1); exit 3\n"


class _Tty(io.StringIO):
    def isatty(self) -> bool:
        return True


def test_progress_bar_only_on_a_terminal(monkeypatch):
    monkeypatch.setattr(report, "PROGRESS_DELAY", 0.0)
    pipe = io.StringIO()
    monkeypatch.setattr("sys.stderr", pipe)
    with report.progress_bar(10, "aim", "target") as bar:
        bar.callback(4)(6, 6)
    assert pipe.getvalue() == ""
    tty = _Tty()
    monkeypatch.setattr("sys.stderr", tty)
    with report.progress_bar(10, "aim", "target") as bar:
        bar.callback(4)(6, 6)
        assert bar._bar is not None
        assert bar._bar.n == 10
    assert "aim" in tty.getvalue()
    assert "10" in tty.getvalue()
