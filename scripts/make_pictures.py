"""Regenerate the documentation's pictures (``docs/*.png``) from the commands the pages show.

Usage::

    python scripts/make_pictures.py            # every picture
    python scripts/make_pictures.py robot gaze # some of them (names: see PICTURES)

Each picture runs, in a scratch folder, the commands its page documents next to it
(README.md, docs/*.md), with this interpreter's ``ntheo`` first on ``PATH``; then it
takes the PNG the command wrote, or a headless-Chromium screenshot (1024x768 unless
said otherwise, 3 s of virtual time: the first pose of the page's animation) of the
HTML page it wrote, and writes it to ``docs/NAME.png``.  A picture over
:data:`MAX_BYTES` is re-encoded with a 256-colour palette.

Needs ``chromium`` (``scripts/install_sysdeps.sh`` installs it) and, for the robot
pictures, ``example-robot-data`` (the ``test`` extra).  Nothing is fetched from the
network: Chromium runs with every host name unresolved.
"""

from __future__ import annotations

import argparse
import os
import shutil
import subprocess
import sys
import tempfile
from dataclasses import dataclass
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
DOCS = ROOT / "docs"
#: Largest picture written as it came [bytes]; larger ones get a palette.
MAX_BYTES = 300_000

TIAGO = "package://example-robot-data/robots/tiago_description/robots/tiago.urdf"
TALOS = "package://example-robot-data/robots/talos_data/robots/talos_reduced.urdf"
TIAGO_HEAD = "--joints head_1_joint head_2_joint --frame xtion_rgb_optical_frame --axis z"

#: The circling target of docs/tracking.md (its Python block).
CIRCLE_PY = """
import numpy as np
t = np.arange(0.0, 14.0, 0.02)
x, y = 2.0 * np.cos(0.5 * t), 2.0 * np.sin(0.5 * t)
with open("circle.csv", "w") as f:
    f.write("t,x,y,z\\n")
    for row in zip(t, x, y, np.full_like(t, 1.2)):
        f.write(",".join(repr(float(v)) for v in row) + "\\n")
"""


@dataclass(frozen=True)
class Picture:
    """How one picture is made: shell commands, then a page to photograph or a PNG to take."""

    page: str  # "README.md" or "docs/NAME.md": where it is documented
    commands: tuple[str, ...]  # run in order in one scratch folder (bash)
    html: str | None = None  # the page to photograph, or
    png: str | None = None  # the PNG the commands wrote
    size: tuple[int, int] = (1024, 768)


PICTURES: dict[str, Picture] = {
    "demo": Picture("docs/viewer.md", ("ntheo demo --html demo.html",), html="demo.html"),
    "robot": Picture(
        "docs/robots.md",
        (
            "ntheo examples . >/dev/null",
            "ntheo view robot/tiago-head-targets.csv --urdf "
            "package://example-robot-data/robots/tiago_description/robots/tiago_no_hand.urdf "
            f"{TIAGO_HEAD} --html robot.html",
        ),
        html="robot.html",
    ),
    "error_map": Picture(
        "docs/accuracy.md",
        ("ntheo error-map --plane z=5000 --quantity angle_urad --mc-check 2 -o error_map.png",),
        png="error_map.png",
    ),
    "gaze": Picture(
        "docs/gaze.md",
        (
            "printf 'x,y,z\\n2.5,0.0,1.2\\n1.25,2.17,1.6\\n-1.25,2.17,1.0\\n-1.25,-2.17,1.4\\n' > side.csv",
            'python -c "import numpy as np, pinocchio as pin; '
            "from ntheo_pin.robot.urdf_read import resolve_urdf_path as r; "
            f"m = pin.buildModelFromUrdf(r('{TALOS}'), pin.JointModelFreeFlyer()); "
            "pin.loadReferenceConfigurations(m, r('package://example-robot-data/robots/talos_data/srdf/talos.srdf')); "
            "np.save('half_sitting.npy', m.referenceConfigurations['half_sitting'])\"",
            f"ntheo gaze side.csv --urdf {TALOS} --floating-base --q0 half_sitting.npy "
            "--frame rgbd_rgb_optical_frame --joints root_joint leg_left_1_joint leg_left_2_joint "
            "leg_left_3_joint leg_left_4_joint leg_left_5_joint leg_left_6_joint leg_right_1_joint "
            "leg_right_2_joint leg_right_3_joint leg_right_4_joint leg_right_5_joint leg_right_6_joint "
            "torso_1_joint torso_2_joint head_1_joint head_2_joint --hold left_sole_link "
            "--hold right_sole_link -o out.csv --html talos.html || test $? -eq 3",
        ),
        html="talos.html",
        size=(1200, 800),
    ),
    "tracking": Picture(
        "docs/tracking.md",
        (
            f"python -c '{CIRCLE_PY}'",
            f"ntheo track circle.csv --urdf {TIAGO} {TIAGO_HEAD} --a-max 3 --j-max 30 "
            "-o circle-trajectory.csv || test $? -eq 3",
            f"ntheo view circle.csv --trajectory circle-trajectory.csv --urdf {TIAGO} {TIAGO_HEAD} "
            "--html circle.html --plot circle.png || test $? -eq 3",
        ),
        html="circle.html",
    ),
    "tracking_plot": Picture(
        "docs/tracking.md",
        (
            f"python -c '{CIRCLE_PY}'",
            f"ntheo track circle.csv --urdf {TIAGO} {TIAGO_HEAD} --a-max 3 --j-max 30 "
            "-o circle-trajectory.csv || test $? -eq 3",
            f"ntheo view circle.csv --trajectory circle-trajectory.csv --urdf {TIAGO} {TIAGO_HEAD} "
            "--html circle.html --plot circle.png || test $? -eq 3",
        ),
        png="circle.png",
    ),
    "tracing": Picture(
        "docs/tracking.md",
        (
            "printf 'x,y,z\\n-500,500,5000\\n500,500,5000\\n500,1500,5000\\n-500,1500,5000\\n"
            "-500,500,5000\\n' > square.csv",
            "ntheo trace square.csv --speed 500 --v-max 1 --a-max 0.3 -o square-trajectory.csv",
            "ntheo view square.csv --trajectory square-trajectory.csv --html square.html",
        ),
        html="square.html",
    ),
}


def chromium() -> str:
    """The Chromium executable, or exit with a message."""
    exe = shutil.which("chromium") or shutil.which("chromium-browser")
    if exe is None:
        sys.exit("make_pictures: chromium not found (scripts/install_sysdeps.sh installs it)")
    return exe


def screenshot(page: Path, png: Path, size: tuple[int, int]) -> None:
    """Headless-Chromium screenshot of a local page, offline."""
    with tempfile.TemporaryDirectory() as profile:
        subprocess.run(
            [
                chromium(),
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
                f"--window-size={size[0]},{size[1]}",
                "--virtual-time-budget=3000",
                "--run-all-compositor-stages-before-draw",
                page.resolve().as_uri(),
            ],
            check=True,
            capture_output=True,
            timeout=600,
        )


def shrink(png: Path) -> None:
    """Re-encode a picture over MAX_BYTES with a 256-colour palette (optimised)."""
    if png.stat().st_size <= MAX_BYTES:
        return
    from PIL import Image

    with Image.open(png) as im:
        small = im.convert("RGB").quantize(colors=256)
    small.save(png, optimize=True)


def make(name: str, pic: Picture) -> Path:
    """Run the picture's commands in a scratch folder; write docs/NAME.png; its path."""
    env = dict(os.environ)
    env["PATH"] = str(Path(sys.executable).parent) + os.pathsep + env.get("PATH", "")
    dest = DOCS / f"{name}.png"
    with tempfile.TemporaryDirectory(prefix=f"picture-{name}-") as work:
        for cmd in pic.commands:
            print(f"[{name}] $ {cmd}", flush=True)
            subprocess.run(["bash", "-e", "-c", cmd], cwd=work, env=env, check=True)
        shot = Path(work) / f"{name}.png"
        if pic.html is not None:
            screenshot(Path(work) / pic.html, shot, pic.size)
        else:
            assert pic.png is not None
            shot = Path(work) / pic.png
        shrink(shot)
        shutil.copyfile(shot, dest)
    print(f"[{name}] wrote {dest.relative_to(ROOT)} ({dest.stat().st_size} bytes)", flush=True)
    return dest


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument(
        "names", nargs="*", metavar="NAME", help=f"pictures to make (default: all of {', '.join(PICTURES)})"
    )
    args = parser.parse_args(argv)
    unknown = [n for n in args.names if n not in PICTURES]
    if unknown:
        parser.error(f"unknown picture {unknown[0]!r} (choose from {', '.join(PICTURES)})")
    for name in args.names or list(PICTURES):
        make(name, PICTURES[name])
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
