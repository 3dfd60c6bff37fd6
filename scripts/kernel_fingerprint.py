"""A fingerprint of the exact solver's results: one SHA-256 over every output array of a fixed set of calls.

Used to show that a change of the kernels' layout (moving code between modules,
naming constants) leaves every result bit-identical: run it before and after,
the printed hashes must be the same.  The calls: the paper's instrument and
seeded random skewed instruments; random targets, near-zenith targets, targets
near the pan axis, unreachable ones (near the tilt axis) and targets behind;
faces 1, 2 and "all"; the linear method; an instrument with horizontal
limits; :func:`ntheo_pin.solve.exact.solve_lines`; one thread and every core;
a URDF chain (the paper's instrument as URDF) through
:class:`ntheo_pin.robot.chain.ChainAimer`.

Usage: ``python scripts/kernel_fingerprint.py [--backend numba|numpy]``.
"""

from __future__ import annotations

import argparse
import hashlib
import os
import tempfile

import numpy as np

from ntheo_pin import Theodolite
from ntheo_pin.solve.exact import solve_lines

FIELDS = ("theta", "residual", "range", "iterations", "status", "face", "index", "axis_distance", "pointing_error")


def _tilt(v, max_angle, rng):
    a = rng.normal(size=3)
    a -= v * (a @ v)
    a /= np.linalg.norm(a)
    ang = rng.uniform(0.0, max_angle)
    return v * np.cos(ang) + np.cross(a, v) * np.sin(ang)


def random_instrument(rng, max_tilt_deg=5.0, max_offset_mm=50.0, limits=None):
    """The paper's instrument, axes tilted and moved at random (as tests/conftest.py)."""
    base = Theodolite.paper()
    t = np.deg2rad(max_tilt_deg)

    def move(p):
        d = rng.normal(size=3)
        return p + d / np.linalg.norm(d) * rng.uniform(0, max_offset_mm)

    kw = {} if limits is None else {"horizontal_limits": limits}
    return Theodolite.from_axes(
        _tilt(base.vertical.direction, t, rng),
        move(base.vertical.point),
        _tilt(base.horizontal.direction, t, rng),
        move(base.horizontal.point),
        _tilt(base.laser.direction, t, rng),
        move(base.laser.point),
        unit="mm",
        name="random",
        **kw,
    )


def target_sets(theo, rng):
    """Named (N, 3) target sets for ``theo`` [mm]."""
    n = 150
    d = rng.normal(size=(n, 3))
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    rand = d * rng.uniform(200.0, 20000.0, size=(n, 1))
    p1, w1 = theo.vertical.point, theo.vertical.direction
    p2, w2 = theo.horizontal.point, theo.horizontal.direction
    h = rng.uniform(-5000.0, 5000.0, size=(n, 1))
    off = rng.normal(size=(n, 3)) * 10.0 ** rng.uniform(-9, 1, size=(n, 1))
    zenith = p1 + h * w1 + off * np.abs(h) * 1e-3  # near the vertical axis, tiny offsets
    pan_axis = p1 + h * w1 + rng.normal(size=(n, 3)) * 1e-12 * np.abs(h)
    s = rng.uniform(-50.0, 50.0, size=(n, 1))
    near_tilt = p2 + s * w2 + rng.normal(size=(n, 3)) * 5.0  # nearer the tilt axis than the beam
    behind = -rand * 1e-3
    return {"random": rand, "zenith": zenith, "pan_axis": pan_axis, "near_tilt": near_tilt, "behind": behind}


def res_arrays(res):
    out = []
    for f in FIELDS:
        out.append((f, np.asarray(getattr(res, f))))
    for k in sorted(res.extra):
        v = res.extra[k]
        if isinstance(v, np.ndarray):
            out.append(("extra." + k, v))
    return out


def digest(arrays):
    h = hashlib.sha256()
    for name, a in arrays:
        a = np.ascontiguousarray(a)
        h.update(name.encode() + b"\0" + str(a.dtype).encode() + str(a.shape).encode())
        h.update(a.tobytes())
    return h.hexdigest()


def calls(backend):
    """(name, thunk returning a list of (name, array)) for every call of the fingerprint."""
    rng = np.random.default_rng(20261219)
    theos = [("paper", Theodolite.paper())]
    for i in range(3):
        theos.append((f"skew{i}", random_instrument(rng)))
    theos.append(("limited", random_instrument(rng, limits=(-1.2, 2.0))))
    theos.append(
        ("paper_limited", Theodolite.from_dict({**Theodolite.paper().to_dict(), "horizontal_limits": [0.3, 2.6]}))
    )
    out = []
    for tname, theo in theos:
        for sname, T in target_sets(theo, rng).items():
            for face in (1, 2, "all"):
                for threads in (1, None):
                    out.append(
                        (
                            f"{tname}/{sname}/face={face}/threads={threads}",
                            lambda theo=theo, T=T, face=face, threads=threads: res_arrays(
                                theo.aim(T, face=face, backend=backend, threads=threads)
                            ),
                        )
                    )
            for face in (1, 2):
                out.append(
                    (
                        f"{tname}/{sname}/linear/face={face}",
                        lambda theo=theo, T=T, face=face: res_arrays(
                            theo.aim(T, face=face, method="linear", backend=backend)
                        ),
                    )
                )
            out.append((f"{tname}/{sname}/solve_lines", lambda theo=theo, T=T: _lines(theo, T, backend)))
    return out


def _lines(theo, T, backend):
    out, ad, sing = solve_lines(theo, T, backend=backend)
    return [(k, out[k]) for k in sorted(out)] + [("ad", ad), ("singular", sing)]


def chain_calls():
    from ntheo_pin.robot.chain import ChainAimer

    paper = Theodolite.paper()
    rng = np.random.default_rng(7)
    with tempfile.TemporaryDirectory() as tmp:
        path = os.path.join(tmp, "paper.urdf")
        paper.to_urdf(path)
        chain = ChainAimer.from_urdf(path, joints=("vertical", "horizontal"), frame="laser")
    sets = target_sets(paper, rng)
    out = []
    for sname, T in sets.items():
        for face in (1, 2, "all"):
            for method in ("exact", "linear"):
                if face == "all" and method == "linear":
                    continue
                out.append(
                    (
                        f"chain/{sname}/face={face}/{method}",
                        lambda T=T, face=face, method=method: res_arrays(chain.aim(T * 1e-3, face=face, method=method)),
                    )
                )
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--backend", default="numba", choices=("numba", "numpy"))
    ap.add_argument("--no-chain", action="store_true")
    args = ap.parse_args()
    todo = calls(args.backend) + ([] if args.no_chain else chain_calls())
    total = hashlib.sha256()
    lines = []
    for name, thunk in todo:
        h = digest(thunk())
        total.update(h.encode())
        lines.append(f"{h[:16]}  {name}")
    print(f"total {total.hexdigest()}  ({len(todo)} calls, backend {args.backend})")
    print("\n".join(lines))


if __name__ == "__main__":
    main()
