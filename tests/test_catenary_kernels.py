"""The compiled catenary (`c4drake.model.catenary_kernels`) against the numpy reference
(`ElasticCatenary.solve` / `solve_for_horizontal_tension` with the kernels switched off): recorded
warm-started solves along the paper's circle and random slack, taut, near-vertical and
inextensible cables. Tolerance: forces and tensions within 1e-10 of the largest tension (the
Newton tolerance is 1e-13 of the length; numpy's arcsinh and the C library's differ by an ulp),
and the same failures."""

import re

import numpy as np
import pytest

from c4drake.errors import InputError
from c4drake.model import catenary
from c4drake.model.catenary import CatenaryError, ElasticCatenary
from c4drake.model.geometry import C4Geometry
from c4drake.model.jit import ENABLED
from c4drake.model.ropes import ROPES

pytestmark = pytest.mark.skipif(not ENABLED, reason="the compiled kernels are switched off")

RTOL = 1e-10


def _reference(monkeypatch, call):
    """`call()` on the numpy path."""
    with monkeypatch.context() as patch:
        patch.setattr(catenary, "JIT", False)
        return call()


def _assert_same(kernel, reference, stiffness=True):
    scale = max(np.abs(reference.tension_at_end).max(), 1e-300)
    for name in ("force_on_start", "force_on_end", "tension_at_start", "tension_at_end",
                 "horizontal_tension", "vertical_force", "unstretched_length"):
        np.testing.assert_allclose(getattr(kernel, name), getattr(reference, name), rtol=0.0,
                                   atol=RTOL * max(scale, 1.0), err_msg=name)
    for a, b in zip(kernel.span_jacobian, reference.span_jacobian):
        np.testing.assert_allclose(a, b, rtol=1e-8, atol=1e-12)
    if stiffness:
        np.testing.assert_allclose(kernel.stiffness, reference.stiffness, rtol=1e-7,
                                   atol=1e-7 * np.abs(reference.stiffness).max())
    np.testing.assert_allclose(kernel.sag, reference.sag, rtol=0.0, atol=1e-9)


def _circle():
    geometry = C4Geometry()
    theta = np.radians(np.arange(0, 360, 3))
    poses = np.stack([15 * np.cos(theta), 15 * np.sin(theta), np.full(theta.size, 5.0)], 1)
    return (geometry.anchor_points(), [geometry.attachment_points(p) for p in poses],
            [1.002 * geometry.cable_lengths(p) for p in poses])


def test_warm_solves_along_the_circle_match_the_reference(monkeypatch):
    rope = ROPES["steel_6x19_iwrc_8mm"].catenary()
    pulleys, starts, lengths = _circle()
    kernel = reference = None
    for start, L0 in zip(starts, lengths):
        kernel = rope.solve(start, pulleys, L0, kernel)
        previous = reference
        reference = _reference(monkeypatch, lambda: rope.solve(start, pulleys, L0, previous))
        assert kernel.rows is not None and reference.rows is not None
        _assert_same(kernel, reference)


def _random_cables(rng, m, kind):
    """m cables of one kind: slack (L0 up to 3 × chord), taut (stretched by up to 1 %),
    near-vertical (horizontal span 1e-12 … 1e-3 of the chord)."""
    start = rng.uniform(-20.0, 20.0, (m, 3))
    direction = rng.standard_normal((m, 3))
    if kind == "vertical":
        direction[:, :2] *= 10.0 ** rng.uniform(-12, -3, (m, 1))
    direction /= np.linalg.norm(direction, axis=1)[:, None]
    chord = rng.uniform(1.0, 60.0, m)
    end = start + chord[:, None] * direction
    factor = {"slack": rng.uniform(1.001, 3.0, m), "taut": rng.uniform(0.99, 1.0, m),
              "vertical": rng.uniform(0.995, 1.5, m)}[kind]
    return start, end, chord * factor


@pytest.mark.parametrize("kind", ["slack", "taut", "vertical"])
@pytest.mark.parametrize("EA", [1e4, 1.45e6, np.inf])
def test_random_cables_match_the_reference(monkeypatch, kind, EA):
    rng = np.random.default_rng(28)
    rope = ElasticCatenary(2.45, EA)
    for _ in range(20):
        start, end, L0 = _random_cables(rng, 12, kind)
        if EA == np.inf:
            L0 = np.maximum(L0, 1.02 * np.linalg.norm(end - start, axis=1))
        try:
            reference = _reference(monkeypatch, lambda: rope.solve(start, end, L0))
        except CatenaryError as error:  # e.g. a slack inextensible cable hanging vertically
            with pytest.raises(CatenaryError, match=re.escape(str(error).split("(")[0])):
                rope.solve(start, end, L0)
            continue
        kernel = rope.solve(start, end, L0)
        _assert_same(kernel, reference)
        # warm from the (H, V) guess and from the solution, a small move away (the
        # inextensible cables stay longer than their chords)
        moved = start + rng.normal(0.0, 0.005, start.shape)
        for guess in (kernel.guess, kernel):
            again = rope.solve(moved, end, L0, guess)
            _assert_same(again, _reference(monkeypatch, lambda: rope.solve(moved, end, L0,
                                                                           guess)))


@pytest.mark.parametrize("EA", [1.45e6, np.inf])
def test_solve_for_horizontal_tension_matches_the_reference(monkeypatch, EA):
    rng = np.random.default_rng(7)
    rope = ElasticCatenary(2.45, EA)
    for kind in ("slack", "vertical"):
        start, end, _ = _random_cables(rng, 12, kind)
        H = 10.0 ** rng.uniform(0.0, 4.0, 12)
        kernel = rope.solve_for_horizontal_tension(start, end, H)
        reference = _reference(monkeypatch,
                               lambda: rope.solve_for_horizontal_tension(start, end, H))
        _assert_same(kernel, reference, stiffness=False)
        guess = np.stack([kernel.vertical_force, kernel.unstretched_length])
        warm = rope.solve_for_horizontal_tension(start, end, 1.01 * H, guess)
        _assert_same(warm, _reference(monkeypatch, lambda: rope.solve_for_horizontal_tension(
            start, end, 1.01 * H, guess)), stiffness=False)


def test_the_kernel_path_is_taken_for_floats_and_not_for_autodiff():
    from pydrake.autodiffutils import InitializeAutoDiff
    rope = ElasticCatenary(2.45, 1.45e6)
    start, end = np.zeros((1, 3)), np.array([[10.0, 0.0, 5.0]])
    floats = rope.solve(start, end, np.array([11.5]))
    assert floats._rows is not None
    auto = rope.solve(InitializeAutoDiff(start.reshape(-1, 1)).reshape(1, 3), end,
                      np.array([11.5]))
    assert auto._rows is None and auto.force_on_start.dtype == object
    np.testing.assert_allclose([f.value() for f in auto.force_on_start.ravel()],
                               floats.force_on_start.ravel(), rtol=1e-12)


def test_failures_are_the_reference_ones(monkeypatch):
    rope = ElasticCatenary(182.9083229127101, 0.20039546876461578)
    start = np.array([[-1.8824962461157801, 0.07217410176948527, -2.4854771045809048]])
    end = np.array([[4856.203137540445, -224.62586655835148, -10034.828444987243]])
    L0 = np.array([426697.36609115684])
    with pytest.raises(CatenaryError, match=r"cables \[0\] did not converge"):
        rope.solve(start, end, L0)
    with pytest.raises(CatenaryError, match=r"cables \[0\] did not converge"):
        _reference(monkeypatch, lambda: rope.solve(start, end, L0))
    taut = ElasticCatenary(2.45)
    with pytest.raises(InputError, match="inextensible cable must be longer"):
        taut.solve(start, end, np.array([1.0]))
    with pytest.raises(InputError, match="coincident ends"):
        taut.solve(start, start.copy(), np.array([1.0]))
    with pytest.raises(InputError, match="unstretched_length"):
        taut.solve(start, end, np.array([-1.0]))
    with pytest.raises(InputError, match="finite"):
        taut.solve(start, end * np.nan, np.array([1.0]))
    with pytest.raises(InputError, match="horizontal_tension"):
        taut.solve_for_horizontal_tension(start, end, np.array([0.0]))

