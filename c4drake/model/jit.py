"""Compiled kernels for the hot model maths: numba's `njit` with its on-disk cache (`cache=True`,
in `__pycache__` or `NUMBA_CACHE_DIR`), so a later run pays no compile.

The numpy code beside each kernel stays the reference and the AutoDiffXd path (a JIT takes floats
only); the tests compare kernel and reference. `C4DRAKE_JIT=0` in the environment (read at import)
runs the reference everywhere, e.g. to check a whole run against it. Without numba installed the
reference runs too (`ENABLED` is False)."""

from __future__ import annotations

import os

try:
    import numba
except ImportError:  # numba is a declared dependency; the reference path still works without it
    numba = None

#: True when the compiled kernels are used (numba importable and C4DRAKE_JIT not "0").
ENABLED = numba is not None and os.environ.get("C4DRAKE_JIT", "1").strip() != "0"


def njit(function=None, **options):
    """`numba.njit(cache=True, …)`, or the function itself when numba is missing (callers check
    `ENABLED` and take the numpy reference path then)."""
    options.setdefault("cache", True)

    def wrap(f):
        return numba.njit(**options)(f) if numba is not None else f

    return wrap(function) if function is not None else wrap
