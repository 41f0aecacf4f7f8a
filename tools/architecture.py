"""psoviz's import graph, its layers, and the picture in docs/architecture.md.

    python tools/architecture.py            # redraws docs/architecture.png

The graph is read from the source (every import, at any depth in a module), so the picture
and the rule it shows cannot drift from the code: tests/test_architecture.py checks the same
graph for cycles and for imports that go up a layer.
"""

from __future__ import annotations

import ast
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
PACKAGE = ROOT / "psoviz"

# Bottom to top: a module may import its own layer and the ones below, never one above.
LAYERS: list[tuple[str, tuple[str, ...]]] = [
    ("core", ("errors", "events", "interrupts", "text", "untrusted", "budget", "validation", "scenario",
              "scenario_yaml", "geometry", "grid", "cost", "visibility", "_numba_support", "_visibility_numba",
              "reference", "_pso_numba", "refinement", "pso", "optimizers", "planner", "_version")),
    ("formats", ("outputs", "rerun_binary", "formats")),
    ("viewer", ("children", "render")),
    ("workflows", ("run", "resumption", "sweep", "gallery", "testing", "pytest_plugin", "notebook", "user_states",
                   "recording", "comparison")),
    ("command line", ("cli", "launch", "__main__")),
]


def module_name(path: Path) -> str:
    parts = path.relative_to(ROOT).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def modules() -> dict[str, Path]:
    return {module_name(p): p for p in sorted(PACKAGE.rglob("*.py"))}


def _targets(path: Path, module: str) -> list[tuple[str, list[str]]]:
    package = module if path.name == "__init__.py" else module.rpartition(".")[0]
    found: list[tuple[str, list[str]]] = []
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            found += [(alias.name, []) for alias in node.names]
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package
                for _ in range(node.level - 1):
                    base = base.rpartition(".")[0]
                target = f"{base}.{node.module}" if node.module else base
            else:
                target = node.module or ""
            found.append((target, [alias.name for alias in node.names]))
    return found


def import_graph() -> dict[str, dict[str, list[str]]]:
    """module -> {imported psoviz module: names taken from it}, submodules resolved."""
    known = modules()
    graph: dict[str, dict[str, list[str]]] = {m: {} for m in known}
    for module, path in known.items():
        for target, names in _targets(path, module):
            if not (target == "psoviz" or target.startswith("psoviz.")):
                continue
            pairs = [(f"{target}.{n}", []) if f"{target}.{n}" in known else (target, [n]) for n in names] or [(target, [])]
            for imported, taken in pairs:
                while imported not in known and "." in imported:
                    imported = imported.rpartition(".")[0]
                if imported != module:
                    graph[module].setdefault(imported, []).extend(taken)
                # Importing psoviz.a.b runs psoviz/a/__init__.py first (the root's is lazy: left out;
                # the importer's own packages are initialized before it: no edge back to them).
                parts = imported.split(".")
                for depth in range(2, len(parts)):
                    parent = ".".join(parts[:depth])
                    if parent in known and not module.startswith(parent + ".") and parent != module:
                        graph[module].setdefault(parent, [])
    return graph


def layer_of(module: str) -> int:
    first = module.split(".")[1] if "." in module else module
    for index, (_, members) in enumerate(LAYERS):
        if first in members:
            return index
    if module == "psoviz":  # the package's lazy front door names everything
        return len(LAYERS)
    raise LookupError(f"{module} is in no layer of tools/architecture.py")


def upward_imports(graph: dict[str, dict[str, list[str]]]) -> list[str]:
    return [f"{m} ({LAYERS[layer_of(m)][0]}) imports {t} ({LAYERS[layer_of(t)][0]})"
            for m, targets in graph.items() for t in targets
            if t != "psoviz" and layer_of(m) < len(LAYERS) and layer_of(t) > layer_of(m)]


def cycles(graph: dict[str, dict[str, list[str]]]) -> list[list[str]]:
    """Every elementary cycle found from each module (a few dozen modules: a DFS is enough)."""
    found: list[list[str]] = []
    for start in graph:
        stack = [(start, [start])]
        while stack:
            node, trail = stack.pop()
            for nxt in graph.get(node, {}):
                if nxt == start:
                    found.append(trail + [start])
                elif nxt not in trail and nxt > start:  # each cycle once, from its smallest module
                    stack.append((nxt, trail + [nxt]))
    return found


def draw(out: Path) -> None:
    """One box per layer listing its modules; an arrow per pair of layers with imports between them."""
    import textwrap

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.patches import FancyBboxPatch

    graph = import_graph()
    members: dict[int, set[str]] = {}
    for module in graph:
        if module != "psoviz":
            top = module.split(".")[1]
            members.setdefault(layer_of(module), set()).add(f"{top}/" if module.count(".") > 1 or
                                                            (PACKAGE / top).is_dir() else top)
    edges: dict[tuple[int, int], int] = {}
    for module, targets in graph.items():
        for target in targets:
            if module != "psoviz" and target != "psoviz" and layer_of(module) != layer_of(target):
                key = (layer_of(module), layer_of(target))
                edges[key] = edges.get(key, 0) + 1
    fig, ax = plt.subplots(figsize=(11, 8))
    ax.set_axis_off()
    height, gap = 1.0, 0.7
    centre = {}
    for layer, (title, order) in enumerate(LAYERS):
        y = layer * (height + gap)
        centre[layer] = y + height / 2
        ax.add_patch(FancyBboxPatch((0, y), 10, height, boxstyle="round,pad=0.05",
                                    fc="#e8f0fb" if layer == 0 else "#f3f3f3", ec="#556"))
        names = sorted(members.get(layer, ()), key=lambda n: order.index(n.rstrip("/")))
        ax.text(0.2, y + height - 0.22, title, fontsize=12, weight="bold", va="center")
        ax.text(0.2, y + 0.35, textwrap.fill("  ".join(names), 95), fontsize=9, va="center", family="monospace")
    for (a, b), count in sorted(edges.items()):
        x = 10.4 + 0.45 * (a - b - 1) + 0.12 * a
        ax.annotate("", xy=(x, centre[b] + 0.2), xytext=(x, centre[a] - 0.2),
                    arrowprops={"arrowstyle": "->", "color": "#4a6fa5", "lw": 1.2})
        ax.text(x + 0.05, (centre[a] + centre[b]) / 2, str(count), fontsize=7, color="#4a6fa5")
    ax.set_xlim(-0.2, 13.2)
    ax.set_ylim(-0.3, len(LAYERS) * (height + gap))
    ax.set_title("psoviz's layers: arrows point at what is imported (with how many imports); none points up",
                 fontsize=11)
    fig.tight_layout()
    fig.savefig(out, dpi=110)
    plt.close(fig)


if __name__ == "__main__":
    target = Path(sys.argv[1]) if len(sys.argv) > 1 else ROOT / "docs" / "architecture.png"
    problems = upward_imports(import_graph())
    if problems:
        print("\n".join(problems), file=sys.stderr)
    draw(target)
    print(target)
