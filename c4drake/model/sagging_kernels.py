"""Compiled kernels of `c4drake.model.sagging` (float only): the taut limits (`_taut_limits`,
`_above_floor`) and the Newton–SQP loop of `sagging_equilibrium` with its active-set QP
(`_BoxLeastSquares._pdas`), on the catenary kernel's `solve_horizontal_into`.

The same equations, batches of catenaries and decisions as the numpy reference; where the
reference turns to Clarabel (the active-set iterations fail on a step's QP) the kernel hands
that step back (`QP`) and the caller takes it as the reference does, then resumes the kernel;
where a catenary fails (`FALLBACK`) the caller runs the reference. Called only when
`c4drake.model.jit.ENABLED`."""

from __future__ import annotations

import math

import numpy as np

from c4drake.model import catenary_kernels as cat
from c4drake.model.jit import njit
from c4drake.model.kinematics_kernels import solve_small

#: `multipliers` leaves ν to the reference where the QR's diagonal falls below this fraction
#: of its largest entry (a condition number above ~1e8).
RANK_TOLERANCE = 1e-8
#: `equilibrium`'s status codes.
OK, INFEASIBLE, NOT_CONVERGED, QP, FALLBACK = 0, 1, 2, 3, 4


@njit
def _family(rows, w, dV, dT, dL):
    """`catenary.family_derivatives` from a solution's rows: d V/dH (the force's z; its x, y
    are e_h), d T_B/dH and d L0/dH, into dV, dT, dL."""
    for k in range(rows.shape[1]):
        l_H, l_V, l_L = rows[cat.ROW_JAC, k], rows[cat.ROW_JAC + 1, k], rows[cat.ROW_JAC + 2, k]
        h_H, h_V, h_L = rows[cat.ROW_JAC + 3, k], rows[cat.ROW_JAC + 4, k], \
            rows[cat.ROW_JAC + 5, k]
        det = l_V * h_L - l_L * h_V
        v = -(h_L * l_H - l_L * h_H) / det
        L = -(l_V * h_H - h_V * l_H) / det
        H, VB = rows[cat.ROW_H, k], rows[cat.ROW_V, k] + w * rows[cat.ROW_L0, k]
        dV[k], dL[k] = v, L
        dT[k] = (H + VB * (v + w * L)) / np.hypot(H, VB)


@njit
def lowest_height(start_z, H, V, L0, w, c):
    """The height of a cable's lowest point (`CatenarySolution.lowest_height`)."""
    s = min(max(-V / w, 0.0), L0)
    Vs = V + w * s
    TA = math.sqrt(H * H + V * V)
    Ts = math.sqrt(H * H + Vs * Vs)
    return start_z + (V * s + 0.5 * w * s * s) * c + s * (V + Vs) / (TA + Ts)


@njit
def sag_of(start_z, end_z, l, H, V, L0, w, c):
    """A cable's largest vertical distance below its chord (`CatenarySolution.sag`), where it
    runs parallel to the chord."""
    slope = (end_z - start_z) / l
    s = min(max((H * slope - V) / w, 0.0), L0)
    Vs = V + w * s
    TA = math.sqrt(H * H + V * V)
    Ts = math.sqrt(H * H + Vs * Vs)
    if V * Vs > 0.0:
        D = math.asinh(w * s * (V + Vs) / (Vs * TA + V * Ts))
    else:
        D = math.asinh(Vs / H) - math.asinh(V / H)
    x = H * s * c + H * D / w
    y = (V * s + 0.5 * w * s * s) * c + s * (V + Vs) / (TA + Ts)
    return max(slope * x - y, 0.0)


@njit
def _excess(a, b, H, target, w, c, guess, rows, vec, dV, dT, dL, f, T, family):
    """dT/dH − target (into f, (n,)) and T at H (n,) for the n = k m catenaries from a to b
    ((n, 3): the m cables repeated k times), one solve from `guess` ((V, L0) (2, n) or empty)
    (`_taut_limits.excess`); their (V, L0) into `family` (2, n); the catenary's status."""
    status = cat.solve_horizontal_into(a, b, H, w, c, guess, rows, vec)
    if status != cat.OK:
        return status
    _family(rows, w, dV, dT, dL)
    m = target.size
    for i in range(H.size):
        f[i] = dT[i] - target[i % m]
        T[i] = rows[cat.ROW_TB, i]
        family[0, i], family[1, i] = rows[cat.ROW_V, i], rows[cat.ROW_L0, i]
    return status


@njit
def _secant_step(f1, f0, x1, x0):
    return f1 * (x1 - x0) / (f1 - f0 if f1 != f0 else 1.0)


@njit
def taut_limits(start, end, w, c, fraction, guess, rtol, iterations, floor, floor_guess):
    """`sagging._taut_limits` (floor: NaN for none; guess, floor_guess: (m,) or empty):
    (status, H_f, T_f, the slope limit)."""
    m = start.shape[0]
    chord, target = np.empty(m), np.empty(m)
    for k in range(m):
        d0, d1, d2 = end[k, 0] - start[k, 0], end[k, 1] - start[k, 1], end[k, 2] - start[k, 2]
        chord[k] = math.sqrt(d0 * d0 + d1 * d1 + d2 * d2)
        if not chord[k] > 0.0:
            return cat.COINCIDENT, chord, chord, chord
        target[k] = fraction * chord[k] / max(np.hypot(d0, d1), 1e-9 * chord[k])
    cold = guess.shape[0] != m
    # the first solve: a grid of 12 H per cable (cold), or the guess and 2 % above it
    rows_k = 12 if cold else 2
    n = rows_k * m
    x = np.empty((rows_k, m))
    if cold:
        lo, hi = math.log(0.02), math.log(20.0)
        step = (hi - lo) / (rows_k - 1)
        for k in range(m):
            base = math.log(w * chord[k])
            for i in range(rows_k):
                x[i, k] = base + ((i * step + lo) if i < rows_k - 1 else hi)
    else:
        for k in range(m):
            x[0, k] = math.log(guess[k])
            x[1, k] = x[0, k] + 0.02
    a, b, H = np.empty((n, 3)), np.empty((n, 3)), np.empty(n)
    for i in range(rows_k):
        for k in range(m):
            for j in range(3):
                a[i * m + k, j], b[i * m + k, j] = start[k, j], end[k, j]
            H[i * m + k] = math.exp(x[i, k])
    rows, vec = np.empty((cat.NUM_ROWS, n)), np.empty((3, n, 3))
    dV, dT, dL = np.empty(n), np.empty(n), np.empty(n)
    f, T, family = np.empty(n), np.empty(n), np.empty((2, n))
    x0, x1, f0, f1, T1 = np.empty(m), np.empty(m), np.empty(m), np.empty(m), np.empty(m)
    last = np.empty((2, m))
    status = _excess(a, b, H, target, w, c, np.empty((0, 0)), rows, vec, dV, dT, dL, f, T,
                     family)
    if status != cat.OK:
        return status, x1, T1, x1
    for k in range(m):
        if cold:
            j = rows_k - 1
            for i in range(rows_k):
                if f[i * m + k] >= 0.0:
                    j = max(i, 1)
                    break
            i1, i0 = j, j - 1
        else:
            i1, i0 = 0, 1
        x0[k], x1[k], f0[k], f1[k] = x[i0, k], x[i1, k], f[i0 * m + k], f[i1 * m + k]
        T1[k] = T[i1 * m + k]
        last[0, k], last[1, k] = family[0, i1 * m + k], family[1, i1 * m + k]
    # secant iterations on log H, each catenary from the last iterate's
    H1, rows1, vec1 = np.empty(m), np.empty((cat.NUM_ROWS, m)), np.empty((3, m, 3))
    dV1, dT1, dL1, family1 = np.empty(m), np.empty(m), np.empty(m), np.empty((2, m))
    for _ in range(iterations):
        done = True
        for k in range(m):
            if not abs(f1[k]) <= rtol * target[k]:
                done = False
        if done:
            break
        for k in range(m):
            step = _secant_step(f1[k], f0[k], x1[k], x0[k])
            x0[k], f0[k] = x1[k], f1[k]
            x1[k] = x1[k] - min(max(step, -1.0), 1.0)
            H1[k] = math.exp(x1[k])
        status = _excess(start, end, H1, target, w, c, last, rows1, vec1, dV1, dT1, dL1, f1,
                         T1, family1)
        if status != cat.OK:
            return status, x1, T1, x1
        for k in range(m):
            last[0, k], last[1, k] = family1[0, k], family1[1, k]
    slope_limit = np.empty(m)
    for k in range(m):
        slope_limit[k] = math.exp(x1[k])
    if math.isnan(floor):
        return cat.OK, slope_limit, T1, slope_limit
    status, H_f = _above_floor(start, end, x1, T1, last, floor, floor_guess, w, c, 1e-9, 40)
    return status, H_f, T1, slope_limit


@njit
def _lowest(start, rows, w, c, floor, g):
    """g = each cable's lowest height (`lowest_height`) − floor."""
    for k in range(start.shape[0]):
        g[k] = lowest_height(start[k, 2], rows[cat.ROW_H, k], rows[cat.ROW_V, k],
                             rows[cat.ROW_L0, k], w, c) - floor[k]


@njit
def _above_floor(start, end, x, T, family, floor, guess, w, c, tol, iterations):
    """`sagging._above_floor`: raises exp(x) where a cable hangs below `floor`, from the
    catenaries at exp(x) (`family`, their (V, L0)); T (m,) is updated in place. (status, H)."""
    m = start.shape[0]
    floors, low, H = np.empty(m), np.empty(m, dtype=np.int64), np.empty(m)
    n = 0
    for k in range(m):
        d0, d1, d2 = end[k, 0] - start[k, 0], end[k, 1] - start[k, 1], end[k, 2] - start[k, 2]
        chord = math.sqrt(d0 * d0 + d1 * d1 + d2 * d2)
        floors[k] = min(floor, min(start[k, 2], end[k, 2]) - 1e-3 * chord)
        H[k] = math.exp(x[k])
        if lowest_height(start[k, 2], H[k], family[0, k], family[1, k], w, c) < floors[k]:
            low[n] = k
            n += 1
    if n == 0:
        return cat.OK, H
    # the n low cables twice (at x0 and 2 % above), then each secant iterate's
    aa, bb = np.empty((2 * n, 3)), np.empty((2 * n, 3))
    x0, x1, fl2, HH = np.empty(n), np.empty(n), np.empty(2 * n), np.empty(2 * n)
    for i in range(n):
        k = low[i]
        x0[i] = x[k]
        if guess.shape[0] == m:
            x0[i] = max(x0[i], math.log(guess[k]))
        x1[i] = x0[i] + 0.02
        for j in range(3):
            aa[i, j], aa[n + i, j], bb[i, j], bb[n + i, j] = start[k, j], start[k, j], \
                end[k, j], end[k, j]
        fl2[i], fl2[n + i] = floors[k], floors[k]
        HH[i], HH[n + i] = math.exp(x0[i]), math.exp(x1[i])
    rows2, vec2 = np.empty((cat.NUM_ROWS, 2 * n)), np.empty((3, 2 * n, 3))
    status = cat.solve_horizontal_into(aa, bb, HH, w, c, np.empty((0, 0)), rows2, vec2)
    if status != cat.OK:
        return status, H
    g = np.empty(2 * n)
    _lowest(aa, rows2, w, c, fl2, g)
    a, b, fl = aa[:n], bb[:n], fl2[:n]
    g0, g1, last = np.empty(n), np.empty(n), np.empty((2, n))
    for i in range(n):
        g0[i], g1[i] = g[i], g[n + i]
        last[0, i], last[1, i] = rows2[cat.ROW_V, n + i], rows2[cat.ROW_L0, n + i]
    rows, vec = np.empty((cat.NUM_ROWS, n)), np.empty((3, n, 3))
    Hn = np.empty(n)
    solved = False
    for _ in range(iterations):  # each catenary from the last iterate's
        if solved:
            done = True
            for i in range(n):
                if not abs(g1[i]) <= tol:
                    done = False
            if done:
                break
        for i in range(n):
            step = _secant_step(g1[i], g0[i], x1[i], x0[i])
            x0[i], g0[i] = x1[i], g1[i]
            x1[i] = x1[i] - min(max(step, -1.0), 1.0)
            Hn[i] = math.exp(x1[i])
        status = cat.solve_horizontal_into(a, b, Hn, w, c, last, rows, vec)
        if status != cat.OK:
            return status, H
        solved = True
        _lowest(a, rows, w, c, fl, g1)
        for i in range(n):
            last[0, i], last[1, i] = rows[cat.ROW_V, i], rows[cat.ROW_L0, i]
    for i in range(n):
        H[low[i]] = Hn[i]
        T[low[i]] = rows[cat.ROW_TB, i]
    return cat.OK, H


@njit
def box_least_squares(A, b, q, r, lo, hi, side, max_iterations):
    """`sagging._BoxLeastSquares._pdas`: min Σ q_k (x_k − r_k)² s.t. A x = b, lo ≤ x ≤ hi by
    primal-dual active-set iterations from `side` (+1 at lo, −1 at hi, 0 free). Returns
    (found, x, side, ν) with q (x − r) = Aᵀ ν on the free cables."""
    n, m = A.shape
    side = side.copy()
    x0, u, new = np.empty(m), np.empty(m), np.empty(m)
    M, rhs = np.empty((n, n)), np.empty(n)
    for _ in range(max_iterations):
        free = 0
        finite = True
        for k in range(m):
            if side[k] == 0.0:
                free += 1
            x0[k] = lo[k] if side[k] > 0.0 else (hi[k] if side[k] < 0.0 else r[k])
            if not math.isfinite(x0[k]):
                finite = False
        if free < n or not finite:
            return False, x0, side, rhs
        for i in range(n):
            s = b[i]
            for k in range(m):
                s -= A[i, k] * x0[k]
            rhs[i] = s
            for j in range(n):
                s = 0.0
                for k in range(m):
                    if side[k] == 0.0:
                        s += A[i, k] / q[k] * A[j, k]
                M[i, j] = s
        nu = solve_small(M, rhs)
        for i in range(n):
            if not math.isfinite(nu[i]):
                return False, x0, side, nu
        same = True
        for k in range(m):
            s = 0.0
            for i in range(n):
                s += A[i, k] / q[k] * nu[i]
            u[k] = s
            v = r[k] + s
            new[k] = (1.0 if v < lo[k] else 0.0) - (1.0 if v > hi[k] else 0.0)
            if new[k] != side[k]:
                same = False
        if same:
            x = np.empty(m)
            for k in range(m):
                x[k] = r[k] + u[k] if side[k] == 0.0 else x0[k]
            error, size = 0.0, 0.0
            for i in range(n):
                s = -b[i]
                for k in range(m):
                    s += A[i, k] * x[k]
                error += s * s
                size += b[i] * b[i]
            return math.sqrt(error) <= 1e-9 * max(1.0, math.sqrt(size)), x, side, nu
        for k in range(m):
            side[k] = new[k]
    return False, x0, side, rhs


@njit
def multipliers(A, side, q, u, target):
    """ν of q_k (u_k − target_k) = (Aᵀ ν)_k on the free cables (side 0), in the least-squares
    sense, as the reference's `np.linalg.lstsq` takes it: Householder QR of the free cables'
    rows of Aᵀ (n_free × 6), not the normal equations, whose condition is the square of it.
    NaN where those rows are (nearly) dependent, |R_jj| < `RANK_TOLERANCE` max |R_ii|: there
    ν is not unique and lstsq's minimum-norm one is left to the reference."""
    n, m = A.shape
    B, y = np.empty((m, n)), np.empty(m)
    rows = 0
    for k in range(m):
        if side[k] == 0.0:
            for i in range(n):
                B[rows, i] = A[i, k]
            y[rows] = q[k] * (u[k] - target[k])
            rows += 1
    nu = np.empty(n)
    for j in range(n):
        norm = 0.0
        for i in range(j, rows):
            norm += B[i, j] * B[i, j]
        norm = math.sqrt(norm)
        if not norm > 0.0:
            nu[:] = np.nan
            return nu
        alpha = -norm if B[j, j] > 0.0 else norm
        v0 = B[j, j] - alpha
        vv = v0 * v0 + norm * norm - B[j, j] * B[j, j]
        # reflect columns j … n − 1 and y by I − 2 v vᵀ / vᵀv, v = (B[j, j] − α, B[j+1:, j])
        for c in range(j + 1, n):
            d = v0 * B[j, c]
            for i in range(j + 1, rows):
                d += B[i, j] * B[i, c]
            f = 2.0 * d / vv
            B[j, c] -= f * v0
            for i in range(j + 1, rows):
                B[i, c] -= f * B[i, j]
        d = v0 * y[j]
        for i in range(j + 1, rows):
            d += B[i, j] * y[i]
        f = 2.0 * d / vv
        y[j] -= f * v0
        for i in range(j + 1, rows):
            y[i] -= f * B[i, j]
        B[j, j] = alpha
    big = 0.0
    for j in range(n):
        big = max(big, abs(B[j, j]))
    for j in range(n):
        if not abs(B[j, j]) >= RANK_TOLERANCE * big:
            nu[:] = np.nan
            return nu
    for j in range(n - 1, -1, -1):
        d = y[j]
        for c in range(j + 1, n):
            d -= B[j, c] * nu[c]
        nu[j] = d / B[j, j]
    return nu


@njit
def _moments(arms, v, out, row, scale):
    """out[3:6, :] = (arms × v)ᵀ / scale (v (m, 3)); out[0:3] = vᵀ / scale."""
    for k in range(arms.shape[0]):
        r0, r1, r2 = arms[k, 0], arms[k, 1], arms[k, 2]
        v0, v1, v2 = v[k, 0], v[k, 1], v[k, 2]
        s = scale[k] if row else 1.0
        out[0, k], out[1, k], out[2, k] = v0 / s, v1 / s, v2 / s
        out[3, k] = (r1 * v2 - r2 * v1) / s
        out[4, k] = (r2 * v0 - r0 * v2) / s
        out[5, k] = (r0 * v1 - r1 * v0) / s


@njit
def equilibrium(attach, pulleys, arms, w_target, t_min, t_max, reference, w, c, H, nu, guess,
                tangent, side, H_floor, lower, tolerance, first, max_iterations):
    """`sagging_equilibrium`'s Newton–SQP iterations `first` … `max_iterations` from the state
    (H, ν, the catenaries' (V, L0) `guess` (2 × m, or empty: cold) and their rate along the
    family `tangent` (2 × m), the active set `side`), H already ≥ the taut limits H_floor,
    `lower` the tensions' lower bounds.

    Returns (status, the iteration, the state (H, guess, tangent, side, ν), the last
    linearisation (F, T, W, dT/dH, A, b, q, the QP's target), the catenaries at the final H
    (rows, vectors, sags)). status: `OK`, `INFEASIBLE` (converged with a tension beyond
    [t_min, t_max] by more than 1e-9 |w|), `NOT_CONVERGED`; `QP` where the active-set
    iterations (or the multipliers) fail on that iteration's QP (the state and linearisation
    are that iteration's, for the caller to take the step), `FALLBACK` where a catenary
    fails."""
    m = attach.shape[0]
    wn = 0.0
    for i in range(6):
        wn += w_target[i] * w_target[i]
    scale = max(1.0, math.sqrt(wn))
    H, nu, side, tangent = H.copy(), nu.copy(), side.copy(), tangent.copy()
    warm = guess.shape[0] == 2 and guess.shape[1] == m
    g2 = np.empty((2, m))
    both_a, both_b = np.empty((2 * m, 3)), np.empty((2 * m, 3))
    for k in range(m):
        if warm:
            g2[0, k], g2[1, k] = guess[0, k], guess[1, k]
        for j in range(3):
            both_a[k, j], both_a[m + k, j] = attach[k, j], attach[k, j]
            both_b[k, j], both_b[m + k, j] = pulleys[k, j], pulleys[k, j]
    pair = np.empty((2, 2 * m))
    HH = np.empty(2 * m)
    rows, vec = np.empty((cat.NUM_ROWS, 2 * m)), np.empty((3, 2 * m, 3))
    dV2, dT2, dL2 = np.empty(2 * m), np.empty(2 * m), np.empty(2 * m)
    F, T, W = np.empty((m, 3)), np.empty(m), np.empty(6)
    dF, d2F, second = np.empty((m, 3)), np.empty((m, 3)), np.empty((m, 3))
    A, curvature = np.empty((6, m)), np.empty((6, m))
    g, q, target, b, h = np.empty(m), np.empty(m), np.empty(m), np.empty(6), np.empty(m)
    final, vec_f, sag = np.empty((cat.NUM_ROWS, m)), np.empty((3, m, 3)), np.empty(m)
    none = np.empty((0, 0))
    status, iteration = NOT_CONVERGED, first - 1
    for iteration in range(first, max_iterations + 1):
        # the catenaries at H and at H + h (for the curvature), in one solve
        for k in range(m):
            h[k] = 1e-5 * H[k]
            HH[k], HH[m + k] = H[k], H[k] + h[k]
            if warm:
                for i in range(2):
                    pair[i, k] = g2[i, k]
                    pair[i, m + k] = g2[i, k] + tangent[i, k] * h[k]
        st = cat.solve_horizontal_into(both_a, both_b, HH, w, c, pair if warm else none, rows,
                                       vec)
        if st != cat.OK:
            return (FALLBACK, iteration, H, g2, tangent, side, nu, F, T, W, g, A, b, q, target,
                    final, vec_f, sag)
        _family(rows, w, dV2, dT2, dL2)
        for i in range(6):
            W[i] = 0.0
        for k in range(m):
            F[k, 0], F[k, 1], F[k, 2] = vec[1, k, 0], vec[1, k, 1], vec[1, k, 2]
            T[k] = rows[cat.ROW_TB, k]
            g[k] = dT2[k]
            dF[k, 0], dF[k, 1], dF[k, 2] = rows[cat.ROW_EX, k], rows[cat.ROW_EY, k], dV2[k]
            g2[0, k], g2[1, k] = rows[cat.ROW_V, k], rows[cat.ROW_L0, k]
            tangent[0, k], tangent[1, k] = dV2[k], dL2[k]
            d2T = (dT2[m + k] - g[k]) / h[k]
            for i in range(3):
                d2F[k, i] = ((rows[cat.ROW_EX + i, m + k] if i < 2 else dV2[m + k])
                             - dF[k, i]) / h[k]
                second[k, i] = (d2F[k, i] * g[k] - dF[k, i] * d2T) / (g[k] ** 3)
        for k in range(m):
            r0, r1, r2 = arms[k, 0], arms[k, 1], arms[k, 2]
            f0, f1, f2 = F[k, 0], F[k, 1], F[k, 2]
            W[0] += f0
            W[1] += f1
            W[2] += f2
            W[3] += r1 * f2 - r2 * f1
            W[4] += r2 * f0 - r0 * f2
            W[5] += r0 * f1 - r1 * f0
        _moments(arms, dF, A, True, g)
        _moments(arms, second, curvature, False, g)
        for k in range(m):
            s = 0.0
            for i in range(6):
                s += curvature[i, k] * nu[i]
            q[k] = max(1.0 - s, 0.1)
            target[k] = T[k] - (T[k] - reference[k]) / q[k]
        for i in range(6):
            s = 0.0
            for k in range(m):
                s += A[i, k] * T[k]
            b[i] = w_target[i] - W[i] + s
        found, u, side_new, _ = box_least_squares(A, b, q, target, lower, t_max, side, 12)
        nu_new = multipliers(A, side_new, q, u, target) if found else nu
        if not (found and np.all(np.isfinite(nu_new))):
            return (QP, iteration, H, g2, tangent, side, nu, F, T, W, g, A, b, q, target,
                    final, vec_f, sag)
        side, nu = side_new, nu_new
        shortfall, small = 0.0, True
        for i in range(6):
            shortfall += (W[i] - w_target[i]) ** 2
        for k in range(m):
            if not abs(u[k] - T[k]) <= tolerance * max(T[k], 1.0):
                small = False
        if math.sqrt(shortfall) <= tolerance * scale and small:
            status = OK
            break
        for k in range(m):
            H_next = min(max(H[k] + (u[k] - T[k]) / g[k], max(0.5 * H[k], 0.9 * H_floor[k])),
                         2.0 * H[k])
            g2[0, k] += tangent[0, k] * (H_next - H[k])
            g2[1, k] += tangent[1, k] * (H_next - H[k])
            H[k] = H_next
        warm = True
    if status == OK:
        for k in range(m):
            if T[k] < t_min[k] - 1e-9 * scale or T[k] > t_max[k] + 1e-9 * scale:
                status = INFEASIBLE
    if cat.solve_horizontal_into(attach, pulleys, H, w, c, g2, final, vec_f) != cat.OK:
        return (FALLBACK, iteration, H, g2, tangent, side, nu, F, T, W, g, A, b, q, target,
                final, vec_f, sag)
    for k in range(m):
        sag[k] = sag_of(attach[k, 2], pulleys[k, 2], final[cat.ROW_L, k], final[cat.ROW_H, k],
                        final[cat.ROW_V, k], final[cat.ROW_L0, k], w, c)
    return (status, iteration, H, g2, tangent, side, nu, F, T, W, g, A, b, q, target, final,
            vec_f, sag)
