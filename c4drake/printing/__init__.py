"""Printing: G-code parsing (`gcode`), the print plan (`planning`: layers, clearance, cable
lengths) and time scaling of the toolpath (`time_scaling`)."""

import importlib


def __getattr__(name):
    # `c4drake.printing` was the planning module: its names stay reachable here for one release.
    try:
        return getattr(importlib.import_module("c4drake.printing.planning"), name)
    except AttributeError:
        raise AttributeError(f"module 'c4drake.printing' has no attribute {name!r}") from None
