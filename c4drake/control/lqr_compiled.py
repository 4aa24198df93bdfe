"""Compiled scheduled-LQR feedback for the controller's float path (`c4drake.model.jit`):
`GainSchedule.gain` (multilinear in the position, axis by axis — x, then y, then z — with the
same operations per entry) and `lqr_wrench`, w = w_ff − K (x − x_d), in one numba call without
forming the interpolated slabs (one row of K(p) at a time, in scratch rows). The numpy code in
`c4drake.control.lqr` stays the definition and the reference."""

from __future__ import annotations

from c4drake.model.jit import njit


@njit
def _cell(axis, value):
    """(i, s) of `GainSchedule.gain` on one axis: the interval's first node and the fraction
    in it, clipped to [0, 1]; (−1, 0) for an axis of one value."""
    n = axis.shape[0]
    if n == 1:
        return -1, 0.0
    i = 0
    while i < n and axis[i] < value:  # np.searchsorted(axis, value), side "left"
        i += 1
    i = min(max(i - 1, 0), n - 2)
    s = (value - axis[i]) / (axis[i + 1] - axis[i])
    return i, min(max(s, 0.0), 1.0)


@njit
def _lerp(a, s, b, out):
    """out = (1 − s) a + s b, entry by entry (`out` may be `a`)."""
    for k in range(out.shape[0]):
        out[k] = (1.0 - s) * a[k] + s * b[k]


@njit
def _x_row(gains, i, sx, j, l, a, out):
    """Row a of the gains at y node j, z node l, interpolated in x."""
    if i < 0:
        out[:] = gains[0, j, l, a]
    else:
        _lerp(gains[i, j, l, a], sx, gains[i + 1, j, l, a], out)


@njit
def _xy_row(gains, i, sx, j, sy, l, a, out, scratch):
    """Row a of the gains at z node l, interpolated in x, then in y."""
    if j < 0:
        _x_row(gains, i, sx, 0, l, a, out)
    else:
        _x_row(gains, i, sx, j, l, a, out)
        _x_row(gains, i, sx, j + 1, l, a, scratch)
        _lerp(out, sy, scratch, out)


#: Length of `lqr_feedback`'s scratch per state.
FEEDBACK_SCRATCH = 5


@njit
def lqr_feedback(gains, xs, ys, zs, position, state, desired_state, feedforward, scratch, out):
    """`out` (6) = w_ff − K(p) (x − x_d), K(p) = `GainSchedule((xs, ys, zs), gains).gain(p)`,
    row by row; `scratch`: `FEEDBACK_SCRATCH` n floats."""
    i, sx = _cell(xs, position[0])
    j, sy = _cell(ys, position[1])
    l, sz = _cell(zs, position[2])
    n = gains.shape[4]
    error, row, row_y = scratch[:n], scratch[n:2 * n], scratch[2 * n:3 * n]
    row_z, row_zy = scratch[3 * n:4 * n], scratch[4 * n:5 * n]
    for b in range(n):
        error[b] = state[b] - desired_state[b]
    for a in range(6):
        if l < 0:
            _xy_row(gains, i, sx, j, sy, 0, a, row, row_y)
        else:
            _xy_row(gains, i, sx, j, sy, l, a, row, row_y)
            _xy_row(gains, i, sx, j, sy, l + 1, a, row_z, row_zy)
            _lerp(row, sz, row_z, row)
        total = 0.0
        for b in range(n):
            total += row[b] * error[b]
        out[a] = feedforward[a] - total
