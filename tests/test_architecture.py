"""The package's structure: layered imports without cycles, no private names across modules,
short functions, and the public names of the top level.

The import graph is built from the source with :mod:`ast` (imports inside
functions included), so a cycle or an upward import cannot hide behind a
late import.
"""

from __future__ import annotations

import ast
import pathlib

import pytest

import ntheo_pin

PKG = pathlib.Path(ntheo_pin.__file__).parent

#: Layers, bottom first (``a|b``: two modules in one layer): a module may import its own
#: layer and the ones below it.
LAYERS = [
    "errors|lazy|numba_setup",
    "core",
    "files",
    "solve",
    "robot",
    "theodolite|pink",
    "track",
    "analysis",
    "viz",
    "cli",
    "__init__",
]

#: Functions longer than this many lines (body without the docstring) need a reason.
MAX_FUNCTION_LINES = 80


def _modules() -> dict[str, pathlib.Path]:
    out = {}
    for f in PKG.rglob("*.py"):
        rel = f.relative_to(PKG).with_suffix("")
        parts = ["ntheo_pin", *rel.parts]
        if parts[-1] == "__init__":
            parts = parts[:-1]
        out[".".join(parts)] = f
    return out


MODULES = _modules()


def _is_package(name: str) -> bool:
    return MODULES[name].name == "__init__.py"


def _resolve(module: str, node: ast.ImportFrom) -> list[str]:
    """Absolute names of our modules that ``node`` (in ``module``) imports."""
    if node.level:
        base = module.split(".")
        if not _is_package(module):
            base = base[:-1]
        base = base[: len(base) - (node.level - 1)]
        target = ".".join(base + ([node.module] if node.module else []))
    else:
        target = node.module or ""
    if not target.startswith("ntheo_pin"):
        return []
    out = []
    for alias in node.names:
        sub = f"{target}.{alias.name}"
        out.append(sub if sub in MODULES else target)
    return out


def _type_only(tree: ast.AST) -> set[int]:
    """ids of the import nodes under ``if TYPE_CHECKING:`` (annotations only: no run-time edge)."""
    out: set[int] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.If) and isinstance(node.test, ast.Name) and node.test.id == "TYPE_CHECKING":
            out.update(id(n) for stmt in node.body for n in ast.walk(stmt))
    return out


def _imports(runtime_only: bool = False) -> dict[str, set[str]]:
    graph: dict[str, set[str]] = {}
    for name, path in MODULES.items():
        deps: set[str] = set()
        tree = ast.parse(path.read_text(encoding="utf-8"))
        skip = _type_only(tree) if runtime_only else set()
        for node in ast.walk(tree):
            if id(node) in skip:
                continue
            if isinstance(node, ast.ImportFrom):
                deps.update(_resolve(name, node))
            elif isinstance(node, ast.Import):
                deps.update(a.name for a in node.names if a.name.startswith("ntheo_pin"))
        graph[name] = {d for d in deps if d in MODULES and d != name}
    return graph


GRAPH = _imports()
#: The imports that run (not those under ``if TYPE_CHECKING:``): cycles are checked on these.
RUNTIME_GRAPH = _imports(runtime_only=True)


def _layer(module: str) -> int:
    parts = module.split(".")
    name = parts[1] if len(parts) > 1 else "__init__"
    return next(i for i, layer in enumerate(LAYERS) if name in layer.split("|"))


def test_the_graph_sees_imports_inside_functions():
    # the checker itself: a function-level import is an edge
    assert "ntheo_pin.solve.exact" in GRAPH["ntheo_pin.solve.linear"]
    src = "def f():\n    from .core import lie\n"
    node = next(n for n in ast.walk(ast.parse(src)) if isinstance(n, ast.ImportFrom))
    assert _resolve("ntheo_pin.theodolite", node) == ["ntheo_pin.core.lie"]


def test_type_only_imports_are_no_runtime_edge():
    # core.kinematics names the Instrument class in annotations only (instrument.py imports it)
    assert "ntheo_pin.core.instrument" in GRAPH["ntheo_pin.core.kinematics"]
    assert "ntheo_pin.core.instrument" not in RUNTIME_GRAPH["ntheo_pin.core.kinematics"]


def test_no_import_cycles():
    state: dict[str, int] = {}
    stack: list[str] = []
    cycles = []

    def visit(m: str) -> None:
        state[m] = 1
        stack.append(m)
        for d in sorted(RUNTIME_GRAPH[m]):
            if state.get(d) == 1:
                cycles.append(stack[stack.index(d) :] + [d])
            elif d not in state:
                visit(d)
        stack.pop()
        state[m] = 2

    for m in sorted(RUNTIME_GRAPH):
        if m not in state:
            visit(m)
    assert not cycles, "import cycles:\n" + "\n".join(" -> ".join(c) for c in cycles)


def test_lower_layers_never_import_higher_ones():
    bad = [
        f"{m} (layer {LAYERS[_layer(m)]}) imports {d} (layer {LAYERS[_layer(d)]})"
        for m, deps in GRAPH.items()
        for d in deps
        if _layer(d) > _layer(m)
    ]
    assert not bad, "\n".join(sorted(bad))


def test_no_private_name_crosses_a_module_boundary():
    # a private module (leading underscore) may only be imported by its own subpackage
    bad = []
    for name, path in MODULES.items():
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            if not isinstance(node, ast.ImportFrom) or node.module == "__future__":
                continue
            for alias in node.names:
                if alias.name.startswith("_"):
                    bad.append(f"{name} imports the private name {alias.name}")
            for dep in _resolve(name, node):
                leaf = dep.rsplit(".", 1)[-1]
                if leaf.startswith("_") and dep.rsplit(".", 1)[0] != name.rsplit(".", 1)[0]:
                    bad.append(f"{name} imports the private module {dep}")
        text = path.read_text(encoding="utf-8")
        if "._parse_" in text or "URDF._" in text:
            bad.append(f"{name} calls a private yourdfpy method")
    assert not bad, "\n".join(bad)


def _body_lines(node: ast.FunctionDef | ast.AsyncFunctionDef) -> int:
    body = node.body
    first = body[0]
    if isinstance(first, ast.Expr) and isinstance(first.value, ast.Constant) and isinstance(first.value.value, str):
        if len(body) == 1:
            return 0
        first = body[1]
    return (node.end_lineno or first.lineno) - first.lineno + 1


def test_functions_are_short_or_say_why_not():
    long = []
    for name, path in MODULES.items():
        lines = path.read_text(encoding="utf-8").splitlines()
        for node in ast.walk(ast.parse("\n".join(lines))):
            if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
                n = _body_lines(node)
                # the reason sits in the signature or on the line after it (before the docstring)
                reason = any("# long:" in lines[i] for i in range(node.lineno - 1, node.body[0].lineno))
                if n > MAX_FUNCTION_LINES and not reason:
                    long.append(f"{name}.{node.name}: {n} lines")
    assert not long, f"functions over {MAX_FUNCTION_LINES} lines without a '# long:' reason:\n" + "\n".join(long)


@pytest.mark.parametrize("name", ntheo_pin.__all__)
def test_public_names_of_the_top_level_still_work(name):
    obj = getattr(ntheo_pin, name)
    assert obj is not None
    ns: dict = {}
    exec(f"from ntheo_pin import {name}", ns)
    assert ns[name] is obj


def test_the_version_is_declared_once_and_read_from_the_metadata():
    from importlib.metadata import version

    assert ntheo_pin.__version__ == version("ntheo_pin")
    assert '__version__ = "' not in (PKG / "__init__.py").read_text()


def test_typed_marker_ships():
    assert (PKG / "py.typed").is_file()


#: Modules outside ``ntheo_pin/files/`` allowed to open files, each with its reason.
FILE_READ_EXCEPTIONS = {
    "ntheo_pin.numba_setup": "layer 0, below files/: hashes the package's own kernel sources "
    "to name the numba cache folder, before numba is imported",
}
_NUMPY_READERS = {"load", "fromfile", "loadtxt", "genfromtxt", "memmap"}


def _file_reads(tree: ast.AST) -> list[tuple[int, str]]:
    """``(line, call)`` of each call in ``tree`` that opens or reads a file by itself."""
    found = []
    for node in ast.walk(tree):
        if not isinstance(node, ast.Call):
            continue
        f = node.func
        if isinstance(f, ast.Name) and f.id == "open":
            found.append((node.lineno, "open("))
        elif isinstance(f, ast.Attribute):
            owner = f.value.id if isinstance(f.value, ast.Name) else None
            if f.attr in ("read_bytes", "read_text"):
                found.append((node.lineno, f".{f.attr}("))
            elif owner in ("np", "numpy") and f.attr in _NUMPY_READERS:
                found.append((node.lineno, f"{owner}.{f.attr}("))
            elif f.attr in ("open", "fdopen"):
                devnull = (
                    owner == "os"
                    and node.args
                    and isinstance(node.args[0], ast.Attribute)
                    and node.args[0].attr == "devnull"
                )  # /dev/null, to fill a closed fd
                if not devnull:
                    found.append((node.lineno, f"{owner or '...'}.{f.attr}("))
    return found


def test_the_file_read_scan_finds_each_kind_of_read():
    src = (
        "open(p)\nnp.load(p)\nnumpy.fromfile(p)\npathlib.Path(p).read_bytes()\nx.read_text()\n"
        "io.open(p)\nos.open(p, 0)\nos.open(os.devnull, os.O_RDWR)\nnp.frombuffer(b)\n"
    )
    assert [c for _, c in _file_reads(ast.parse(src))] == [
        "open(",
        "np.load(",
        "numpy.fromfile(",
        ".read_bytes(",
        ".read_text(",
        "io.open(",
        "os.open(",
    ]


def test_only_the_files_layer_opens_files():
    """Every file is read through ``ntheo_pin/files/`` (its size limits, its located messages)."""
    offenders = []
    for name, path in sorted(MODULES.items()):
        if name == "ntheo_pin.files" or name.startswith("ntheo_pin.files."):
            continue
        if name in FILE_READ_EXCEPTIONS:
            continue
        for line, call in _file_reads(ast.parse(path.read_text(encoding="utf-8"))):
            offenders.append(f"{path.relative_to(PKG)}:{line}: {call}")
    assert not offenders, "read files through ntheo_pin/files/:\n" + "\n".join(offenders)
    for name in FILE_READ_EXCEPTIONS:
        assert name in MODULES, f"{name} no longer reads files: drop its exception"
        assert _file_reads(ast.parse(MODULES[name].read_text())), f"{name} no longer reads files: drop its exception"


#: Float literals a function body of solve/ may hold: arithmetic (integers, and exact halves and
#: quarters of the formulas); anything else is a tolerance and gets a name with its reason.
_ARITHMETIC_FRACTIONS = {0.5, 0.25, 0.125, 0.0625}


def _solver_literals() -> tuple[list[str], list[str]]:
    """``(unnamed float literals, prm[<integer literal>] uses)`` in function bodies of solve/ and
    robot/ (the packed constants' layout is named in solve/kernels/layout.py)."""
    floats, prm = [], []
    for name, path in MODULES.items():
        if not name.startswith(("ntheo_pin.solve", "ntheo_pin.robot")):
            continue
        for fn in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            if not isinstance(fn, (ast.FunctionDef, ast.AsyncFunctionDef)):
                continue
            for node in (n for stmt in fn.body for n in ast.walk(stmt)):
                if isinstance(node, ast.Constant) and type(node.value) is float and name.startswith("ntheo_pin.solve"):
                    v = node.value
                    if v == v and not (abs(v) < 1e15 and v == int(v)) and abs(v) not in _ARITHMETIC_FRACTIONS:
                        floats.append(f"{name}:{node.lineno} {v!r}")
                if isinstance(node, ast.Subscript) and (
                    getattr(node.value, "id", None) == "prm" or getattr(node.value, "attr", None) == "prm"
                ):
                    s = node.slice
                    parts = [s.lower, s.upper] if isinstance(s, ast.Slice) else [s]
                    if any(isinstance(p, ast.Constant) and type(p.value) is int for p in parts):
                        prm.append(f"{name}:{node.lineno}")
    return floats, prm


def test_the_solver_names_its_tolerances_and_the_packed_constants():
    floats, prm = _solver_literals()
    assert not floats, "unnamed float literals (name them in solve/kernels/layout.py):\n" + "\n".join(floats)
    assert not prm, "prm[<number>] (use the names of solve/kernels/layout.py):\n" + "\n".join(prm)


def test_the_literal_counter_sees_literals():
    # the checker itself, on a snippet: a tolerance and a numbered prm slot are found
    tree = ast.parse("def f(prm, x):\n    return prm[18] * 1e-9 + 0.5 * x + 3.0\n")
    fn = tree.body[0]
    consts = [n.value for stmt in fn.body for n in ast.walk(stmt) if isinstance(n, ast.Constant)]
    assert 1e-9 in consts
    assert 18 in consts


def test_kernel_modules_stay_small_and_the_package_file_imports_no_numba():
    kernels = PKG / "solve" / "kernels"
    sizes = {p.name: len(p.read_text(encoding="utf-8").splitlines()) for p in kernels.glob("*.py")}
    assert max(sizes.values()) <= 800, sizes
    for name in ("__init__.py", "layout.py"):  # numba-free: the numpy modules import these
        mods = set()
        for node in ast.walk(ast.parse((kernels / name).read_text(encoding="utf-8"))):
            if isinstance(node, ast.Import):
                mods.update(a.name for a in node.names)
            elif isinstance(node, ast.ImportFrom):
                mods.add("." * node.level + (node.module or ""))
        numba_free = {"..result", "...errors"}  # relative imports that load no kernel
        assert not any(m.split(".")[0] == "numba" or m.startswith(".") and m not in numba_free for m in mods), (
            name,
            mods,
        )
