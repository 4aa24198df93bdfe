"""Checks for user input: each returns the value as floats or raises one `InputError` whose
message names the field, the value and what is allowed ("field = value: must be …")."""

from __future__ import annotations

import numpy as np

from c4drake.errors import InputError


def _as_float(value) -> float:
    if isinstance(value, (bool, str)):
        return np.nan
    try:
        return float(value)
    except (TypeError, ValueError):
        return np.nan


def finite_number(value, field: str, unit: str, minimum=None, strict=False,
                  maximum=None) -> float:
    """`value` as a float; it must be finite, ≥ `minimum` (> with `strict`) and ≤ `maximum`."""
    number = _as_float(value)
    bad = not np.isfinite(number) or (minimum is not None and (
        number <= minimum if strict else number < minimum)) or (
        maximum is not None and number > maximum)
    if bad:
        allowed = "a finite number"
        if minimum is not None and maximum is not None:
            allowed += f" in {'(' if strict else '['}{minimum:g}, {maximum:g}]"
        elif minimum is not None:
            allowed += f" {'>' if strict else '≥'} {minimum:g}"
        elif maximum is not None:
            allowed += f" ≤ {maximum:g}"
        raise InputError(f"{field} = {value!r}: must be {allowed} ({unit})")
    return number


def positive_number(value, field: str, unit: str) -> float:
    """`value` as a float, or InputError unless it is a finite positive number."""
    number = _as_float(value)
    if not (np.isfinite(number) and number > 0.0):
        raise InputError(f"{field} = {value!r}: must be a positive number ({unit})")
    return number


def vector(value, field: str, size: int, unit: str, broadcast: bool = True,
           minimum=None) -> np.ndarray:
    """`value` as a float (size,) array: `size` finite numbers (or 1, repeated, if `broadcast`),
    each ≥ `minimum` if given."""
    try:
        v = np.asarray(value, dtype=float).reshape(-1)
    except (TypeError, ValueError):
        v = np.empty(0)
    if isinstance(value, bool) or (isinstance(value, (list, tuple)) and any(
            isinstance(x, bool) for x in value)):
        v = np.empty(0)
    if broadcast and v.size == 1 and size > 1:
        v = np.repeat(v, size)
    if v.shape != (size,) or not np.all(np.isfinite(v)) or (
            minimum is not None and np.any(v < minimum)):
        count = f"1 or {size}" if broadcast and size > 1 else f"{size}"
        bound = "" if minimum is None else f" ≥ {minimum:g}"
        raise InputError(f"{field} = {value!r}: must be {count} finite numbers{bound} ({unit})")
    return v


def vector3(value, field: str, unit: str = "m") -> np.ndarray:
    """`value` as a float (3,) array, or InputError unless it is three finite numbers."""
    return vector(value, field, 3, unit, broadcast=False)


def one_of(value, field: str, allowed) -> str:
    """`value` unless it is not among `allowed` (strings)."""
    if not isinstance(value, str) or value not in allowed:
        raise InputError(f"{field} = {value!r}: must be one of {', '.join(allowed)}")
    return value
