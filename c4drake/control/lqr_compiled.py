"""Compiled scheduled-LQR feedback for the controller's float path (`c4drake.model.jit`):
`GainSchedule.gain` (multilinear in the position, axis by axis — x, then y, then z — with the
same operations per entry) and `lqr_wrench`, w = w_ff − K (x − x_d), in one numba call without
forming the interpolated slabs. The numpy code in `c4drake.control.lqr` stays the definition and
the reference."""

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
def _x(gains, i, sx, j, l, a, b):
    if i < 0:
        return gains[0, j, l, a, b]
    return (1.0 - sx) * gains[i, j, l, a, b] + sx * gains[i + 1, j, l, a, b]


@njit
def _xy(gains, i, sx, j, sy, l, a, b):
    if j < 0:
        return _x(gains, i, sx, 0, l, a, b)
    return (1.0 - sy) * _x(gains, i, sx, j, l, a, b) + sy * _x(gains, i, sx, j + 1, l, a, b)


@njit
def _xyz(gains, i, sx, j, sy, l, sz, a, b):
    if l < 0:
        return _xy(gains, i, sx, j, sy, 0, a, b)
    return (1.0 - sz) * _xy(gains, i, sx, j, sy, l, a, b) \
        + sz * _xy(gains, i, sx, j, sy, l + 1, a, b)


@njit
def lqr_feedback(gains, xs, ys, zs, position, state, desired_state, feedforward, out):
    """`out` (6) = w_ff − K(p) (x − x_d), K(p) = `GainSchedule((xs, ys, zs), gains).gain(p)`."""
    i, sx = _cell(xs, position[0])
    j, sy = _cell(ys, position[1])
    l, sz = _cell(zs, position[2])
    for a in range(6):
        total = 0.0
        for b in range(gains.shape[4]):
            total += _xyz(gains, i, sx, j, sy, l, sz, a, b) * (state[b] - desired_state[b])
        out[a] = feedforward[a] - total
