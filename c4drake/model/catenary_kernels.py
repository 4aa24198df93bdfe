"""Compiled kernels of the elastic catenary (`c4drake.model.catenary`; Irvine 1981,
eq. 2.21–2.22): the spans and their Jacobian, the damped Newton on (H, V) or (V, L0), and the
solution quantities, for all cables at once, as njit functions that other kernels call too.

They follow the numpy reference (`catenary.spans`, `_damped_newton`, `_newton`, `initial_guess`,
`ElasticCatenary.solve`, `solve_for_horizontal_tension`) operation by operation, with the same
convergence rule, tolerance and failure decisions; results agree to round-off (numpy's own
`arcsinh` differs from the C library's by up to one ulp).

A solution is one (NUM_ROWS, m) float array, a row per quantity (the `ROW_*` indices), and the
vectors (3, m, 3): e_h, force_on_start, force_on_end. Status codes: `OK`, `COINCIDENT` (an end
on the other), `TOO_SHORT` (an inextensible cable not longer than its chord), `BAD_INPUT` (a
non-finite point or length, or a length ≤ 0), `NOT_CONVERGED`.
"""

from __future__ import annotations

import math

import numpy as np

from c4drake.model.jit import njit

RELATIVE_TOLERANCE = 1e-13
MAX_ITERATIONS = 100
VERTICAL_CHORD = 1e-9

#: Rows of a solution: the spans l (horizontal, ≥ 1e-9 of the chord) and h, (H, V), L0, …
ROW_L, ROW_HEIGHT, ROW_H, ROW_V, ROW_L0 = 0, 1, 2, 3, 4
#: ∂(l, h)/∂(H, V, L0): l_H, l_V, l_L, h_H, h_V, h_L in rows ROW_JAC … ROW_JAC + 5.
ROW_JAC = 5
ROW_EX, ROW_EY, ROW_TA, ROW_TB, ROW_VB, ROW_NORM, ROW_TOL = 11, 12, 13, 14, 15, 16, 17
NUM_ROWS = 18
OK, COINCIDENT, TOO_SHORT, BAD_INPUT, NOT_CONVERGED = 0, 1, 2, 3, 4
#: Rows of `damped_newton`'s scratch array.
NUM_WORK = 23


@njit
def span(H, V, L0, w, c):
    """Irvine's (l, h) of one cable and ∂/∂(H, V, L0): (l, h, l_H, l_V (= h_H), l_L, h_V, h_L)
    (`catenary.spans`)."""
    wL = w * L0
    VB = V + wL
    TA = np.hypot(H, V)
    TB = np.hypot(H, VB)
    total = V + VB
    same = V * VB > 0.0
    if same:
        pair = VB * TA + V * TB
        D = math.asinh(wL * total / pair)
    else:
        pair = 1.0
        D = math.asinh(VB / H) - math.asinh(V / H)
    dT = wL * total / (TA + TB)
    LC = L0 * c
    l = H * (LC + D / w)
    h = (V + 0.5 * wL) * LC + dT / w
    TATB = TA * TB
    if same:
        Q = H * H * L0 * total / (pair * TATB)
    else:
        Q = (VB / TB - V / TA) / w
    cross = -H * (dT / w) / TATB
    return (l, h, LC + D / w - Q, cross, H * c + H / TB, LC + Q, VB * c + VB / TB)


@njit
def span_values(H, V, L0, w, c):
    """Irvine's (l, h) of one cable without the Jacobian."""
    wL = w * L0
    VB = V + wL
    TA = np.hypot(H, V)
    TB = np.hypot(H, VB)
    total = V + VB
    if V * VB > 0.0:
        D = math.asinh(wL * total / (VB * TA + V * TB))
    else:
        D = math.asinh(VB / H) - math.asinh(V / H)
    LC = L0 * c
    return H * (LC + D / w), (V + 0.5 * wL) * LC + wL * total / (TA + TB) / w


@njit
def _evaluate(u, v, fixed, which, l, h, w, c, jac, rl, rh, norm):
    """Span residuals, their norms and the Jacobian (6, m) of every cable at unknowns (u, v):
    (H, V) for which = 0 (`fixed` = L0), (V, L0) for which = 1 (`fixed` = H)."""
    for k in range(u.size):
        if which == 0:
            x, y, j0, j1, j2, j4, j5 = span(u[k], v[k], fixed[k], w, c)
        else:
            x, y, j0, j1, j2, j4, j5 = span(fixed[k], u[k], v[k], w, c)
        jac[0, k], jac[1, k], jac[2, k] = j0, j1, j2
        jac[3, k], jac[4, k], jac[5, k] = j1, j4, j5
        rl[k] = x - l[k]
        rh[k] = y - h[k]
        norm[k] = np.hypot(rl[k], rh[k])


@njit
def _evaluate_norms(u, v, fixed, which, l, h, w, c, todo, norm):
    """The span residuals' norms of the cables with todo ≠ 0, as `_evaluate`."""
    for k in range(u.size):
        if todo[k] != 0.0:
            if which == 0:
                x, y = span_values(u[k], v[k], fixed[k], w, c)
            else:
                x, y = span_values(fixed[k], u[k], v[k], w, c)
            norm[k] = np.hypot(x - l[k], y - h[k])


@njit
def damped_newton(u, v, fixed, which, l, h, w, c, tol, jac, norm, work):
    """`catenary._damped_newton` in place: Newton's method on (u, v) per cable ((H, V) with
    H > 0 and fallback 0.1 for which = 0; (V, L0) with L0 > 0 and fallback 0.5 for which = 1);
    full steps while every cable's residual falls, else per-cable halving. Leaves the
    Jacobian (6, m) at the result in `jac` and the residual norms in `norm`; `work` is
    scratch, (NUM_WORK, m)."""
    m = u.size
    if which == 0:
        iu, iv, fallback = 0, 1, 0.1
    else:
        iu, iv, fallback = 1, 2, 0.5
    rl, rh, du, dv = work[0], work[1], work[2], work[3]
    nu, nv, rl_new, rh_new, norm_new = work[4], work[5], work[6], work[7], work[8]
    step, tu, tv, norm_try = work[9], work[10], work[11], work[12]
    todo, better = work[15], work[16]
    jac_new = work[17:23]
    _evaluate(u, v, fixed, which, l, h, w, c, jac, rl, rh, norm)
    for _ in range(MAX_ITERATIONS):
        any_todo = False
        every = True
        for k in range(m):
            t = norm[k] > tol[k]
            todo[k] = 1.0 if t else 0.0
            any_todo = any_todo or t
            every = every and t
        if not any_todo:
            break
        positive_ok = True
        for k in range(m):
            l_u, l_v, h_u, h_v = jac[iu, k], jac[iv, k], jac[iu + 3, k], jac[iv + 3, k]
            det = l_u * h_v - l_v * h_u
            a = (h_v * rl[k] - l_v * rh[k]) / det
            b = (l_u * rh[k] - h_u * rl[k]) / det
            if not every and todo[k] == 0.0:
                a, b = 0.0, 0.0
            du[k], dv[k] = a, b
            nu[k], nv[k] = u[k] - a, v[k] - b
            if not ((nu[k] if which == 0 else nv[k]) > 0.0):
                positive_ok = False
        if positive_ok:
            _evaluate(nu, nv, fixed, which, l, h, w, c, jac_new, rl_new, rh_new, norm_new)
            accept = True
            for k in range(m):
                if not (norm_new[k] < norm[k] or todo[k] == 0.0):
                    accept = False
            if accept:
                for k in range(m):
                    u[k], v[k], rl[k], rh[k], norm[k] = nu[k], nv[k], rl_new[k], rh_new[k], \
                        norm_new[k]
                    for i in range(6):
                        jac[i, k] = jac_new[i, k]
                continue
        for k in range(m):
            step[k] = todo[k]
            better[k] = 1.0
        for _ in range(60):
            for k in range(m):
                if todo[k] != 0.0:
                    a = u[k] - step[k] * du[k]
                    b = v[k] - step[k] * dv[k]
                    if not ((a if which == 0 else b) > 0.0):
                        if which == 0:
                            a, b = fallback * u[k], v[k]
                        else:
                            a, b = u[k], fallback * v[k]
                    tu[k], tv[k] = a, b
            _evaluate_norms(tu, tv, fixed, which, l, h, w, c, todo, norm_try)
            all_better = True
            for k in range(m):
                ok = todo[k] == 0.0 or norm_try[k] < norm[k]
                better[k] = 1.0 if ok else 0.0
                all_better = all_better and ok
            if all_better:
                break
            for k in range(m):
                if better[k] == 0.0:
                    step[k] = 0.5 * step[k]
        any_better = False
        for k in range(m):
            if better[k] != 0.0:
                any_better = True
        if not any_better:
            break
        for k in range(m):
            if better[k] != 0.0 and todo[k] != 0.0:
                u[k], v[k] = tu[k], tv[k]
        _evaluate(u, v, fixed, which, l, h, w, c, jac, rl, rh, norm)


@njit
def initial_guess(l, h, L0, w, c):
    """`catenary.initial_guess` of one cable: (H, V)."""
    chord = np.hypot(l, h)
    ratio = max((L0 * L0 - h * h) / max(l * l, 1e-300) - 1.0, 0.0)
    lam = math.sqrt(3.0 * ratio) if L0 > chord else 0.2
    lam = min(max(lam, 1e-3), 1e6)
    H_slack = w * l / (2.0 * lam)
    stretch = max(chord / L0 - 1.0, 0.0)
    H_taut = (stretch / max(c, 1e-300) if c > 0.0 else 0.0) * l / chord
    H = max(max(H_slack, H_taut), 1e-9 * w * L0)
    return H, H * h / l - 0.5 * w * L0


@njit
def finish(q_minus_p, w, out, vec):
    """The solution quantities from (l, H, V, L0) in `out`: e_h, the end forces, the tensions
    (`CatenarySolution`); `q_minus_p` (m, 3) may be `vec[0]`."""
    m = out.shape[1]
    for k in range(m):
        l, H, V = out[ROW_L, k], out[ROW_H, k], out[ROW_V, k]
        ex, ey = q_minus_p[k, 0] / l, q_minus_p[k, 1] / l
        VB = V + w * out[ROW_L0, k]
        out[ROW_EX, k], out[ROW_EY, k], out[ROW_VB, k] = ex, ey, VB
        out[ROW_TA, k], out[ROW_TB, k] = np.hypot(H, V), np.hypot(H, VB)
        fx, fy = H * ex, H * ey
        vec[0, k, 0], vec[0, k, 1], vec[0, k, 2] = ex, ey, 0.0
        vec[1, k, 0], vec[1, k, 1], vec[1, k, 2] = fx, fy, V
        vec[2, k, 0], vec[2, k, 1], vec[2, k, 2] = -fx, -fy, -VB


@njit
def solve_into(start, end, L0, w, c, previous, out, vec):
    """`ElasticCatenary.solve` on floats: the catenaries from `start` to `end` (m, 3) with
    unstretched lengths L0 (m,), warm-started from `previous` — a solution (NUM_ROWS, m): its
    span Jacobian predicts the new (H, V) to first order; a guess (2, m) of (H, V); or (0, m):
    cold. Fills `out` and `vec`; returns a status code."""
    m = L0.size
    d = vec[0]
    total = 0.0
    for k in range(m):
        for i in range(3):
            d[k, i] = end[k, i] - start[k, i]
            total += start[k, i] + end[k, i]
    if not math.isfinite(total):
        return BAD_INPUT
    for k in range(m):
        if not (L0[k] > 0.0 and math.isfinite(L0[k])):
            return BAD_INPUT
    l, h, tol = out[ROW_L], out[ROW_HEIGHT], out[ROW_TOL]
    for k in range(m):
        lk = np.hypot(d[k, 0], d[k, 1])
        hk = d[k, 2]
        chord = np.hypot(lk, hk)
        if not (chord > 0.0):
            return COINCIDENT
        if c == 0.0 and L0[k] <= chord:
            return TOO_SHORT
        l[k], h[k] = max(lk, VERTICAL_CHORD * chord), hk
        out[ROW_L0, k] = L0[k]
        tol[k] = RELATIVE_TOLERANCE * max(L0[k], np.hypot(l[k], hk))
    H, V = out[ROW_H], out[ROW_V]
    if previous.shape[0] == NUM_ROWS and previous.shape[1] == m:
        bad = False
        has_nan = False
        for k in range(m):
            l_H, l_V, l_L = previous[ROW_JAC, k], previous[ROW_JAC + 1, k], \
                previous[ROW_JAC + 2, k]
            h_H, h_V, h_L = previous[ROW_JAC + 3, k], previous[ROW_JAC + 4, k], \
                previous[ROW_JAC + 5, k]
            dL = L0[k] - previous[ROW_L0, k]
            r1 = l[k] - previous[ROW_L, k] - l_L * dL
            r2 = h[k] - previous[ROW_HEIGHT, k] - h_L * dL
            det = l_H * h_V - l_V * h_H
            H[k] = previous[ROW_H, k] + (h_V * r1 - l_V * r2) / det
            V[k] = previous[ROW_V, k] + (l_H * r2 - h_H * r1) / det
            if math.isnan(H[k]):
                has_nan = True
            elif H[k] <= 0.0:
                bad = True
        if bad and not has_nan:
            for k in range(m):
                H[k], V[k] = previous[ROW_H, k], previous[ROW_V, k]
    else:
        warm = previous.shape[0] == 2 and previous.shape[1] == m
        for k in range(m):
            if warm and not previous[0, k] > 0.0:
                warm = False
        for k in range(m):
            if warm:
                H[k], V[k] = previous[0, k], previous[1, k]
            else:
                H[k], V[k] = initial_guess(l[k], h[k], L0[k], w, c)
    jac, norm = out[ROW_JAC:ROW_JAC + 6], out[ROW_NORM]
    damped_newton(H, V, out[ROW_L0], 0, l, h, w, c, tol, jac, norm, np.empty((NUM_WORK, m)))
    for k in range(m):
        if norm[k] > tol[k]:
            return NOT_CONVERGED
    finish(d, w, out, vec)
    return OK


@njit
def _horizontal_guess(l, h, chord, H, w, c):
    """`solve_for_horizontal_tension`'s start of one cable: (V, L0)."""
    a = H / w
    half = min(l / (2.0 * a), 300.0)
    hanging = np.hypot(h, 2.0 * a * math.sinh(half))
    x0 = 0.5 * l - a * math.asinh(h / (2.0 * a * math.sinh(half)))
    straight = chord / (1.0 + H * chord / l * c)
    L0 = max(straight, hanging)
    if hanging > straight:
        return -H * math.sinh(min(max(x0 / a, -300.0), 300.0)), L0
    return H * h / l - 0.5 * w * L0, L0


@njit
def solve_horizontal_into(start, end, horizontal_tension, w, c, guess, out, vec):
    """`ElasticCatenary.solve_for_horizontal_tension` on floats: the catenaries whose horizontal
    tension is H (m,), Irvine's equations solved for (V, L0); `guess` (2, m) of (V, L0) or (0, m).
    A warm start that fails is retried cold. Fills `out`, `vec`; returns a status code."""
    m = horizontal_tension.size
    d = vec[0]
    work = np.empty((NUM_WORK + 1, m))
    chord = work[NUM_WORK]
    l, h, tol = out[ROW_L], out[ROW_HEIGHT], out[ROW_TOL]
    for k in range(m):
        if not (horizontal_tension[k] > 0.0 and math.isfinite(horizontal_tension[k])):
            return BAD_INPUT
        for i in range(3):
            if not (math.isfinite(start[k, i]) and math.isfinite(end[k, i])):
                return BAD_INPUT
    for k in range(m):
        for i in range(3):
            d[k, i] = end[k, i] - start[k, i]
        chord[k] = math.sqrt(d[k, 0] * d[k, 0] + d[k, 1] * d[k, 1] + d[k, 2] * d[k, 2])
        l[k] = max(np.hypot(d[k, 0], d[k, 1]), VERTICAL_CHORD * chord[k])
        h[k] = d[k, 2]
        out[ROW_H, k] = horizontal_tension[k]
    V, L0 = out[ROW_V], out[ROW_L0]
    warm = guess.shape[0] == 2 and guess.shape[1] == m
    for attempt in range(2):
        for k in range(m):
            if warm:
                V[k], L0[k] = guess[0, k], guess[1, k]
            else:
                V[k], L0[k] = _horizontal_guess(l[k], h[k], chord[k], horizontal_tension[k],
                                                w, c)
            tol[k] = RELATIVE_TOLERANCE * max(chord[k], L0[k])
        damped_newton(V, L0, out[ROW_H], 1, l, h, w, c, tol, out[ROW_JAC:ROW_JAC + 6],
                      out[ROW_NORM], work)
        converged = True
        for k in range(m):
            if not out[ROW_NORM, k] <= tol[k]:
                converged = False
        if converged:
            finish(d, w, out, vec)
            return OK
        if not warm:
            break
        warm = False
    return NOT_CONVERGED


@njit
def warm_solve(start, end, L0, w, c, work, vec, cache):
    """`solve_into` warm from the last solution, as a cable that keeps its catenaries does:
    `work` (2 NUM_ROWS, m) holds the last solution in its first NUM_ROWS rows (the second half
    is scratch), `vec` its vectors, `cache` (2 + 7 m) whether there is one (cache[0]), whether
    `vec` and the rows belong to the inputs stored after them (cache[1]) and those inputs
    (start, end, L0). Inputs equal to the stored ones (exactly) return the stored solution;
    a warm start that fails is retried cold. Returns a status code; on failure the last
    solution stays the warm start."""
    m = L0.size
    if cache[1] != 0.0:
        same = True
        i = 2
        for k in range(m):
            for j in range(3):
                if start[k, j] != cache[i] or end[k, j] != cache[i + 1]:
                    same = False
                i += 2
        for k in range(m):
            if L0[k] != cache[2 + 6 * m + k]:
                same = False
        if same:
            return OK
    cache[1] = 0.0
    last, out = work[:NUM_ROWS], work[NUM_ROWS:]
    status = NOT_CONVERGED
    if cache[0] != 0.0:
        status = solve_into(start, end, L0, w, c, last, out, vec)
    if status == NOT_CONVERGED:
        status = solve_into(start, end, L0, w, c, work[:0], out, vec)
    if status != OK:
        return status
    last[:, :] = out
    i = 2
    for k in range(m):
        for j in range(3):
            cache[i], cache[i + 1] = start[k, j], end[k, j]
            i += 2
    for k in range(m):
        cache[2 + 6 * m + k] = L0[k]
    cache[0] = 1.0
    cache[1] = 1.0
    return OK
