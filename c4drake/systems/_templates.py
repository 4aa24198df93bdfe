"""pydrake's template scope without `inspect.stack()`.

`pydrake.common.cpp_template` finds the module that defines a template (`TemplateSystem.define`,
and the `TemplateMethod` made for each instantiation's `__init__`) with
`inspect.getmodule(inspect.stack()[frame][0])`. `inspect.stack()` reads the source lines of every
frame on the stack, so the ~50 templates of c4drake's systems cost about a second of CPU in every
process that imports them (each command, each pool worker) — measured 1.7 s → 0.7 s for
`import c4drake.build` on the project's machine. `module_of_caller` returns the same module from the
frame's globals, and `install` puts it in pydrake's place once."""

from __future__ import annotations

import sys

from pydrake.common import cpp_template


def module_of_caller(frame: int = 2):
    """The module of the frame `frame` levels up from this function's own (`frame` = 2: the
    caller of the function that called this), as pydrake's `_get_module_from_stack`."""
    return sys.modules.get(sys._getframe(frame).f_globals.get("__name__"))


def install() -> None:
    """Replace `cpp_template._get_module_from_stack` by `module_of_caller` (idempotent)."""
    cpp_template._get_module_from_stack = module_of_caller


install()
