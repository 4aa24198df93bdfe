"""Compiled kernel of the line-of-sight test (float only): the least distance from one segment
(an instrument's sight) to each of m segments (the cables), in the operations of
`c4drake.model.interference.segment_distance` (Lumelsky's closed form as Ericson writes it,
*Real-Time Collision Detection*, 2005, §5.1.9: the stationary point clamped, with the four
end-point-to-segment distances as further candidates, parallel segments where
a e − b² ≤ 1e-14 a e). The tests compare it with the reference. Called only when
`c4drake.model.jit.ENABLED`."""

from __future__ import annotations

import math

from c4drake.model.jit import njit


@njit
def _clamp(x):
    return 0.0 if x < 0.0 else (1.0 if x > 1.0 else x)


@njit
def _squared(rx, ry, rz, d1x, d1y, d1z, d2x, d2y, d2z, s, t):
    gx = rx + s * d1x - t * d2x
    gy = ry + s * d1y - t * d2y
    gz = rz + s * d1z - t * d2z
    return gx * gx + gy * gy + gz * gz


@njit
def cable_distances(start, end, attachments, anchors, out):
    """out[k] = the least distance between the segment start–end and attachments[k]–anchors[k]
    (m, 3 each); returns the least of them."""
    d1x, d1y, d1z = end[0] - start[0], end[1] - start[1], end[2] - start[2]
    a = d1x * d1x + d1y * d1y + d1z * d1z
    least = math.inf
    for k in range(attachments.shape[0]):
        q0x, q0y, q0z = attachments[k, 0], attachments[k, 1], attachments[k, 2]
        d2x, d2y, d2z = anchors[k, 0] - q0x, anchors[k, 1] - q0y, anchors[k, 2] - q0z
        rx, ry, rz = start[0] - q0x, start[1] - q0y, start[2] - q0z
        e = d2x * d2x + d2y * d2y + d2z * d2z
        b = d1x * d2x + d1y * d2y + d1z * d2z
        c = d1x * rx + d1y * ry + d1z * rz
        f = d2x * rx + d2y * ry + d2z * rz
        denom = a * e - b * b
        s = _clamp((b * f - c * e) / denom) if denom > 1e-14 * a * e else 0.0
        t = _clamp((b * s + f) / e) if e > 0.0 else 0.0
        s = _clamp((b * t - c) / a) if a > 0.0 else 0.0
        best = _squared(rx, ry, rz, d1x, d1y, d1z, d2x, d2y, d2z, s, t)
        ends = ((0.0, _clamp(f / e) if e > 0.0 else 0.0),
                (1.0, _clamp((b + f) / e) if e > 0.0 else 0.0),
                (_clamp(-c / a) if a > 0.0 else 0.0, 0.0),
                (_clamp((b - c) / a) if a > 0.0 else 0.0, 1.0))
        for s_end, t_end in ends:
            squared = _squared(rx, ry, rz, d1x, d1y, d1z, d2x, d2y, d2z, s_end, t_end)
            if squared < best:
                best = squared
        out[k] = math.sqrt(best)
        if out[k] < least:
            least = out[k]
    return least
