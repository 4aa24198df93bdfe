"""Issue 28's acceptance in small: whole runs with the compiled kernels (C4DRAKE_JIT=1) equal the
numpy reference (C4DRAKE_JIT=0) — positions to 1e-9 m, tensions to 1e-6 N — each mode in its own
interpreter, so that every module takes the switch as a user's run does. The full-length check
(`paper_circle`, 10 s of `realistic_circle_z3`, `sagging_circle`, the house's first layer) is the
benchmark's and the closing note's; these are its first seconds."""

import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parent.parent
DIAGRAMS = ROOT / "diagrams"
#: The state's samples: positions (m, rad, m/s) to 1e-9, forces to 1e-6 N.
TOLERANCES = {"position": 1e-9, "orientation": 1e-9, "velocity": 1e-9, "angular_velocity": 1e-9,
              "tensions": 1e-6, "applied_tensions": 1e-6, "desired_wrench": 1e-6}


def _run(argv, out, jit):
    done = subprocess.run([sys.executable, "-m", "c4drake.cli", *argv, "--out", str(out),
                           "--no-plots", "--no-progress"], cwd=ROOT, capture_output=True,
                          text=True, env={**os.environ, "C4DRAKE_JIT": jit})
    assert done.returncode == 0, done.stderr[-2000:]
    with np.load(out / "result.npz") as data:
        return {k: data[k] for k in data.files}


@pytest.mark.parametrize("argv", [
    ["simulate", "diagrams/paper_circle.yaml", "--duration", "2"],
    ["simulate", "diagrams/realistic_circle_z3.yaml", "--duration", "0.5"],
    ["simulate", "diagrams/sagging_circle.yaml", "--duration", "0.5"],
], ids=lambda argv: Path(argv[1]).stem)
def test_a_run_with_the_kernels_equals_the_numpy_reference(argv, tmp_path):
    fast = _run(argv, tmp_path / "jit", "1")
    reference = _run(argv, tmp_path / "numpy", "0")
    np.testing.assert_array_equal(fast["t"], reference["t"])
    assert not fast["partial"] and not reference["partial"]
    for key, tolerance in TOLERANCES.items():
        if key in fast:
            np.testing.assert_allclose(fast[key], reference[key], rtol=0, atol=tolerance,
                                       err_msg=key)
