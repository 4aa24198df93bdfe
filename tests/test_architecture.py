"""The layers of the package (README, Architecture): what may import what, read from the source
of every module (module-level and function-level imports alike)."""

import ast
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parent.parent / "c4drake"

#: The model layer: pure maths, importing no system, study, scenario or command.
MODEL = {"errors", "validation", "statics", "rigid_body", "geometry", "catenary", "ropes",
         "cables",
         "control_law",
         "tensions", "allocation", "feasibility", "trajectories", "lumped_mass",
         "robots",
         "kinematics", "sensing", "gcode", "printing", "time_scaling",
         "lqr", "composite", "cascade"}
#: What each layer may import from c4drake (besides itself).
ALLOWED = {
    "model": MODEL,
    "systems": MODEL | {"systems"},
    "control": MODEL,
    "scenario": MODEL | {"control"},
}


def module_name(path: Path) -> str:
    return ".".join(path.relative_to(PACKAGE.parent).with_suffix("").parts).removesuffix(
        ".__init__")


def c4drake_imports(path: Path) -> set[str]:
    """The c4drake modules that `path` imports, as names below c4drake ("systems.cable_plant").
    The package uses absolute imports only (checked here)."""
    names = set()
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.Import):
            names.update(a.name for a in node.names)
        elif isinstance(node, ast.ImportFrom):
            assert node.level == 0, f"{path}: relative import of {node.module}"
            names.add(node.module)
            names.update(f"{node.module}.{a.name}" for a in node.names)
    return {n.removeprefix("c4drake.") for n in names if n.startswith("c4drake.")}


def top(name: str) -> str:
    return name.split(".")[0]


def layer(name: str):
    first = top(name)
    if first in MODEL:
        return "model"
    return first if first in ALLOWED else None


#: The modules with a rule; the layers above (builders, simulation, studies, paper, plots,
#: commands) may import every layer below them.
MODULES = sorted(p for p in PACKAGE.rglob("*.py")
                 if layer(module_name(p).removeprefix("c4drake.")) is not None)


def test_every_model_module_exists():
    assert {p.stem for p in PACKAGE.glob("*.py")} >= MODEL


@pytest.mark.parametrize("path", MODULES, ids=lambda p: module_name(p))
def test_imports_respect_the_layers(path):
    own = layer(module_name(path).removeprefix("c4drake."))
    allowed = ALLOWED[own]
    wrong = sorted(n for n in c4drake_imports(path) if top(n) not in allowed | {own})
    assert not wrong, f"{module_name(path)} ({own} layer) imports {wrong}"


def test_the_checker_sees_function_level_imports(tmp_path):
    late = tmp_path / "late.py"
    late.write_text("import numpy\n\ndef f():\n    from c4drake.systems import cable_plant\n")
    assert c4drake_imports(late) == {"systems", "systems.cable_plant"}
