"""Compiled kernels for the hot model maths: numba's `njit` with its on-disk cache (`cache=True`),
so a later run pays no compile. The cache lives in `kernel_cache_dir()`: numba keys a kernel's
cached machine code by its own file's time stamp, not by the kernels it calls from other files, so
a changed callee (an edit, an upgrade) would leave its callers' stale code in use; the folder is
therefore named by a hash of every source file that compiles kernels.

The numpy code beside each kernel stays the reference and the AutoDiffXd path (a JIT takes floats
only); the tests compare kernel and reference. `C4DRAKE_JIT=0` in the environment (read at import)
runs the reference everywhere, e.g. to check a whole run against it. Without numba installed the
reference runs too (`ENABLED` is False)."""

from __future__ import annotations

import hashlib
import os
from pathlib import Path

try:
    import numba
except ImportError:  # numba is a declared dependency; the reference path still works without it
    numba = None

#: True when the compiled kernels are used (numba importable and C4DRAKE_JIT not "0").
ENABLED = numba is not None and os.environ.get("C4DRAKE_JIT", "1").strip() != "0"

#: The package whose kernel sources name the cache folder.
PACKAGE = Path(__file__).resolve().parents[1]


def kernels_digest(package: Path = PACKAGE) -> str:
    """A hash of the name and text of every `.py` file under `package` that mentions `njit`."""
    digest = hashlib.sha256()
    for path in sorted(package.rglob("*.py")):
        text = path.read_bytes()
        if b"njit" in text:
            digest.update(str(path.relative_to(package)).encode() + b"\0" + text + b"\0")
    return digest.hexdigest()[:16]


def kernel_cache_dir(package: Path = PACKAGE) -> Path:
    """The compiled kernels' cache: under `NUMBA_CACHE_DIR` if set, else the user's cache
    (`XDG_CACHE_HOME` or ~/.cache)/c4drake, a folder per numba version and `kernels_digest`."""
    base = os.environ.get("NUMBA_CACHE_DIR") or Path(
        os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache") / "c4drake"
    version = numba.__version__ if numba is not None else "none"
    return Path(base) / f"numba-{version}-{kernels_digest(package)}"


#: This process's kernel cache (`kernel_cache_dir` at import).
CACHE_DIR = kernel_cache_dir()
if numba is not None:
    numba.config.CACHE_DIR = str(CACHE_DIR)


def njit(function=None, **options):
    """`numba.njit(cache=True, …)`, or the function itself when numba is missing (callers check
    `ENABLED` and take the numpy reference path then)."""
    options.setdefault("cache", True)

    def wrap(f):
        return numba.njit(**options)(f) if numba is not None else f

    return wrap(function) if function is not None else wrap
