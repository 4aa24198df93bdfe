"""`c4drake.model.jit`: the kernels' cache folder follows every kernel source (numba's own cache
index follows only a kernel's own file, so a changed callee in another file would leave stale code)."""

import pytest

from c4drake.model import jit


def _package(tmp_path):
    (tmp_path / "a_kernels.py").write_text("from x import njit\n@njit\ndef f(x):\n    return x\n")
    (tmp_path / "sub").mkdir()
    (tmp_path / "sub" / "b_kernels.py").write_text("@njit\ndef g(x):\n    return f(x) + 1\n")
    (tmp_path / "plain.py").write_text("def h():\n    return 0\n")
    return tmp_path


def test_the_folder_changes_with_any_kernel_source_and_only_with_them(tmp_path):
    package = _package(tmp_path)
    first = jit.kernel_cache_dir(package)
    (package / "plain.py").write_text("def h():\n    return 1\n")          # no kernel in it
    assert jit.kernel_cache_dir(package) == first
    (package / "a_kernels.py").write_text("from x import njit\n@njit\ndef f(x):\n    return 2 * x\n")
    changed = jit.kernel_cache_dir(package)                                  # a callee changed
    assert changed != first and changed.parent == first.parent
    assert changed.name.startswith(f"numba-{jit.numba.__version__}-")


def test_the_folder_is_under_numba_cache_dir_or_the_users_cache(tmp_path, monkeypatch):
    monkeypatch.setenv("NUMBA_CACHE_DIR", str(tmp_path / "given"))
    assert jit.kernel_cache_dir().parent == tmp_path / "given"
    monkeypatch.delenv("NUMBA_CACHE_DIR")
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "xdg"))
    assert jit.kernel_cache_dir().parent == tmp_path / "xdg" / "c4drake"


@pytest.mark.skipif(jit.numba is None, reason="numba not installed")
def test_numba_caches_there():
    assert jit.numba.config.CACHE_DIR == str(jit.CACHE_DIR)
    assert jit.CACHE_DIR.parent == jit.kernel_cache_dir().parent
