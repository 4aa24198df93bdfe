"""Compiled kernel of the cascade's sampled update (`c4drake.control.cascade`, float only): the
reel observer, the set-points at t (`JointReference.at`, `pulley_tensions`, `wrench`), the outer
correction, the winches' torques and the feed-forward wrench, in one call per control period.

The same equations and operation order as the numpy reference (`observer_step`,
`outer_correction`, `length_jacobian`, `winch_torques`, `feedforward_wrench`); the set-points
are Drake's own polynomials (`JointReference.tables`: each segment's coefficients as Drake
stores them, evaluated as Drake's `Polynomial::EvaluateUnivariate` does), so they agree with
`JointReference.at` bit for bit on this machine (the tests allow round-off). Called only when
`c4drake.model.jit.ENABLED`.

Layouts: `spline` (segments, m, 9) = ℓ_d's cubic c0…c3, ℓ̇_d's quadratic, ℓ̈_d's line;
`holds` (segments, 2m + 6, 2) = the first-order holds of T_d + dashpots, T_d and the static
wrench (value at the segment's start, slope), as `JointReference.tables` gives them;
`constants` as named by `CONSTANTS`; `cables` (m, 7) =
the anchors a_k, the body points b_k and the reels' ℓ0; the held state as
`CascadeController`'s (τ, T_d, w_d, w_static, status, ∫e, ℓ̂, ℓ̂̇)."""

from __future__ import annotations

import math

import numpy as np

from c4drake.model.jit import njit

#: The order of the `constants` array: reel radius r, reel inertia J_r, k_p, k_d, k_p,o, k_v,o,
#: k_i,o, the period Δt, the observer's l₁, l₂, the model's mass, g, its CG offset (3), whether
#: the inner loops read the encoders, whether the outer loop acts, the status codes OK and
#: INFEASIBLE, and the powers 2 and 3 (read at run time: Drake's pow(x, 2) is the C library's,
#: an ulp from the x·x that LLVM would fold a constant power into).
CONSTANTS = ("reel_radius", "reel_inertia", "kp", "kd", "outer_kp", "outer_kv", "outer_ki",
             "period", "l1", "l2", "mass", "g", "cg_x", "cg_y", "cg_z", "measured", "outer",
             "ok", "infeasible", "square", "cube")
OK_CODE, INFEASIBLE_CODE, SQUARE, CUBE = 17, 18, 19, 20


@njit
def segment(times, t):
    """Drake's `get_segment_index` of the clamped time: the last break ≤ t, at most the last
    segment."""
    n = times.shape[0]
    if n == 1:
        return 0
    k = np.searchsorted(times, t, side="right") - 1
    return min(max(k, 0), n - 2)


@njit
def setpoints(t, times, ok, spline, holds, constants, out):
    """`JointReference.at(t)` (ℓ_d, ℓ̇_d, ℓ̈_d, T_d + dashpots), `pulley_tensions(t)` and
    `wrench(t)` into `out` (5 m + 6); returns the status code (of `constants`)."""
    n = times.shape[0]
    m = spline.shape[1]
    tc = min(max(t, times[0]), times[n - 1])
    inside = times[0] <= t <= times[n - 1] and n > 1
    s = segment(times, tc)
    x = tc - times[s] if n > 1 else 0.0
    x2, x3 = math.pow(x, constants[SQUARE]), math.pow(x, constants[CUBE])
    for k in range(m):
        c = spline[s, k]
        out[k] = (0.0 + c[0]) + c[1] * x + c[2] * x2 + c[3] * x3
        if inside:
            out[m + k] = (0.0 + c[4]) + c[5] * x + c[6] * x2
            out[2 * m + k] = (0.0 + c[7]) + c[8] * x
        else:
            out[m + k] = 0.0
            out[2 * m + k] = 0.0
    for k in range(2 * m + 6):
        out[3 * m + k] = (0.0 + holds[s, k, 0]) + holds[s, k, 1] * x
    j = min(np.searchsorted(times, tc), n - 1)
    return constants[OK_CODE] if ok[j] and ok[max(j - 1, 0)] else constants[INFEASIBLE_CODE]


@njit
def finite(values):
    """Whether every entry of `values` is finite."""
    for i in range(values.shape[0]):
        if not math.isfinite(values[i]):
            return False
    return True


@njit
def cascade_step(t, dt, p_d, v_d, a_d, x, feedback, held, times, ok, spline, holds, constants,
                 cables, reference):
    """One update of `CascadeController` (its `_free_lengths` and `_compute`) of the held state
    `held`, in place (`reference`: room for `setpoints`' 5 m + 6 values); returns 0, or 1 + the
    index of the first of p_d, v_d, a_d, x that is not finite (nothing written then)."""
    if not finite(p_d):
        return 1
    if not finite(v_d):
        return 2
    if not finite(a_d):
        return 3
    if not finite(x):
        return 4
    m = cables.shape[0]
    r, J, kp, kd = constants[0], constants[1], constants[2], constants[3]
    kp_o, kv_o, ki_o, period = constants[4], constants[5], constants[6], constants[7]
    l1, l2, mass, g = constants[8], constants[9], constants[10], constants[11]
    measured, outer = constants[15] != 0.0, constants[16] != 0.0
    torques, tensions, wrench, static = 0, m, 2 * m, 2 * m + 6
    status, integral, lengths, rates = 2 * m + 12, 2 * m + 13, 2 * m + 16, 3 * m + 16
    e0, e1, e2 = p_d[0] - x[0], p_d[1] - x[1], p_d[2] - x[2]
    i0 = held[integral] + dt * e0
    i1 = held[integral + 1] + dt * e1
    i2 = held[integral + 2] + dt * e2
    held[integral], held[integral + 1], held[integral + 2] = i0, i1, i2
    s0 = (kp_o * e0 + kv_o * (v_d[0] - x[6])) + ki_o * i0
    s1 = (kp_o * e1 + kv_o * (v_d[1] - x[7])) + ki_o * i1
    s2 = (kp_o * e2 + kv_o * (v_d[2] - x[8])) + ki_o * i2
    held[status] = setpoints(t, times, ok, spline, holds, constants, reference)
    scale = J / r
    for k in range(m):
        if measured:                          # observer_step, then predicted to now (`_now`)
            predicted = held[lengths + k] + period * held[rates + k]
            innovation = feedback[k] - predicted
            estimate = predicted + l1 * innovation
            rate = held[rates + k] + l2 * innovation
            held[lengths + k], held[rates + k] = estimate, rate
            ell = estimate + period * rate
        else:
            ell, rate = cables[k, 6] - r * feedback[k], -r * feedback[m + k]
        target = reference[k]
        if outer:                             # ℓ_d + ∂ℓ/∂q δq, ∂ℓ/∂q = −L̂ᵀ
            v0 = cables[k, 0] - (p_d[0] + cables[k, 3])
            v1 = cables[k, 1] - (p_d[1] + cables[k, 4])
            v2 = cables[k, 2] - (p_d[2] + cables[k, 5])
            length = math.sqrt((v0 * v0 + v1 * v1) + v2 * v2)
            target = target + ((-(v0 / length) * s0 + -(v1 / length) * s1)
                               + -(v2 / length) * s2)
        held[torques + k] = ((r * reference[3 * m + k] - scale * reference[2 * m + k])
                             + scale * (kp * (ell - target) + kd * (rate - reference[m + k])))
        held[tensions + k] = reference[4 * m + k]
    for i in range(6):
        held[static + i] = reference[5 * m + i]
    f0 = mass * (a_d[0] - 0.0)
    f1 = mass * (a_d[1] - 0.0)
    f2 = mass * (a_d[2] - (-g))
    c0, c1, c2 = constants[12], constants[13], constants[14]
    held[wrench], held[wrench + 1], held[wrench + 2] = f0, f1, f2
    held[wrench + 3] = c1 * f2 - c2 * f1
    held[wrench + 4] = c2 * f0 - c0 * f2
    held[wrench + 5] = c0 * f1 - c1 * f0
    return 0
