"""Every public function and method of the package is fully annotated (typed public API).

Public: a module whose path has no part starting with ``_`` (``__init__.py`` is public), a
top-level function or a method of a public class whose name does not start with ``_``
(``__init__`` included).  Fully annotated: every parameter but ``self``/``cls`` (``*args`` and
``**kwargs`` too) and the return (not required of ``__init__``).  Nested functions are not
public and not scanned.
"""

from __future__ import annotations

import ast
import pathlib

PKG = pathlib.Path(__file__).resolve().parent.parent / "ntheo_pin"


def _public_modules() -> list[pathlib.Path]:
    return [
        p
        for p in sorted(PKG.rglob("*.py"))
        if not any(part.startswith("_") and part != "__init__.py" for part in p.relative_to(PKG).parts)
    ]


def _missing(fn: ast.FunctionDef | ast.AsyncFunctionDef) -> list[str]:
    """The names of ``fn``'s unannotated parameters, and ``return`` when its return is missing."""
    a = fn.args
    params = [
        *a.posonlyargs,
        *a.args,
        *a.kwonlyargs,
        *([a.vararg] if a.vararg else []),
        *([a.kwarg] if a.kwarg else []),
    ]
    out = [p.arg for p in params if p.arg not in ("self", "cls") and p.annotation is None]
    if fn.returns is None and fn.name != "__init__":
        out.append("return")
    return out


def unannotated(path: pathlib.Path, root: pathlib.Path = PKG) -> list[str]:
    """``module:line name (missing ...)`` of every public function of ``path`` (in package
    folder ``root``) not fully annotated."""
    rel = path.relative_to(root.parent).as_posix()
    bad: list[str] = []

    def visit(body: list[ast.stmt], owner: str | None) -> None:
        for node in body:
            if isinstance(node, ast.ClassDef) and not node.name.startswith("_"):
                visit(node.body, node.name)
            elif isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
                if node.name.startswith("_") and node.name != "__init__":
                    continue
                miss = _missing(node)
                if miss:
                    name = node.name if owner is None else f"{owner}.{node.name}"
                    bad.append(f"{rel}:{node.lineno} {name} (missing {', '.join(miss)})")

    visit(ast.parse(path.read_text(encoding="utf-8")).body, None)
    return bad


def test_the_scan_sees_the_package():
    # the scan must look at real code: the public modules and their functions are there
    mods = _public_modules()
    assert PKG / "theodolite.py" in mods
    assert PKG / "solve" / "dispatch.py" in mods
    assert PKG / "solve" / "kernels" / "drivers.py" in mods  # the numba kernels too
    assert not any("_reference" in str(m) for m in mods)


def test_the_scan_finds_a_missing_annotation(tmp_path):
    # the checker itself: each kind of gap is reported, private names and nested functions are not
    src = tmp_path / "ntheo_pin" / "m.py"
    src.parent.mkdir()
    src.write_text(
        "def ok(a: int, *b: int, c: int = 0, **d: int) -> int:\n"
        "    def inner(x): return x\n"
        "    return a\n"
        "def no_return(a: int): pass\n"
        "def no_param(a, *, b: int) -> None: pass\n"
        "def no_star(*a, **k) -> None: pass\n"
        "def _private(a): pass\n"
        "class C:\n"
        "    def __init__(self, x: int): pass\n"
        "    def m(self, y) -> None: pass\n"
        "    @classmethod\n"
        "    def k(cls) -> None: pass\n"
        "class _Hidden:\n"
        "    def m(self, y): pass\n",
        encoding="utf-8",
    )
    got = [line.split(" ", 1)[1] for line in unannotated(src, src.parent)]
    assert got == ["no_return (missing return)", "no_param (missing a)", "no_star (missing a, k)", "C.m (missing y)"]


def test_every_public_function_is_fully_annotated():
    bad = [line for path in _public_modules() for line in unannotated(path)]
    assert not bad, f"{len(bad)} public functions not fully annotated:\n" + "\n".join(bad)
