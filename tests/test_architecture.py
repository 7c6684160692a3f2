"""The package's layout holds: imports run down the stages, no room is too big, no name is borrowed.

The floors, lowest first (README, "How it works"):

    0  errors, memo, progress, ragged  ground helpers
    1  schema/                         tokens, rules, plugin registration
    2  mesh/                           USD mesh → triangle mesh and its primvars
    3  field/                          DEC operators, Equation 1, Whitney interpolation
    4  groom/                          roots, hair types, hair shapes (numpy only)
    5  io/                             hair prims, guides, layers, maps
    6  validation/                     the publish-hook checks
    7  pipeline/                       the orchestration of the stages
    8  authoring/, tools/              the user-facing authoring API, the console tools
    9  cli, the package's __init__

A module may import its own floor and any floor below it, never one above, lazily or not: the
tests walk every import statement of the source with ``ast``, function bodies included.
"""

from __future__ import annotations

import ast
import subprocess
import sys
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parent.parent / "usd_hairfield"
FLOORS = {"errors": 0, "memo": 0, "progress": 0, "ragged": 0, "schema": 1, "mesh": 2, "field": 3, "groom": 4,
          "io": 5, "validation": 6, "pipeline": 7, "authoring": 8, "tools": 8, "cli": 9, "__init__": 9}
#: Stages that work on plain arrays: they never load USD or OpenImageIO (STYLE.md, "The house").
ARRAY_STAGES = ("field", "groom")
MAX_LINES = 400


def _modules() -> dict[str, Path]:
    """Dotted name below the package (``field.solve``, ``__init__``) → file."""
    names = {}
    for path in sorted(PACKAGE.rglob("*.py")):
        parts = list(path.relative_to(PACKAGE).with_suffix("").parts)
        if parts[-1] == "__init__" and len(parts) > 1:
            parts.pop()
        names[".".join(parts)] = path
    return names


def _imports(name: str, path: Path) -> list[tuple[int, str]]:
    """``(line, absolute dotted name)`` of every import in the file, relative ones resolved."""
    package = name.split(".") if path.name == "__init__.py" and name != "__init__" else name.split(".")[:-1]
    found = []
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.Import):
            found += [(node.lineno, alias.name) for alias in node.names]
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package[:len(package) - node.level + 1]
                target = ".".join(["usd_hairfield", *base, *([node.module] if node.module else [])])
                if node.module is None:  # ``from . import tokens``: each name may be a module
                    found += [(node.lineno, f"{target}.{alias.name}") for alias in node.names]
                    continue
                found.append((node.lineno, target))
            else:
                found.append((node.lineno, node.module))
    return found


def _floor(dotted: str) -> int | None:
    """The floor of a module of the package (``usd_hairfield.field.solve`` → 3), None outside it."""
    parts = dotted.split(".")
    if parts[0] != "usd_hairfield":
        return None
    return FLOORS["__init__"] if len(parts) == 1 else FLOORS[parts[1]]


def test_every_module_has_a_floor():
    assert {name.split(".")[0] for name in _modules()} <= set(FLOORS)


def test_imports_run_down_the_floors():
    upward = []
    for name, path in _modules().items():
        own = FLOORS[name.split(".")[0]]
        for line, target in _imports(name, path):
            floor = _floor(target)
            if floor is not None and floor > own:
                upward.append(f"{path.relative_to(PACKAGE.parent)}:{line} imports {target} "
                              f"(floor {floor} above {own})")
    assert upward == []


def test_floors_below_the_top_do_not_import_each_other_sideways():
    """Rooms on one floor are independent: authoring and tools share floor 8 but not code."""
    sideways = [f"{name} imports {target}" for name, path in _modules().items()
                for _, target in _imports(name, path)
                if name.split(".")[0] in ("authoring", "tools") and _floor(target) == 8
                and target.split(".")[1] != name.split(".")[0]]
    assert sideways == []


@pytest.mark.parametrize("stage", ARRAY_STAGES)
def test_array_stages_never_load_usd_or_openimageio(stage):
    loads = [f"{name}:{line} {target}" for name, path in _modules().items() if name.split(".")[0] == stage
             for line, target in _imports(name, path) if target.split(".")[0] in ("pxr", "OpenImageIO")]
    assert loads == []


def test_no_module_exceeds_the_size_of_one_job():
    long = {name: n for name, path in _modules().items()
            if (n := len(path.read_text().splitlines())) > MAX_LINES}
    assert long == {}


def _preloaded_modules() -> set[str]:
    """Modules the interpreter has loaded before any user code runs (``io``, ``os``, …): a file of
    that name can never be imported in their place."""
    out = subprocess.run([sys.executable, "-I", "-c", "import sys; print(' '.join(sys.modules))"],
                         capture_output=True, text=True, check=True).stdout
    return set(out.split())


def test_no_module_shadows_the_standard_library():
    """Run from inside the package folder, a module named like a standard one (``inspect.py``) is
    imported instead of it and breaks numpy and pxr. ``io/`` (the output stage, named so by the
    layout) cannot: ``io`` is loaded by the interpreter itself before any path is searched."""
    borrowed = {path.stem if path.is_file() else path.name for path in PACKAGE.rglob("*")
                if path.suffix == ".py" or (path.is_dir() and path.name != "__pycache__")}
    assert sorted((borrowed & set(sys.stdlib_module_names)) - _preloaded_modules()) == []


def test_python_runs_from_inside_the_package_folder():
    run = subprocess.run([sys.executable, "-c", "import numpy, scipy.sparse; from pxr import Usd"],
                         cwd=PACKAGE, capture_output=True, text=True)
    assert run.returncode == 0, run.stderr[-2000:]
