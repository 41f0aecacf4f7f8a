"""psoviz.formats: one suffix table for info, diff, view and render; one layout rule for the package."""

from __future__ import annotations

import ast
import collections
from pathlib import Path

import pytest
from click.testing import CliRunner

from psoviz.cli import main
from psoviz.formats import FORMATS, format_of
from psoviz.formats.info import recording_info
from psoviz.formats.mcap.reader import mcap_info
from psoviz.formats.rrd.reader import rrd_info

from helpers import ROOT, SCENARIOS

PACKAGE = ROOT / "psoviz"


def invoke(*args):
    return CliRunner().invoke(main, [str(a) for a in args])


@pytest.fixture(scope="module")
def recordings(tmp_path_factory) -> dict[str, Path]:
    out = tmp_path_factory.mktemp("formats")
    done = invoke("run", SCENARIOS / "one_obstacle.yaml", "--particles", "10", "--iterations", "6", "--out", out, "-q")
    assert done.exit_code == 0, done.output
    return {suffix: out / f"one_obstacle{suffix}" for suffix in FORMATS}


def test_every_format_psoviz_writes_is_in_the_table_and_nothing_else_is(recordings):
    assert sorted(FORMATS) == [".mcap", ".rrd"]
    assert format_of(Path("RUN.MCAP")).name == "mcap"
    with pytest.raises(Exception, match=r"x\.txt: expected a \.mcap or \.rrd recording"):
        format_of(Path("x.txt"))


def test_both_readers_and_info_use_one_set_of_keys_for_a_recordings_file_and_size(recordings):
    for suffix, path in recordings.items():
        raw = mcap_info(path) if suffix == ".mcap" else rrd_info(path)
        facts = recording_info(path)
        assert (raw["file"], raw["bytes"]) == (facts["file"], facts["bytes"]) == (str(path), path.stat().st_size)


def test_render_refuses_an_mcap_in_one_line_naming_it(recordings, tmp_path):
    done = invoke("render", recordings[".mcap"], "--out", tmp_path)
    assert done.exit_code == 2, done.output
    assert done.stderr.count("\n") == 1 and "one_obstacle.mcap" in done.stderr and "render draws .rrd" in done.stderr
    assert list(tmp_path.iterdir()) == []


def test_view_refuses_a_file_that_is_no_recording_format(tmp_path):
    other = tmp_path / "notes.txt"
    other.write_text("not a recording")
    done = invoke("view", other, "--web")
    assert done.exit_code == 2, done.output
    assert done.stderr == f"psoviz: error: {other}: expected a .mcap or .rrd recording\n"


# --- the package's layout ------------------------------------------------------------------


def _modules() -> dict[str, Path]:
    found = {}
    for path in PACKAGE.rglob("*.py"):
        parts = list(path.relative_to(ROOT).with_suffix("").parts)
        found[".".join(parts[:-1] if parts[-1] == "__init__" else parts)] = path
    return found


def _imports(name: str, path: Path, modules: dict[str, Path]) -> list[tuple[str, str]]:
    """(module imported, name imported) of every psoviz import in ``path``, at any level."""
    package = name if path.name == "__init__.py" else name.rsplit(".", 1)[0]
    found = []
    for node in ast.walk(ast.parse(path.read_text())):
        if not isinstance(node, ast.ImportFrom):
            continue
        base = package.split(".")[: len(package.split(".")) - node.level + 1] if node.level else []
        target = ".".join(base + ([node.module] if node.module else [])) if node.level else node.module or ""
        for alias in node.names:
            submodule = f"{target}.{alias.name}"
            found.append((submodule, "") if submodule in modules else (target, alias.name))
    return [(m, n) for m, n in found if m in modules]


def test_no_module_imports_a_private_name_from_another():
    modules = _modules()
    private = [(name, f"{m}.{n}") for name, path in modules.items() for m, n in _imports(name, path, modules)
               if n.startswith("_") and not n.startswith("__")]
    assert private == []


def test_the_recording_modules_import_no_cycle():
    modules = _modules()
    graph = collections.defaultdict(set)
    for name, path in modules.items():
        for target, _ in _imports(name, path, modules):
            if not name.startswith(target + "."):  # a package's own __init__ runs first: not an edge back
                graph[name].add(target)
    # The optimizer core (cost <-> cells) is outside this rule: its layout is its own.
    core = {f"psoviz.{m}" for m in ("pso", "cost", "cells", "geometry", "reference", "scenario", "planner")}

    def reaches(start: str, goal: str, seen: set[str]) -> bool:
        for nxt in graph[start]:
            if nxt == goal or (nxt not in seen and (seen.add(nxt) or reaches(nxt, goal, seen))):
                return True
        return False

    cyclic = [name for name in modules if name not in core and reaches(name, name, set())]
    assert cyclic == []


def test_no_function_in_the_recording_formats_runs_over_60_lines():
    long = []
    for path in [*(PACKAGE / "formats").rglob("*.py"), PACKAGE / "outputs.py"]:
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)) and node.end_lineno - node.lineno >= 60:
                long.append(f"{path.relative_to(ROOT)}:{node.lineno} {node.name}")
    assert long == []
