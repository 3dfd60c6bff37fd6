"""The public API's contract as seen by readers and type checkers: explicit keywords,
documented arguments, annotated signatures."""

from __future__ import annotations

import ast
import inspect
import pathlib
import re

import numpy as np
import pytest

import ntheo_pin
from ntheo_pin import Theodolite
from ntheo_pin.errors import SolverError
from ntheo_pin.solve.dispatch import aim

PACKAGE = pathlib.Path(ntheo_pin.__file__).parent
TARGET = np.array([[1000.0, 2000.0, 300.0]])


def _public_functions():
    """``(module path, qualified name, node)`` of every public function and method of the package."""
    for path in sorted(PACKAGE.rglob("*.py")):
        rel = path.relative_to(PACKAGE)
        if any(p.startswith("_") and p != "__init__.py" for p in rel.parts):
            continue
        tree = ast.parse(path.read_text(encoding="utf-8"))

        for qualname, node in _walk(tree.body):
            yield str(rel), qualname, node


def _walk(body, prefix=""):
    """``(qualified name, node)`` of the public functions and methods in ``body``."""
    for n in body:
        if isinstance(n, ast.ClassDef) and not n.name.startswith("_"):
            yield from _walk(n.body, f"{prefix}{n.name}.")
        elif isinstance(n, (ast.FunctionDef, ast.AsyncFunctionDef)) and (
            not n.name.startswith("_") or n.name == "__init__"
        ):
            yield prefix + n.name, n


def _params(node: ast.FunctionDef) -> list[ast.arg]:
    a = node.args
    extra = [x for x in (a.vararg, a.kwarg) if x is not None]
    return [x for x in a.posonlyargs + a.args + a.kwonlyargs + extra if x.arg not in ("self", "cls")]


def _documented(doc: str) -> set[str] | None:
    """Names in the docstring's ``Args:`` section (``a, b: ...`` documents both), None without one."""
    m = re.search(r"^([ \t]*)Args:\n((?:\1[ \t]+.*\n|[ \t]*\n)+)", doc + "\n", re.M)
    if m is None:
        return None
    block = m.group(2)
    indent = min(len(line) - len(line.lstrip()) for line in block.splitlines() if line.strip())
    names: set[str] = set()
    for line in block.splitlines():
        if line.strip() and len(line) - len(line.lstrip()) == indent:
            head = line.strip().split(":", 1)[0]
            head = re.sub(r"\s*\(.*\)$", "", head)  # "name (type)"
            names.update(h.strip().lstrip("*") for h in head.split(","))
    return names


def test_the_two_aim_entry_points_take_the_same_keywords():
    ours = inspect.signature(Theodolite.aim).parameters
    theirs = inspect.signature(aim).parameters
    assert [p for p in ours if p != "self"] == [p for p in theirs if p != "theo"]
    for name, p in ours.items():
        if name != "self":
            assert p.default == theirs[name].default, name
            assert p.kind == theirs[name].kind, name
    assert not any(p.kind is p.VAR_KEYWORD for p in theirs.values())


@pytest.mark.parametrize(
    "option", [{"step_tol": 1e-9}, {"max_iter": 3}, {"diagnose": False}, {"theta0": np.zeros((1, 2))}]
)
def test_a_linear_only_option_with_the_exact_method_is_refused(option):
    theo = Theodolite.paper()
    name = next(iter(option))
    with pytest.raises(SolverError, match=f"{name} is an option of method='linear' only"):
        theo.aim(TARGET, **option)
    res = theo.aim(TARGET, method="linear", **option)  # and taken by the linear method
    assert len(res) == 1


def test_the_linear_method_uses_its_iteration_cap():
    theo = Theodolite.paper()
    capped = theo.aim(TARGET, method="linear", max_iter=1, diagnose=False)
    free = theo.aim(TARGET, method="linear")
    assert capped.iterations[0] <= 1 < free.iterations[0]


def test_every_public_function_documents_each_argument_of_its_args_section():
    missing = []
    for rel, name, node in _public_functions():
        doc = ast.get_docstring(node)
        names = _documented(doc) if doc else None
        if names is None:
            continue
        lost = [p.arg for p in _params(node) if p.arg not in names]
        if lost:
            missing.append(f"{rel}: {name}: {', '.join(lost)}")
    assert not missing, "arguments missing from Args sections:\n" + "\n".join(missing)


def test_the_args_parser_reads_grouped_and_typed_entries():
    doc = "Sum.\n\nArgs:\n    a, b: Two numbers.\n    c (int): A third,\n        on two lines.\n\nReturns:\n    x\n"
    assert _documented(doc) == {"a", "b", "c"}
    assert _documented("No sections.") is None
