"""Compiled evaluation of a `PrintTrajectory` at one time (`c4drake.model.jit`): q_d, q̇_d, q̈_d
(`PrintTrajectory.evaluate_rows`) and the load wrench W_R (`PrintTrajectory.external_wrench`),
each one numba call on the pieces packed into three arrays (`pack_pieces`), equal to round-off
(numba's sin, cos and squares may differ from CPython's by an ulp). The same
operations as the scalar code of `ChainPiece`, `TravelPiece` and `ramp_progress_scalar`, which
stays the definition and the reference."""

from __future__ import annotations

import math

import numpy as np

from c4drake.model.jit import njit

#: Columns of the piece table: kind (0 chain, 1 travel), rate, ramp, length, z, prints, the
#: offset of the piece's data and its number of segments (chain) or intervals (travel).
_KIND, _RATE, _RAMP, _LENGTH, _Z, _PRINTS, _OFFSET, _COUNT = range(8)


def pack_pieces(pieces, starts, loads_wrenches) -> tuple:
    """(starts (n + 1), table (n, 8), data) of the pieces, `loads_wrenches` the (nozzle, hose)
    wrenches appended to `data` last (12 values; zeros without loads). A chain's data:
    breaks (c + 1), start x, start y, tangent x, tangent y, curvature (c each); a travel's:
    times, s, speeds (g + 1 each), accelerations (g), start (3), direction (3)."""
    table = np.zeros((len(pieces), 8))
    data = []
    size = 0
    for j, piece in enumerate(pieces):
        if piece.kind == "chain":
            path = piece.path
            blocks = [path.breaks, path.starts[:, 0], path.starts[:, 1], path.tangents[:, 0],
                      path.tangents[:, 1], path.curvatures]
            table[j] = (0, piece.rate, piece.ramp, piece.length, piece.z, piece.prints, size,
                        len(path.curvatures))
        else:
            blocks = [piece.times, piece.s, piece.speeds, piece.accelerations, piece.start,
                      piece.direction]
            table[j] = (1, math.nan, math.nan, piece.length, math.nan, piece.prints, size,
                        len(piece.accelerations))
        for block in blocks:
            block = np.asarray(block, dtype=float).reshape(-1)
            data.append(block)
            size += block.size
    data.append(np.concatenate(loads_wrenches) if loads_wrenches is not None else np.zeros(12))
    return (np.ascontiguousarray(starts, dtype=float), table,
            np.ascontiguousarray(np.concatenate(data)))


@njit
def _bisect_right(a, first, n, x):
    """`bisect.bisect_right(a[first:first + n], x)`."""
    lo, hi = 0, n
    while lo < hi:
        mid = (lo + hi) // 2
        if x < a[first + mid]:
            hi = mid
        else:
            lo = mid + 1
    return lo


@njit
def _ramp(t, rate, ramp_time):
    """`ramp_progress_scalar`."""
    if ramp_time <= 0.0:
        return rate * max(t, 0.0), rate * (1.0 if t >= 0.0 else 0.0), 0.0
    x = min(max(t / ramp_time, 0.0), 1.0)
    x2 = x * x
    s = rate * (ramp_time * x2 * x2 * (2.5 - 3.0 * x + x2) + max(t - ramp_time, 0.0))
    sdot = rate * x2 * x * (10.0 - 15.0 * x + 6.0 * x2)
    sddot = (30.0 * rate / ramp_time) * x2 * (1.0 - x) ** 2
    return s, sdot, sddot


@njit
def _chain_progress(row, tau):
    """`ChainPiece.progress_scalar`."""
    rate, ramp = row[_RATE], row[_RAMP]
    s0, v0, a0 = _ramp(tau, rate, ramp)
    s1, v1, a1 = _ramp(tau - row[_LENGTH] / rate, rate, ramp)
    return s0 - s1, v0 - v1, a0 - a1


@njit
def _piece(starts, t):
    """`PrintTrajectory._piece`."""
    n = starts.shape[0] - 1
    return min(max(_bisect_right(starts, 0, n + 1, t) - 1, 0), n - 1)


@njit
def evaluate_kernel(starts, table, data, t, out):
    """`out` (3, 3) = `PrintTrajectory.evaluate_rows(t)` (rows q_d, q̇_d, q̈_d)."""
    j = _piece(starts, t)
    row = table[j]
    tau = t - starts[j]
    o, c = int(row[_OFFSET]), int(row[_COUNT])
    if row[_KIND] == 0.0:
        s, sd, sdd = _chain_progress(row, tau)
        u = min(max(s, 0.0), data[o + c])
        k = min(max(_bisect_right(data, o, c + 1, u) - 1, 0), c - 1)
        base = o + c + 1
        w, kappa = u - data[o + k], data[base + 4 * c + k]
        ax, ay = data[base + k], data[base + c + k]
        ex, ey = data[base + 2 * c + k], data[base + 3 * c + k]
        nx, ny = -ey, ex
        if kappa == 0.0:
            along, across, cs, sn = w, 0.0, 1.0, 0.0
        else:
            phi = kappa * w
            cs, sn = math.cos(phi), math.sin(phi)
            along, across = sn / kappa, 2.0 * math.sin(0.5 * phi) ** 2 / kappa
        tx, ty = ex * cs + nx * sn, ey * cs + ny * sn
        mx, my = nx * cs - ex * sn, ny * cs - ey * sn
        an = kappa * sd * sd
        out[0, 0], out[0, 1], out[0, 2] = ax + ex * along + nx * across, \
            ay + ey * along + ny * across, row[_Z]
        out[1, 0], out[1, 1], out[1, 2] = tx * sd, ty * sd, 0.0
        out[2, 0], out[2, 1], out[2, 2] = tx * sdd + an * mx, ty * sdd + an * my, 0.0
        return
    g = c
    times, s_grid, speeds, accels = o, o + g + 1, o + 2 * (g + 1), o + 3 * (g + 1)
    start = accels + g
    direction = start + 3
    if tau >= data[times + g]:
        s, sd, sdd = row[_LENGTH], 0.0, 0.0
    else:
        tau = max(tau, 0.0)
        i = min(_bisect_right(data, times, g + 1, tau) - 1, g - 1)
        dt, sdd = tau - data[times + i], data[accels + i]
        s = min(data[s_grid + i] + data[speeds + i] * dt + 0.5 * sdd * dt * dt, row[_LENGTH])
        sd = data[speeds + i] + sdd * dt
    for a in range(3):
        e = data[direction + a]
        out[0, a] = data[start + a] + e * s
        out[1, a] = e * sd
        out[2, a] = e * sdd


@njit
def wrench_kernel(starts, table, data, t, out):
    """`out` (6) = `PrintTrajectory.external_wrench(t)` with loads: φ W_nozzle + W_hose, the
    flow fraction φ = ṡ / rate of a printing piece (0 otherwise)."""
    j = _piece(starts, t)
    row = table[j]
    flow = _chain_progress(row, t - starts[j])[1] / row[_RATE] if row[_PRINTS] != 0.0 else 0.0
    loads = data.shape[0] - 12
    for i in range(6):
        out[i] = flow * data[loads + i] + data[loads + 6 + i]
