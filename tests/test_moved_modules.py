"""The module paths before the layers became folders (issue 27) keep working for one release:
`c4drake._MOVED` maps each old name to its new module, which `import c4drake.<old>` returns."""

import importlib
from pathlib import Path

import pytest

import c4drake

OLD_NAMES = sorted(c4drake._MOVED)


@pytest.mark.parametrize("old", OLD_NAMES)
def test_old_path_is_the_new_module(old):
    module = importlib.import_module(f"c4drake.{old}")
    targets = c4drake._MOVED[old]
    if isinstance(targets, str):
        assert module is importlib.import_module(targets)
        return
    for target in targets:  # a split module: every public name of each half, the same object
        new = importlib.import_module(target)
        public = [n for n in vars(new) if not n.startswith("_")]
        assert public and all(getattr(module, n) is getattr(new, n) for n in public)


def test_old_imports_of_public_names():
    from c4drake.cables import ElasticCatenary
    from c4drake.model.catenary import ElasticCatenary as new
    from c4drake.printing import plan_print
    from c4drake.printing.planning import plan_print as new_plan_print
    from c4drake.statics import required_wrench, sagging_equilibrium
    from c4drake.tensions import TensionQP, get_method

    assert ElasticCatenary is new and plan_print is new_plan_print
    assert required_wrench is importlib.import_module("c4drake.model.wrench").required_wrench
    assert sagging_equilibrium is importlib.import_module("c4drake.model.sagging").sagging_equilibrium
    assert isinstance(get_method("qp"), TensionQP)


def test_no_file_at_an_old_path():
    package = Path(c4drake.__file__).parent
    assert not [n for n in OLD_NAMES if (package / f"{n}.py").exists()]
