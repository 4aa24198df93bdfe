"""`c4drake.systems._templates`: the template scope pydrake would find, without the stack walk."""

import inspect

from pydrake.common import cpp_template

from c4drake.systems import _templates
from c4drake.systems.cable_plant import CablePlant_


def _reference(frame=2):
    """pydrake 1.51's `_get_module_from_stack`."""
    return inspect.getmodule(inspect.stack()[frame][0])


def _ask(finder):
    """A template's constructor calls the finder from the function that defines the
    template: this is that function."""
    return finder()


def test_the_module_found_is_the_one_inspect_finds():
    assert _ask(_templates.module_of_caller) is _ask(_reference)
    assert _ask(_templates.module_of_caller).__name__ == __name__


def test_pydrake_uses_it_and_the_systems_keep_their_modules():
    assert cpp_template._get_module_from_stack is _templates.module_of_caller
    assert CablePlant_.get_module_name() == "c4drake.systems.cable_plant"
    assert CablePlant_[float].__module__ == "c4drake.systems.cable_plant"
