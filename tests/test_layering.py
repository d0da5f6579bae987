"""The package's imports run downward, in the order DESIGN.md §2b gives, and form no cycle.

Each module's imports are read from its source (module level and inside functions alike), so
the test needs no import side effects. The one kind of upward import allowed is a lazy one
(inside a function) of the domain registry, `hierarl.domains` itself: plain data that imports
no domain until asked, which the planner's declared mode and the Gymnasium adapter consult (as
Gymnasium resolves entry points).
"""

from __future__ import annotations

import ast
import subprocess
import sys
from pathlib import Path

import networkx as nx
import pytest

import hierarl

ROOT = Path(hierarl.__file__).parent

LAYERS = {"errors": 0, "_transient": 0, "_numba": 0, "_bitgen": 0, "extras": 1, "state": 1, "approximators": 1, "worlds": 2, "agent": 3,
          "activities": 4, "planner": 5, "shaping": 5, "domains": 6, "examples": 7,
          "baselines": 7, "experiments": 8, "checks": 9, "cli": 9}
"""Rank of each top-level part: a module imports parts of its own rank or below."""


def _modules() -> dict[str, Path]:
    found = {}
    for path in ROOT.rglob("*.py"):
        parts = list(path.relative_to(ROOT.parent).with_suffix("").parts)
        if parts[-1] == "__init__":
            parts.pop()
        found[".".join(parts)] = path
    return found


def _imports(path: Path, module: str) -> list[tuple[str, bool]]:
    """(imported hierarl module, imported lazily inside a function) for each import."""
    tree = ast.parse(path.read_text())
    lazy_nodes = {id(n) for f in ast.walk(tree) if isinstance(f, (ast.FunctionDef,
                                                                   ast.AsyncFunctionDef))
                  for n in ast.walk(f)}
    typing_only = {id(n) for node in ast.walk(tree) if isinstance(node, ast.If)
                   and "TYPE_CHECKING" in ast.unparse(node.test) for n in ast.walk(node)}
    found = []
    for node in ast.walk(tree):
        if id(node) in typing_only:
            continue
        if isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            names = [node.module]
        elif isinstance(node, ast.Import):
            names = [a.name for a in node.names]
        else:
            continue
        found += [(n, id(node) in lazy_nodes) for n in names if n.split(".")[0] == "hierarl"]
    return found


def _part(module: str) -> str | None:
    parts = module.split(".")
    return parts[1] if len(parts) > 1 else None


def test_every_part_of_the_package_has_a_rank():
    parts = {_part(module) for module in _modules()} - {None}
    assert parts <= set(LAYERS), f"rank {sorted(parts - set(LAYERS))} in LAYERS"


def test_imports_run_downward():
    wrong = []
    for module, path in _modules().items():
        own = _part(module)
        if own is None:  # hierarl/__init__.py: the lazy public face, above everything
            continue
        for imported, lazy in _imports(path, module):
            other = _part(imported)
            if other is None or other == own:
                continue
            if lazy and imported == "hierarl.domains":
                continue
            if LAYERS.get(other, 99) > LAYERS.get(own, 99):
                wrong.append(f"{module} imports {imported}" + (" (lazily)" if lazy else ""))
    assert not wrong, "upward imports:\n" + "\n".join(sorted(wrong))


def test_nothing_outside_experiments_and_the_cli_imports_from_experiments():
    importers = {module for module, path in _modules().items()
                 if _part(module) not in (None, "experiments", "cli", "checks")
                 for imported, _ in _imports(path, module)
                 if _part(imported) in ("experiments", "cli")}
    assert not importers, sorted(importers)


def test_module_level_imports_form_no_cycle():
    graph = nx.DiGraph()
    modules = _modules()
    for module, path in modules.items():
        for imported, lazy in _imports(path, module):
            if not lazy:
                # `from a.b import c` may name a module a.b.c; the edge goes to what exists
                target = imported if imported in modules else imported.rsplit(".", 1)[0]
                if target != module and target in modules:
                    graph.add_edge(module, target)
    packages = {m for m, p in modules.items() if p.name == "__init__.py"}
    # a package importing its own submodules is how packages re-export; not a cycle of design
    graph.remove_edges_from([(a, b) for a, b in list(graph.edges) if a in packages
                             and b.startswith(a + ".")])
    cycles = list(nx.simple_cycles(graph))
    assert not cycles, cycles[:5]


@pytest.mark.parametrize("code", ["import hierarl",
                                  "import hierarl.cli",
                                  "import sys; sys.argv = ['hierarl', '--help']\n"
                                  "from hierarl.cli import main\n"
                                  "try: main()\nexcept SystemExit: pass"],
                         ids=["import hierarl", "import hierarl.cli", "hierarl --help"])
def test_start_up_loads_nothing_heavy(code):
    """`import hierarl` and `hierarl --help` must not pay for what only running needs (their
    wall time is measured in benchmarks/bench_import.py), nor switch matplotlib's backend."""
    heavy = ("sklearn", "matplotlib", "scipy", "gymnasium", "pymunk", "torch", "numpy",
             "pydantic", "joblib", "networkx")
    probe = (f"{code}\nimport sys\n"
             f"print(sorted({{m.split('.')[0] for m in sys.modules}} & {set(heavy)!r}))")
    out = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True,
                         check=True).stdout
    assert out.strip().splitlines()[-1] == "[]"
