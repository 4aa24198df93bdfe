"""Compiled scheduled LQR for the controller's float path (`c4drake.model.jit`):
`GainSchedule.gain` (multilinear in the position, axis by axis — x, then y, then z — with the
same operations per entry) and `lqr_wrench`, w = w_ff − K (x − x_d), in one numba call without
forming the interpolated slabs (`lqr_feedback`, one row of K(p) at a time in scratch rows); and
a whole period of the controller in one call (`lqr_update`): x_d with its allocated tensions,
w_ff and the feedback. The numpy code in `c4drake.control.lqr` and
`ScheduledLqrController.desired_state` stays the definition and the reference."""

from __future__ import annotations

import math

import numpy as np

from c4drake.control.computed_torque_compiled import computed_torque_kernel
from c4drake.model.jit import njit
from c4drake.model.tensions.compiled import qp_at_pose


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


#: Offsets into `lqr_update`'s work buffer (`work_buffer`): x_d's end-effector part, w_ff at x_d,
#: w_ff at x, 1.0 where the tensions held are the last period's (the QP's warm start), the
#: tensions (m + 1), then x and x_d (n each) and `lqr_feedback`'s scratch.
_X_EE, _W_DESIRED, _W_FF, _HELD, _TENSIONS = 0, 12, 18, 24, 25


def work_buffer(num_cables, num_states):
    """`lqr_update`'s work buffer, allocated once; the slices the caller reads or writes are
    (`desired_wrench_slice`, `tensions_slice`)."""
    return np.zeros(_TENSIONS + num_cables + 1 + (2 + FEEDBACK_SCRATCH) * num_states)


def desired_wrench_slice():
    """w_ff at x_d in the work buffer (the reference allocation's input)."""
    return slice(_W_DESIRED, _W_DESIRED + 6)


def tensions_slice(num_cables):
    """The tensions x_d carries in the work buffer."""
    return slice(_TENSIONS, _TENSIONS + num_cables)


@njit
def _finite(values):
    for k in range(values.shape[0]):
        if not math.isfinite(values[k]):
            return False
    return True


@njit
def lqr_update(model, cable, qp, points, gains, xs, ys, zs, p_d, v_d, a_d, x, reel, given, work,
               out):
    """One period of `ScheduledLqrController` on floats: `out` (6) = w_ff − K(p_d) (x − x_d).

    x_d = [p_d, 0, v_d, 0, θ_d, θ̇_d] (`desired_ee_state`, `desired_cable_state`): the tensions T
    allocated to w_ff at the level pose p_d (`computed_torque_kernel` with the packed zero gains
    `model`; the QP `qp_at_pose` with `qp`'s packed parameters, warm-started from the last
    period's tensions and else from no held cable — the optimum is unique, so the start changes
    the iterations, not the answer —, or with `given` the tensions already in the work buffer),
    then with L_k = ‖a_k − p_d − b_k‖, L̂_k and L̇_k = −L̂_k · v_d (`points` (6, m): the
    anchors' and body points' rows),
    θ_k = (ℓ0_k − L_k EA / (EA + T_k)) / r and θ̇_k = −L̇_k EA / ((EA + T_k) r)
    (`ElasticWinchCable.rest_state`, `cable` = [EA, r, ℓ0 (m)]; empty for a cable without
    state: x_d is the end-effector's part alone). w_ff at x and the interpolated feedback as
    `computed_torque_kernel` and `lqr_feedback`. Returns 0 when `out` is set; 1 when an input
    is not finite (nothing done); 2 when the QP did not answer (or `qp` is empty): w_ff at x_d
    is in the work buffer (`desired_wrench_slice`) for the caller's reference allocation, to be
    written to `tensions_slice` and the call repeated with `given`."""
    if not (_finite(p_d) and _finite(v_d) and _finite(a_d) and _finite(x) and _finite(reel)):
        return 1
    m = points.shape[1]
    n = 12 + reel.shape[0]
    x_ee = work[_X_EE:_W_DESIRED]
    w_ff = work[_W_FF:_HELD]
    tensions = work[_TENSIONS:_TENSIONS + m + 1]
    state = work[_TENSIONS + m + 1:_TENSIONS + m + 1 + n]
    desired = work[_TENSIONS + m + 1 + n:_TENSIONS + m + 1 + 2 * n]
    scratch = work[_TENSIONS + m + 1 + 2 * n:]
    x_ee[:] = 0.0
    for i in range(3):
        x_ee[i] = p_d[i]
        x_ee[6 + i] = v_d[i]
    desired[:12] = x_ee
    if cable.shape[0] > 0:
        if not given:
            w_d = work[_W_DESIRED:_W_FF]
            computed_torque_kernel(model, p_d, v_d, a_d, x_ee, w_d)
            # qp_at_pose reads the guess before it writes its answer over it
            held = work[_TENSIONS:_TENSIONS + m] if work[_HELD] != 0.0 else work[:0]
            work[_HELD] = 0.0
            if qp.shape[0] == 0 or not (qp_at_pose(qp, x_ee, w_d, held, 8, tensions) or (
                    held.shape[0] > 0 and qp_at_pose(qp, x_ee, w_d, work[:0], 8, tensions))):
                return 2
        EA, r = cable[0], cable[1]
        for k in range(m):
            v0 = points[0, k] - (p_d[0] + points[3, k])
            v1 = points[1, k] - (p_d[1] + points[4, k])
            v2 = points[2, k] - (p_d[2] + points[5, k])
            length = math.sqrt(v0 * v0 + v1 * v1 + v2 * v2)
            rate = -(v0 / length * v_d[0] + v1 / length * v_d[1] + v2 / length * v_d[2])
            t = tensions[k]
            if t < 0.0:
                t = 0.0
            desired[12 + k] = (cable[2 + k] - length * EA / (EA + t)) / r
            desired[12 + m + k] = -rate * EA / ((EA + t) * r)
        work[_HELD] = 1.0
    state[:12] = x
    state[12:] = reel
    computed_torque_kernel(model, p_d, v_d, a_d, x, w_ff)
    lqr_feedback(gains, xs, ys, zs, p_d, state, desired, w_ff, scratch, out)
    return 0
