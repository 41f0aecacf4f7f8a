"""The house rules of the package layout, checked on the source: no import cycle, short
functions in the core, no private name imported across packages, a light numpy-only core."""

from __future__ import annotations

import ast
import dataclasses
import subprocess
import sys
from pathlib import Path

import pytest

import psoviz
from psoviz.scenario import PSOSettings
from psoviz.scenario_yaml import parse_scenario

PACKAGE = Path(psoviz.__file__).resolve().parent
# The core's modules (the recording formats and rendering are checked by their own owners).
CORE = ["__init__.py", "cli.py", "errors.py", "events.py", "interrupts.py", "geometry.py", "grid.py", "planner.py", "pso.py", "reference.py",
        "run.py", "scenario.py", "scenario_yaml.py", "cost/__init__.py", "cost/base.py", "cost/cells.py",
        "cost/continuous.py"]


def module_name(path: Path) -> str:
    parts = path.relative_to(PACKAGE.parent).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def modules() -> dict[str, Path]:
    return {module_name(p): p for p in PACKAGE.rglob("*.py")}


def imports(path: Path, known: dict[str, Path]) -> list[tuple[str, list[str]]]:
    """(imported module, names taken from it) for every import in the file, at any depth."""
    name = module_name(path)
    package = name if path.name == "__init__.py" else name.rpartition(".")[0]
    found = []
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            found += [(alias.name, []) for alias in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = package
            for _ in range(node.level - 1):
                base = base.rpartition(".")[0]
            target = f"{base}.{node.module}" if node.level and node.module else (base if node.level else node.module)
            names = [alias.name for alias in node.names]
            found.append((target, names))
            found += [(f"{target}.{n}", []) for n in names if f"{target}.{n}" in known]
    return [(t, n) for t, n in found if t == "psoviz" or t.startswith("psoviz.")]


def graph() -> dict[str, set[str]]:
    known = modules()
    edges: dict[str, set[str]] = {m: set() for m in known}
    for module, path in known.items():
        for target, _ in imports(path, known):
            while target not in known and "." in target:
                target = target.rpartition(".")[0]
            # Importing psoviz.a.b runs psoviz/a/__init__.py too (the root's is lazy: left out).
            parts = target.split(".")
            for depth in range(2, len(parts) + 1):
                parent = ".".join(parts[:depth])
                # (a module's own packages are initialized before it: no edge back to them)
                if parent in known and parent != module and not module.startswith(parent + "."):
                    edges[module].add(parent)
    return edges


def test_no_module_of_the_core_imports_itself_round_a_cycle() -> None:
    # psoviz.diff <-> psoviz.record.*_diff is the recording formats' own cycle, left to them.
    core = {module_name(PACKAGE / relative) for relative in CORE}
    edges = graph()
    cycles = []
    for start in edges:
        stack, seen = [(start, [start])], set()
        while stack:
            node, trail = stack.pop()
            for nxt in edges[node]:
                if nxt == start and core & set(trail):
                    cycles.append(" -> ".join(trail + [start]))
                elif nxt not in seen:
                    seen.add(nxt)
                    stack.append((nxt, trail + [nxt]))
    assert not cycles, cycles


def test_the_import_graph_sees_function_level_and_package_imports() -> None:
    # the cycle check can fail: these are the edges a cycle would be made of
    edges = graph()
    assert "psoviz.cost.base" in edges["psoviz.cost.continuous"]  # from .base import CostTerms
    assert "psoviz.cost" in edges["psoviz.planner"]  # from .cost import make_cost
    assert "psoviz.scenario_yaml" in edges["psoviz.cli"]  # inside a command function


@pytest.mark.parametrize("relative", CORE)
def test_no_function_of_the_core_is_longer_than_60_lines(relative: str) -> None:
    tree = ast.parse((PACKAGE / relative).read_text())
    long = [(node.name, node.end_lineno - node.lineno + 1) for node in ast.walk(tree)
            if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)) and node.end_lineno - node.lineno + 1 > 60]
    assert not long, long


def test_no_private_name_is_imported_across_packages() -> None:
    known = modules()
    crossing = []
    for module, path in known.items():
        package = module if path.name == "__init__.py" else module.rpartition(".")[0]
        for target, names in imports(path, known):
            source = target if known.get(target, Path()).name == "__init__.py" else target.rpartition(".")[0]
            private = [n for n in names if n.startswith("_") and n != "__version__"]
            if private and source != package:
                crossing.append((module, target, private))
    assert not crossing, crossing


def test_importing_the_core_loads_neither_yaml_nor_scipy() -> None:
    code = "import psoviz.pso, sys; assert 'yaml' not in sys.modules and 'scipy' not in sys.modules, sorted(sys.modules)"
    subprocess.run([sys.executable, "-c", code], check=True, capture_output=True, timeout=60)


def test_every_public_name_of_the_package_still_resolves() -> None:
    for name in psoviz.__all__:
        assert getattr(psoviz, name) is not None, name
    with pytest.raises(AttributeError):
        psoviz.no_such_name  # noqa: B018


def test_every_pso_setting_is_a_yaml_key_with_its_default_and_parser() -> None:
    keys = {f.metadata.get("key", f.name) for f in dataclasses.fields(PSOSettings)}
    assert len(keys) == len(dataclasses.fields(PSOSettings)) - 1  # inertia: {start, end} fills two fields
    assert all("parse" in f.metadata for f in dataclasses.fields(PSOSettings))
    data = {"name": "k", "grid": 10, "start": [0.5, 0.5], "goal": [9.5, 9.5], "pso": {}}
    assert parse_scenario(data).pso == PSOSettings()


def test_the_submodules_are_attributes_of_the_package_as_before() -> None:
    code = "import psoviz; assert psoviz.planner.versions()['psoviz'] and psoviz.cost.make_cost and psoviz.pso.step"
    subprocess.run([sys.executable, "-c", code], check=True, capture_output=True, timeout=60)
