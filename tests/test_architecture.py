"""The layers of the package (README, Architecture), read from the source of every module: a module
imports only from its own layer and the layers below it, module-level and function-level imports
alike; no two modules import each other, directly or round a loop; and c4drake modules are imported
at module level, except where a heavy optional package makes an import inside a function pay."""

import ast
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parent.parent / "c4drake"

#: The layers, bottom first; a module may import its own layer and those before it. A layer is
#: named by the folder (or module) its modules sit in; `PLACED` gives the modules that sit
#: elsewhere (the command line's entry point, the package's face).
LAYERS = ["errors", "validation", "io",            # ground: each imports only those before it
          "model", "control", "printing", "plots", "systems", "scenario", "build", "design",
          "run", "studies", "paper", "bench", "commands", "face"]
PLACED = {"cli": "commands", "": "face"}  # "" is c4drake/__init__.py, the package's face
RANK = {name: i for i, name in enumerate(LAYERS)}

#: Imports inside a function that stay there, with the reason: each loads a heavy optional
#: package (the visualiser's Meshcat, matplotlib's pyplot) only when it is used. (Dask is
#: imported late inside `studies.executors` itself.)
LATE_IMPORTS = {
    ("commands.simulate", "plots.simulation"): "matplotlib, only when plots are written",
    ("commands.workspace", "plots.workspace"): "matplotlib.pyplot, only when plots are written",
    ("run.print_simulation", "systems.visualizer"): "Meshcat, only with --meshcat/--html",
    ("build.closed_loop", "systems.visualizer"): "Meshcat, only with a visualizer",
}

#: Imports that break the rules, as (importer, imported) pairs: none.
PENDING = set()


def module_name(path: Path) -> str:
    return ".".join(path.relative_to(PACKAGE).with_suffix("").parts).removesuffix(
        "__init__").removesuffix(".")


MODULES = {module_name(p): p for p in sorted(PACKAGE.rglob("*.py"))}


def layer(name: str) -> str:
    for prefix in sorted(PLACED, key=len, reverse=True):
        if prefix and (name == prefix or name.startswith(prefix + ".")):
            return PLACED[prefix]
    return PLACED[name] if name in PLACED else name.split(".")[0]


def resolve(name: str) -> str:
    """The c4drake module that an imported name ("model.tensions.TensionQP") lives in."""
    while name and name not in MODULES:
        name = name.rpartition(".")[0]
    return name


def imports(path: Path):
    """(module, inside a function) for every c4drake module `path` imports. The package uses
    absolute imports only (checked here)."""
    found = set()

    def visit(node, late):
        for child in ast.iter_child_nodes(node):
            inner = late or isinstance(child, (ast.FunctionDef, ast.AsyncFunctionDef, ast.Lambda))
            names = []
            if isinstance(child, ast.Import):
                names = [a.name for a in child.names]
            elif isinstance(child, ast.ImportFrom):
                assert child.level == 0, f"{path}: relative import of {child.module}"
                names = [f"{child.module}.{a.name}" for a in child.names]
            for n in names:
                if n == "c4drake" or n.startswith("c4drake."):
                    found.add((resolve(n.removeprefix("c4drake").removeprefix(".")), inner))
            visit(child, inner)

    visit(ast.parse(path.read_text(), str(path)), False)
    return found


GRAPH = {name: imports(path) for name, path in MODULES.items()}


def test_every_module_has_a_layer():
    assert not sorted(n for n in MODULES if layer(n) not in RANK)


@pytest.mark.parametrize("name", sorted(MODULES), ids=lambda n: n or "c4drake")
def test_imports_respect_the_layers(name):
    own = RANK[layer(name)]
    wrong = sorted(m for m, _ in GRAPH[name]
                   if RANK[layer(m)] > own and (name, m) not in PENDING)
    assert not wrong, f"{name} ({layer(name)} layer) imports {wrong} from above"


@pytest.mark.parametrize("name", sorted(MODULES), ids=lambda n: n or "c4drake")
def test_c4drake_imports_are_at_module_level(name):
    late = sorted(m for m, inner in GRAPH[name]
                  if inner and (name, m) not in LATE_IMPORTS and (name, m) not in PENDING)
    assert not late, f"{name} imports {late} inside a function"


def loops(graph):
    """The strongly connected components with more than one module (Tarjan)."""
    index, low, stack, on, found = {}, {}, [], set(), []

    def strong(v):
        index[v] = low[v] = len(index)
        stack.append(v)
        on.add(v)
        for w in graph.get(v, ()):
            if w not in index:
                strong(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            component = set()
            while True:
                w = stack.pop()
                on.discard(w)
                component.add(w)
                if w == v:
                    break
            if len(component) > 1:
                found.append(sorted(component))

    for v in sorted(graph):
        if v not in index:
            strong(v)
    return found


def test_no_import_loops():
    graph = {name: {m for m, _ in edges if m != name and (name, m) not in PENDING}
             for name, edges in GRAPH.items()}
    assert loops(graph) == []


def test_the_checker_sees_loops_and_function_level_imports(tmp_path):
    late = tmp_path / "late.py"
    late.write_text("import numpy\n\ndef f():\n    from c4drake.systems import cable_plant\n")
    assert imports(late) == {("systems.cable_plant", True)}
    assert loops({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}) == [["a", "b", "c"]]
    assert layer("design.lqr_schedule") == "design" and layer("model.tensions.qp") == "model"
