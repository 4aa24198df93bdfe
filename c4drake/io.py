"""Writing results safely.

- Each file atomically: a temporary file in the same folder, then a rename (`atomic_path`).
- A destination checked before the run (`check_destination`) and locked against a second run
  writing there at the same time (`locked`).
- A command's output folder written as one set (`OutputFolder`): into a hidden staging folder
  beside it, renamed into place at the end, so that a reader sees the previous set or the new
  one, never a mix of the two.
- SIGINT (Ctrl-C) and SIGTERM held off while results are computed and written
  (`held_interrupts`): the code checks `pending_interrupt()` where stopping is safe.
"""

from __future__ import annotations

import contextlib
import fcntl
import json
import os
import shutil
import signal
import tempfile
import threading
import zipfile
from pathlib import Path

import numpy as np

from c4drake.errors import InputError

#: The signals taken as a request to stop, with the name a message gives them.
SIGNAL_NAMES = {signal.SIGINT: "Ctrl-C", signal.SIGTERM: "SIGTERM"}


@contextlib.contextmanager
def atomic_path(path):
    """Yield a temporary path beside `path`; on success it replaces `path`, on error it vanishes."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.stem}.", suffix=path.suffix, dir=path.parent)
    os.close(fd)
    umask = os.umask(0)
    os.umask(umask)
    os.chmod(tmp, 0o666 & ~umask)  # mkstemp makes it 0600; a result file is as readable as any
    try:
        yield Path(tmp)
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(tmp)
        raise


def save_figure(fig, path, **kwargs) -> Path:
    """`fig.savefig` through `atomic_path`, then close the figure."""
    import matplotlib.pyplot as plt

    path = Path(path)
    with atomic_path(path) as tmp:
        fig.savefig(tmp, format=path.suffix.lstrip(".") or "png", **kwargs)
    plt.close(fig)
    return path


def csv_text(text: str) -> str:
    """`text` as one quoted CSV cell (its double quotes made single: a cause or a message)."""
    return '"' + str(text).replace('"', "'") + '"'


def write_text(path, text: str) -> Path:
    path = Path(path)
    with atomic_path(path) as tmp:
        tmp.write_text(text)
    return path


def write_npz(path, arrays: dict) -> Path:
    """`np.savez_compressed` with a fixed time stamp on every member (numpy stamps the current
    time), so that equal arrays give a bit-identical file; written through `atomic_path`."""
    path = Path(path)
    with atomic_path(path) as tmp, zipfile.ZipFile(tmp, "w", zipfile.ZIP_DEFLATED) as archive:
        for name, value in arrays.items():
            info = zipfile.ZipInfo(f"{name}.npy", date_time=(1980, 1, 1, 0, 0, 0))
            info.compress_type = zipfile.ZIP_DEFLATED
            with archive.open(info, "w", force_zip64=True) as member:
                np.lib.format.write_array(member, np.asanyarray(value), allow_pickle=False)
    return path


# --- destinations --------------------------------------------------------------------------------

def check_destination(path, option: str = "--out", folder: bool = True) -> None:
    """One-line InputError naming `option` if `path` cannot receive results: it exists as a file
    (as a folder, for `folder=False`), lies under a file, or cannot be written (permissions)."""
    path = Path(path)
    what, other = ("folder", "file") if folder else ("file", "folder")
    if path.exists() and path.is_dir() != folder:
        raise InputError(f"{option} {str(path)!r}: is a {other}, not a {what}")
    existing = next(p for p in [path, *path.absolute().parents] if p.exists())
    if existing != path and not existing.is_dir():
        raise InputError(f"{option} {str(path)!r}: lies under {str(existing)!r}, which is a "
                         f"file, not a folder")
    for directory in {existing if existing.is_dir() and existing != path else existing.parent,
                      *([path] if folder and path.is_dir() else [])}:
        if not os.access(directory, os.W_OK | os.X_OK):
            raise InputError(f"{option} {str(path)!r}: cannot write in {str(directory)!r} "
                             f"(permission denied)")


@contextlib.contextmanager
def locked(path, option: str = "--out"):
    """Hold an exclusive lock on the destination `path` (a hidden `.NAME.lock` beside it, gone
    afterwards) for the block; InputError naming `option` if another run holds it."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    lock = path.parent / f".{path.name}.lock"
    while True:
        fd = os.open(lock, os.O_RDWR | os.O_CREAT, 0o644)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            os.close(fd)
            raise InputError(f"{option} {str(path)!r}: another c4drake run is writing there "
                             f"(it holds {str(lock)!r}); wait for it or choose another "
                             f"{option}") from None
        try:
            if os.stat(lock).st_ino == os.fstat(fd).st_ino:
                break
        except FileNotFoundError:
            pass
        os.close(fd)  # the holder removed it between our open and our lock: take the new one
    try:
        yield
    finally:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(lock)
        os.close(fd)


@contextlib.contextmanager
def output_lock(path, option: str = "--out", folder: bool = True):
    """`check_destination`, then `locked`: a command's destination, before any work."""
    check_destination(path, option, folder)
    with locked(path, option):
        yield


class OutputFolder:
    """A command's output folder written as one set.

    Entering checks the destination, locks it and creates the hidden staging folder
    `.NAME.staging` beside it; the files are written into `staging`; `commit()` moves the
    staging folder into place (a previous folder is moved aside, then removed), so the
    destination holds the previous set or the new one, never a mix. Leaving without a commit
    removes the staging folder. An existing folder is replaced only if it holds nothing but
    names in `names` or listed in its `summary.json` ("files"); otherwise InputError.
    """

    def __init__(self, path, option: str = "--out", names=()):
        self.path, self.option, self.names = Path(path), option, set(names)
        self.staging = self.path.parent / f".{self.path.name}.staging"
        self._old = self.path.parent / f".{self.path.name}.old"
        self._lock = None
        self.committed = False

    def __enter__(self):
        check_destination(self.path, self.option)
        self._check_replaceable()
        self._lock = locked(self.path, self.option)
        self._lock.__enter__()
        try:
            if not self.path.exists() and self._old.is_dir():
                os.rename(self._old, self.path)  # a run killed between its two renames
            for leftover in (self.staging, self._old):
                shutil.rmtree(leftover, ignore_errors=True)
            self.staging.mkdir()
        except BaseException:
            self._lock.__exit__(None, None, None)
            raise
        return self

    def _check_replaceable(self):
        if not self.path.is_dir():
            return
        allowed = set(self.names)
        with contextlib.suppress(OSError, ValueError, TypeError, AttributeError):
            allowed |= set(json.loads((self.path / "summary.json").read_text()).get("files", []))
        foreign = sorted(p.name for p in self.path.iterdir()
                         if p.name not in allowed or not p.is_file())
        if foreign:
            raise InputError(f"{self.option} {str(self.path)!r}: the folder holds files this "
                             f"command does not write ({', '.join(foreign[:3])}"
                             f"{', …' if len(foreign) > 3 else ''}) and would be replaced; "
                             f"choose a new or empty folder")

    def place(self, path) -> Path:
        """Where to write `path`: in the staging folder if it lies inside the destination."""
        path = Path(path)
        try:
            inside = self.staging / path.absolute().relative_to(self.path.absolute())
        except ValueError:
            return path
        inside.parent.mkdir(parents=True, exist_ok=True)
        return inside

    def written(self) -> list[str]:
        """The files written so far (complete ones: a file being written is hidden)."""
        return sorted(p.name for p in self.staging.iterdir()
                      if p.is_file() and not p.name.startswith("."))

    def commit(self) -> None:
        """Move the staging folder into place (stray temporary files removed first)."""
        for p in self.staging.iterdir():
            if p.name.startswith("."):
                p.unlink()
        if self.path.exists():
            os.rename(self.path, self._old)
            os.rename(self.staging, self.path)
            shutil.rmtree(self._old)
        else:
            os.rename(self.staging, self.path)
        self.committed = True

    def __exit__(self, *exc):
        try:
            if not self.committed:
                shutil.rmtree(self.staging, ignore_errors=True)
        finally:
            self._lock.__exit__(None, None, None)
        return False


# --- interruptions -------------------------------------------------------------------------------

class Interrupted(KeyboardInterrupt):
    """A request to stop: `source` is "Ctrl-C" (SIGINT) or "SIGTERM"."""

    def __init__(self, source: str = "Ctrl-C"):
        super().__init__(source)
        self.source = source


class _Held:
    depth = 0
    signal = None
    previous: dict = {}


def _record(signum, frame):
    if _Held.signal is None:
        _Held.signal = signum


@contextlib.contextmanager
def held_interrupts():
    """Inside, SIGINT and SIGTERM are recorded (`pending_interrupt`) instead of interrupting
    whatever runs; leaving the outermost block delivers again one not taken
    (`take_interrupt`). A signal ignored before stays ignored. Outside the main thread (where
    Python cannot set handlers) the block changes nothing."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    if _Held.depth == 0:
        _Held.signal = None
        _Held.previous = {s: signal.getsignal(s) for s in SIGNAL_NAMES}
        for s, handler in _Held.previous.items():
            if handler is not signal.SIG_IGN:
                signal.signal(s, _record)
    _Held.depth += 1
    try:
        yield
    finally:
        _Held.depth -= 1
        if _Held.depth == 0:
            for s, handler in _Held.previous.items():
                signal.signal(s, handler if handler is not None else signal.SIG_DFL)
            signum, _Held.signal = _Held.signal, None
            if signum is not None:
                signal.raise_signal(signum)


def pending_interrupt() -> str | None:
    """The name ("Ctrl-C", "SIGTERM") of a signal recorded by `held_interrupts`, or None."""
    return None if _Held.signal is None else SIGNAL_NAMES[_Held.signal]


def take_interrupt() -> str | None:
    """`pending_interrupt()`, and it no longer counts as pending."""
    name, _Held.signal = pending_interrupt(), None
    return name


def raise_interrupted(signum, frame):
    """A signal handler: stop as Ctrl-C does (`Interrupted`)."""
    raise Interrupted(SIGNAL_NAMES.get(signum, f"signal {signum}"))
