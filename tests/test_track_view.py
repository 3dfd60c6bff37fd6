"""``ntheo view --trajectory``: the page plays the motion (robot or instrument, ray, target path)
in headless chromium, and ``--plot`` writes the PNG."""

from __future__ import annotations

import os
import shutil
import subprocess
import tempfile

import numpy as np
import pytest

from ntheo_pin.cli import main
from ntheo_pin.viz.robot import example_robot_data_share

pytest.importorskip("ruckig")
pytest.importorskip("toppra")


def write_rows(path, header, rows):
    with open(path, "w") as f:
        f.write(",".join(header) + "\n")
        for r in rows:
            f.write(",".join(repr(float(x)) for x in r) + "\n")


def screenshot(page, png):
    exe = shutil.which("chromium") or (os.path.exists("/usr/bin/chromium") and "/usr/bin/chromium")
    if not exe:
        pytest.skip("chromium not installed")
    with tempfile.TemporaryDirectory() as profile:
        proc = subprocess.run(
            [
                exe,
                "--headless",
                "--no-sandbox",
                "--disable-gpu",
                "--enable-unsafe-swiftshader",
                "--disable-background-networking",
                "--disable-component-update",
                "--disable-sync",
                "--no-first-run",
                f"--user-data-dir={profile}",
                "--host-resolver-rules=MAP * ~NOTFOUND",
                "--proxy-server=http://127.0.0.1:9",
                f"--screenshot={png}",
                "--window-size=1024,768",
                "--virtual-time-budget=3000",
                "--run-all-compositor-stages-before-draw",
                "file://" + str(page),
            ],
            capture_output=True,
            text=True,
            timeout=180,
        )
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert png.exists(), proc.stderr[-2000:]
    from PIL import Image

    return np.asarray(Image.open(png).convert("RGB")).astype(int)


def test_tiago_trajectory_page_and_plot(tmp_path):
    share = example_robot_data_share()
    if share is None:
        pytest.skip("example-robot-data is not installed")
    urdf = os.path.join(share, "example-robot-data", "robots", "tiago_description", "robots", "tiago.urdf")
    chain = [
        "--urdf",
        urdf,
        "--joints",
        "head_1_joint",
        "head_2_joint",
        "--frame",
        "xtion_rgb_optical_frame",
        "--axis",
        "z",
    ]
    t = np.arange(0.0, 6.0, 0.02)
    T = np.stack([2 * np.cos(0.5 * t), 2 * np.sin(0.5 * t), 1.2 + 0 * t], axis=1)
    write_rows(tmp_path / "circle.csv", ["t", "x", "y", "z"], np.column_stack([t, T]))
    traj = tmp_path / "traj.csv"
    assert main(["track", str(tmp_path / "circle.csv"), *chain, "--a-max", "3", "--j-max", "30", "-o", str(traj)]) in (
        0,
        3,
    )
    page, plot = tmp_path / "p.html", tmp_path / "p.png"
    assert main(
        [
            "view",
            str(tmp_path / "circle.csv"),
            "--trajectory",
            str(traj),
            *chain,
            "--html",
            str(page),
            "--plot",
            str(plot),
        ]
    ) in (0, 3)
    html = page.read_text()
    assert 'src="http' not in html
    assert "animation" in html.lower()
    from PIL import Image

    assert Image.open(plot).size == (800, 550)
    px = screenshot(page, tmp_path / "shot.png")
    r, g, b = px[..., 0], px[..., 1], px[..., 2]
    orange = (r > 180) & (g > 70) & (g < 170) & (b < 80)  # TIAGo's base ring
    green = (g > 100) & (g > 1.5 * r) & (g > 1.5 * b)  # the target path
    magenta = (r > 150) & (b > 150) & (g < 100)  # the ray
    assert orange.sum() > 150
    assert green.sum() > 100
    assert magenta.sum() > 20


def test_instrument_trajectory_page(tmp_path):
    path = tmp_path / "square.csv"
    write_rows(path, ["x", "y", "z"], [[-500, 500, 5000], [500, 500, 5000], [500, 1500, 5000]])
    traj = tmp_path / "traj.csv"
    assert main(["trace", str(path), "--speed", "500", "--v-max", "1", "--a-max", "1", "-o", str(traj)]) == 0
    page = tmp_path / "p.html"
    assert main(["view", str(path), "--trajectory", str(traj), "--html", str(page)]) == 0
    px = screenshot(page, tmp_path / "shot.png")
    r, g, b = px[..., 0], px[..., 1], px[..., 2]
    assert ((g > 100) & (g > 1.5 * r) & (g > 1.5 * b)).sum() > 50  # the path on the wall


def test_plot_needs_a_trajectory(tmp_path, capsys):
    assert main(["view", "--plot", str(tmp_path / "x.png")]) == 2
    assert "--plot needs --trajectory" in capsys.readouterr().err
