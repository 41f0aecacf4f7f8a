"""The house rules, checked on the source of the whole package (tools/architecture.py reads it).

No import cycle (module- or function-level), no import up a layer (the core imports no format
and no viewer), no private name imported from another module, no function over 60 lines.
"""

from __future__ import annotations

import ast
import sys

from helpers import ROOT

sys.path.insert(0, str(ROOT / "tools"))
import architecture

GRAPH = architecture.import_graph()


def test_every_module_is_in_a_layer():
    for module in GRAPH:
        architecture.layer_of(module)  # raises for a module the picture would leave out


def test_no_import_cycle_in_the_package():
    assert architecture.cycles(GRAPH) == []


def test_no_module_imports_from_a_layer_above_its_own():
    assert architecture.upward_imports(GRAPH) == []


def test_the_core_imports_no_recording_library_and_no_viewer():
    core = [m for m in GRAPH if m != "psoviz" and architecture.layer_of(m) == 0]
    for module in core:
        text = architecture.modules()[module].read_text()
        for library in ("rerun", "mcap", "click", "matplotlib"):
            assert f"import {library}" not in text and f"from {library}" not in text, (module, library)


def test_no_private_name_is_imported_from_another_module():
    private = [f"{m} takes {t}.{n}" for m, targets in GRAPH.items() for t, names in targets.items()
               for n in names if n.startswith("_") and not n.startswith("__")]
    assert private == []


def test_no_function_is_longer_than_60_lines():
    long = [f"{path.relative_to(ROOT)}:{node.lineno} {node.name} ({node.end_lineno - node.lineno + 1} lines)"
            for path in architecture.modules().values() for node in ast.walk(ast.parse(path.read_text()))
            if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)) and node.end_lineno - node.lineno + 1 > 60]
    assert long == []


def test_the_graph_sees_function_level_and_package_imports():
    # cli imports the formats inside its commands, and psoviz.run the formats package from inside a function.
    assert "psoviz.formats" in GRAPH["psoviz.run"]
    assert "psoviz.scenario_yaml" in GRAPH["psoviz.cli"] or "psoviz.run" in GRAPH["psoviz.cli"]
    # importing psoviz.formats.rrd.blueprint from render runs psoviz/formats/__init__.py too
    assert any(t == "psoviz.formats" for t in GRAPH["psoviz.render.viewer"]) or not any(
        t.startswith("psoviz.formats.") for t in GRAPH["psoviz.render.viewer"])
