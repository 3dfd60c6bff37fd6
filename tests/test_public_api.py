"""The public API as type checkers see it: the TYPE_CHECKING imports of ``ntheo_pin/__init__.py``
name the same homes as the lazy table that imports them at run time."""

import ast
from pathlib import Path

import ntheo_pin

INIT = Path(ntheo_pin.__file__)


def _type_checking_imports() -> dict[str, str]:
    tree = ast.parse(INIT.read_text())
    found: dict[str, str] = {}
    for node in tree.body:
        if isinstance(node, ast.If) and ast.unparse(node.test) == "TYPE_CHECKING":
            for imp in node.body:
                if isinstance(imp, ast.AnnAssign):  # __version__: str (read on first use)
                    continue
                assert isinstance(imp, ast.ImportFrom)
                assert imp.level == 1
                for alias in imp.names:
                    assert alias.asname == alias.name, f"{alias.name} is not re-exported as itself"
                    found[alias.name] = imp.module
    return found


def test_type_checkers_see_every_public_name_from_its_home():
    assert _type_checking_imports() == ntheo_pin._HOMES


def test_every_public_name_resolves_to_the_object_of_its_home():
    import importlib

    for name, home in ntheo_pin._HOMES.items():
        module = importlib.import_module(f"ntheo_pin.{home}")
        assert getattr(ntheo_pin, name) is getattr(module, name)
