"""The elastic catenary: a cable with weight and axial elasticity between two points (Irvine,
*Cable Structures*, MIT Press 1981, ch. 2, eq. 2.21–2.22 for an inclined cable).

The paper's cables (eq. 4, 9) are straight and massless. A cable of unstretched length L0, weight w
per unstretched metre and axial stiffness EA hangs in the vertical plane through its ends. With
s ∈ [0, L0] the unstretched arc length from the start (the end-effector attachment) and (H, V) the
horizontal and vertical components of the tension at the start, pointing along the cable, the
tension at s is (H, V + w s) and the end lies at horizontal distance l and height h (z up):

    l = H L0 / EA + (H / w) [asinh((V + w L0) / H) − asinh(V / H)]
    h = (V L0 + w L0² / 2) / EA + (T_B − T_A) / w,   T_A = √(H² + V²),  T_B = √(H² + (V + w L0)²)

The cable pulls its start with H e_h + V e_z (e_h the horizontal unit vector towards the end) and
its end with −H e_h − (V + w L0) e_z: together, its weight. The two equations are solved for (H, V)
by Newton's method with backtracking, for all cables at once. It neglects bending stiffness,
the pulley's own geometry (the cable leaves from a point) and any contact with the floor or the
part; it is static: the cable's inertia and its transverse and axial waves are neglected.

A distributed load q = (q_x, q_y, q_z) per unstretched metre other than the weight (weight and a
steady wind together, `ElasticCatenary(load_per_length=…)`) makes the same equations hold in the
plane of the chord and q, with q's direction as "down" and |q| as w: an element's equilibrium,
dT/ds = −q, and Hooke's law are unchanged by a rotation, so a rotation R taking −q̂ to e_z maps
the loaded cable onto a hanging one of weight |q| (the derivation of Irvine 1981, ch. 2, uses only
that the load per unstretched metre is constant). `LoadedCatenarySolution` solves it there and
turns the results back. (A drag load is constant along the cable only for a straight cable in a
uniform wind; `c4drake.model.wind.cable_wind_loads` gives the chord's average.)
"""

from __future__ import annotations

import functools

import numpy as np
from pydrake.autodiffutils import ExtractGradient, ExtractValue, InitializeAutoDiff

from c4drake.errors import InputError
from c4drake.model import catenary_kernels as kernels
from c4drake.model.jit import ENABLED as JIT
from c4drake.validation import positive_number

_EZ = np.array([0.0, 0.0, 1.0])
#: Newton converges when both span residuals are below this fraction of the cable's length.
RELATIVE_TOLERANCE = kernels.RELATIVE_TOLERANCE
MAX_ITERATIONS = kernels.MAX_ITERATIONS
#: The horizontal span below which a chord counts as vertical (fraction of the chord).
VERTICAL_CHORD = kernels.VERTICAL_CHORD
_NO_GUESS = np.empty((0, 0))


def _writable(array: np.ndarray) -> np.ndarray:
    """`array`, or a copy of it if it is read-only: numba compiles a kernel again for read-only
    arrays (another type), seconds of a first run's compile."""
    return array if array.flags.writeable else array.copy()


class CatenaryError(RuntimeError):
    """The catenary equations did not converge (the message names the cables and why)."""


def _asinh_difference(a, b, H, TA, TB, wL):
    """asinh(b/H) − asinh(a/H) for b = a + wL, without cancellation when a and b share a sign
    (sinh of the difference is wL (a + b) / (b T_A + a T_B))."""
    same = a * b > 0.0
    safe = np.where(same, b * TA + a * TB, 1.0)
    stable = np.arcsinh(wL * (a + b) / safe)
    plain = np.arcsinh(b / H) - np.arcsinh(a / H)
    return np.where(same, stable, plain)


def spans(H, V, L0, w, compliance, jacobian=True):
    """Irvine's (l, h) and, with `jacobian`, their partial derivatives by (H, V, L0) as six arrays
    (l_H, l_V, l_L, h_H, h_V, h_L); `compliance` = 1/EA.

    The differences asinh(V_B/H) − asinh(V/H) and (V_B/T_B − V/T_A)/w = ∫ H²/T³ ds are taken
    without cancellation where V and V_B = V + wL0 share a sign (through V_B T_A + V T_B)."""
    wL = w * L0
    VB = V + wL
    TA = np.hypot(H, V)
    TB = np.hypot(H, VB)
    total = V + VB
    same = V * VB > 0.0
    everywhere = same.all()
    pair = VB * TA + V * TB if everywhere else np.where(same, VB * TA + V * TB, 1.0)
    D = np.arcsinh(wL * total / pair)
    if not everywhere:
        D = np.where(same, D, np.arcsinh(VB / H) - np.arcsinh(V / H))
    dT = wL * total / (TA + TB)                          # T_B − T_A
    LC = L0 * compliance
    l = H * (LC + D / w)
    h = (V + 0.5 * wL) * LC + dT / w
    if not jacobian:
        return l, h, None
    TATB = TA * TB
    Q = H * H * L0 * total / (pair * TATB)
    if not everywhere:
        Q = np.where(same, Q, (VB / TB - V / TA) / w)
    cross = -H * (dT / w) / TATB                         # ∂l/∂V = ∂h/∂H
    l_H = LC + D / w - Q
    h_V = LC + Q
    l_L = H * compliance + H / TB
    h_L = VB * compliance + VB / TB
    return l, h, (l_H, cross, l_L, cross, h_V, h_L)


def initial_guess(l, h, L0, w, compliance):
    """(H, V) to start Newton from: Peyrot & Goulois (1979)'s λ for a slack cable, the straight
    stretched cable for a taut one; V from the parabola, V ≈ H h / l − w L0 / 2."""
    chord = np.hypot(l, h)
    ratio = np.maximum((L0 * L0 - h * h) / np.maximum(l * l, 1e-300) - 1.0, 0.0)
    lam = np.where(L0 > chord, np.sqrt(3.0 * ratio), 0.2)
    lam = np.clip(lam, 1e-3, 1e6)
    H_slack = w * l / (2.0 * lam)
    stretch = np.maximum(chord / L0 - 1.0, 0.0)
    H_taut = np.where(compliance > 0.0, stretch / np.maximum(compliance, 1e-300), 0.0) * l / chord
    H = np.maximum(np.maximum(H_slack, H_taut), 1e-9 * w * L0)
    V = H * h / l - 0.5 * w * L0
    return H, V


def _damped_newton(evaluate, u, v, columns, positive, fallback, tol):
    """Newton's method on two unknowns per cable, every cable at once: `evaluate(u, v,
    jacobian)` gives the span residuals (l − l*, h − h*) and, with `jacobian`, `spans`' six
    derivatives, of which `columns` (two of 0, 1, 2: H, V, L0) are ∂/∂u and ∂/∂v; unknown
    `positive` (0: u, 1: v) stays > 0 (a step that would cross zero scales it by `fallback`).
    Full steps while they lower every cable's residual (each evaluation gives the next Jacobian
    too), else per-cable halving. Returns u, v, the derivatives there and the residual norms."""
    rl, rh, jac = evaluate(u, v, True)
    norm = np.hypot(rl, rh)
    iu, iv = columns
    for _ in range(MAX_ITERATIONS):
        todo = norm > tol
        if not todo.any():
            break
        l_u, l_v, h_u, h_v = jac[iu], jac[iv], jac[iu + 3], jac[iv + 3]
        det = l_u * h_v - l_v * h_u
        du = (h_v * rl - l_v * rh) / det
        dv = (l_u * rh - h_u * rl) / det
        every = todo.all()
        if not every:  # converged cables stay where they are
            du, dv = np.where(todo, du, 0.0), np.where(todo, dv, 0.0)
        new = (u - du, v - dv)
        if new[positive].min() > 0.0:
            rl_new, rh_new, jac_new = evaluate(*new, True)
            norm_new = np.hypot(rl_new, rh_new)
            if (norm_new < norm).all() if every else np.all((norm_new < norm) | ~todo):
                (u, v), rl, rh, jac, norm = new, rl_new, rh_new, jac_new, norm_new
                continue
        step = np.where(todo, 1.0, 0.0)
        for _ in range(60):
            trial = [u - step * du, v - step * dv]
            ok = trial[positive] > 0.0
            trial[positive] = np.where(ok, trial[positive], fallback * (u, v)[positive])
            trial[1 - positive] = np.where(ok, trial[1 - positive], (u, v)[1 - positive])
            rl_try, rh_try, _ = evaluate(*trial, False)
            better = (np.hypot(rl_try, rh_try) < norm) | ~todo
            if better.all():
                break
            step = np.where(better, step, 0.5 * step)
        if not better.any():
            break
        u, v = np.where(better, trial[0], u), np.where(better, trial[1], v)
        rl, rh, jac = evaluate(u, v, True)
        norm = np.hypot(rl, rh)
    return u, v, jac, norm


def _newton(l, h, L0, w, compliance, H, V):
    """Solve Irvine's equations for (H, V) from a guess (`_damped_newton`)."""
    def evaluate(H, V, jacobian):
        x, y, jac = spans(H, V, L0, w, compliance, jacobian)
        return x - l, y - h, jac

    tol = RELATIVE_TOLERANCE * np.maximum(L0, np.hypot(l, h))
    H, V, jac, norm = _damped_newton(evaluate, H, V, (0, 1), 0, 0.1, tol)
    bad = np.flatnonzero(norm > tol)
    if bad.size:
        raise CatenaryError(f"the catenary of cables {bad.tolist()} did not converge "
                            f"(span residual {norm[bad].max():.3g} m)")
    return H, V, jac


def _values(x, field="start, end"):
    """Float values of a float or AutoDiffXd array; InputError for anything else."""
    x = np.asarray(x)
    if x.dtype == object:
        try:
            return ExtractValue(x.reshape(-1, 1)).reshape(x.shape)
        except (TypeError, RuntimeError):
            raise InputError(f"{field} = {x!r}: must be numbers") from None
    try:
        return x.astype(float)
    except (TypeError, ValueError):
        raise InputError(f"{field} = {x!r}: must be numbers") from None


def _gradients(x, n):
    """d x / d (the AutoDiffXd derivatives), shape x.shape + (n,); zero for float arrays."""
    x = np.asarray(x)
    if x.dtype != object:
        return np.zeros(x.shape + (n,))
    flat = x.reshape(-1, 1)
    grad = ExtractGradient(flat)
    if grad.shape[1] == 0:
        grad = np.zeros((flat.shape[0], n))
    return grad.reshape(x.shape + (n,))


def _num_derivatives(*arrays) -> int:
    n = 0
    for a in arrays:
        a = np.asarray(a)
        if a.dtype == object:
            n = max(n, ExtractGradient(a.reshape(-1, 1)).shape[1])
    return n


def _column(w):
    """w as a column for (m, n) arrays: the float itself, or an (m,) array as (m, 1)."""
    return w if np.ndim(w) == 0 else np.reshape(w, (-1, 1))


def _autodiff(value, gradient):
    shape = value.shape
    return InitializeAutoDiff(value.reshape(-1, 1), gradient.reshape(value.size, -1)).reshape(
        shape)


class CatenarySolution:
    """The elastic catenary of each of m cables (`ElasticCatenary.solve`); forces in N, lengths
    in m, in the frame of the end points.

    `force_on_start` (m, 3) is what the cable exerts on its start (the end-effector attachment),
    `force_on_end` on its end (the pulley); `tension_at_start`, `tension_at_end` (m,); `sag` (m,).
    These four are AutoDiffXd arrays when the end points or lengths were. The derivatives
    (`stiffness`, `d_force_d_length`, `d_tension_at_end_d_start`, `d_tension_at_end_d_length`) are
    floats, computed when first asked for."""

    def __init__(self, start, end, unstretched_length, weight_per_length, compliance, l, H, V,
                 jacobian=None):
        self.start, self.end, self.unstretched_length = start, end, unstretched_length
        self.weight_per_length, self.compliance = weight_per_length, compliance
        self.horizontal_tension, self.vertical_force = H, V
        self._l = l
        self._jacobian = jacobian
        self._rows = None
        d = end - start
        self._e_h = np.zeros_like(d)
        self._e_h[:, :2] = d[:, :2] / l[:, None]
        self._VB = V + weight_per_length * unstretched_length
        self.force_on_start = H[:, None] * self._e_h
        self.force_on_start[:, 2] = V
        self.force_on_end = -self.force_on_start
        self.force_on_end[:, 2] = -self._VB
        self.tension_at_start = np.hypot(H, V)
        self.tension_at_end = np.hypot(H, self._VB)

    @classmethod
    def _from_kernel(cls, start, end, unstretched_length, weight_per_length, compliance, rows,
                     vectors):
        """The solution held in a kernel's rows (NUM_ROWS, m) and vectors (3, m, 3)
        (`catenary_kernels`), without copies."""
        self = cls.__new__(cls)
        self.start, self.end, self.unstretched_length = start, end, unstretched_length
        self.weight_per_length, self.compliance = weight_per_length, compliance
        self._rows = rows
        self._jacobian = None
        self._l = rows[kernels.ROW_L]
        self.horizontal_tension = rows[kernels.ROW_H]
        self.vertical_force = rows[kernels.ROW_V]
        self.tension_at_start = rows[kernels.ROW_TA]
        self.tension_at_end = rows[kernels.ROW_TB]
        self._VB = rows[kernels.ROW_VB]
        self._e_h = vectors[0]
        self.force_on_start = vectors[1]
        self.force_on_end = vectors[2]
        return self

    @property
    def rows(self) -> np.ndarray:
        """The solution as a kernel's rows (NUM_ROWS, m) (`catenary_kernels`), e.g. to
        warm-start a kernel; built from the arrays for a solution of the numpy path."""
        if self._rows is None:
            rows = np.zeros((kernels.NUM_ROWS, self._l.size))
            rows[kernels.ROW_L] = self._l
            rows[kernels.ROW_HEIGHT] = self.end[:, 2] - self.start[:, 2]
            rows[kernels.ROW_H] = self.horizontal_tension
            rows[kernels.ROW_V] = self.vertical_force
            rows[kernels.ROW_L0] = self.unstretched_length
            rows[kernels.ROW_JAC:kernels.ROW_JAC + 6] = self.span_jacobian
            self._rows = rows
        return self._rows

    @property
    def guess(self) -> np.ndarray:
        """(H, V) per cable, to warm-start the next `solve` (`guess=`)."""
        return np.stack([self.horizontal_tension, self.vertical_force])

    @property
    def span_jacobian(self):
        """∂(l, h)/∂(H, V, L0) at the solution, (l_H, l_V, l_L, h_H, h_V, h_L)."""
        if self._jacobian is None and self._rows is not None:
            self._jacobian = tuple(self._rows[kernels.ROW_JAC:kernels.ROW_JAC + 6])
        if self._jacobian is None:
            self._jacobian = spans(self.horizontal_tension, self.vertical_force,
                                   self.unstretched_length, self.weight_per_length,
                                   self.compliance)[2]
        return self._jacobian

    @functools.cached_property
    def _derivatives(self):
        """∂(H, V)/∂d (d = end − start) and ∂(H, V)/∂L0, by the implicit-function theorem on
        Irvine's equations, and ∂ force_on_start / ∂d, ∂ force_on_start / ∂L0."""
        H = self.horizontal_tension
        l_H, l_V, l_L, h_H, h_V, h_L = self.span_jacobian
        m, e_h = l_H.size, self._e_h
        det = l_H * h_V - l_V * h_H
        inv = np.empty((m, 2, 2))
        inv[:, 0, 0], inv[:, 0, 1], inv[:, 1, 0], inv[:, 1, 1] = h_V, -l_V, -h_H, l_H
        inv /= det[:, None, None]
        dspan = np.zeros((m, 2, 3))
        dspan[:, 0, :] = e_h
        dspan[:, 1, 2] = 1.0
        dHV_dd = inv @ dspan
        dHV_dL = -(inv @ np.stack([l_L, h_L], -1)[..., None])[..., 0]
        projector = np.zeros((m, 3, 3))
        projector[:, :2, :2] = np.eye(2) - e_h[:, :2, None] * e_h[:, None, :2]
        dF_dd = (e_h[:, :, None] * dHV_dd[:, 0, None, :] + _EZ[None, :, None]
                 * dHV_dd[:, 1, None, :] + (H / self._l)[:, None, None] * projector)
        dF_dL = e_h * dHV_dL[:, 0, None] + _EZ * dHV_dL[:, 1, None]
        return dHV_dd, dHV_dL, dF_dd, dF_dL

    @property
    def stiffness(self) -> np.ndarray:
        """K = −∂ force_on_start / ∂ start (m, 3, 3), N/m: the cable's stiffness at its start."""
        return self._derivatives[2]

    @property
    def d_force_d_length(self) -> np.ndarray:
        """∂ force_on_start / ∂ L0 (m, 3), N/m."""
        return self._derivatives[3]

    @property
    def d_hv_d_length(self) -> np.ndarray:
        """∂(H, V) / ∂ L0 (m, 2), N/m."""
        return self._derivatives[1]

    @property
    def d_tension_at_end_d_start(self) -> np.ndarray:
        """∂ tension_at_end / ∂ start (m, 3), N/m."""
        dHV_dd = self._derivatives[0]
        H, VB = self.horizontal_tension, self._VB
        return -(H[:, None] * dHV_dd[:, 0] + VB[:, None] * dHV_dd[:, 1]) / _values(
            self.tension_at_end)[:, None]

    @property
    def d_tension_at_end_d_length(self) -> np.ndarray:
        """∂ tension_at_end / ∂ L0 (m,), N/m."""
        dHV_dL = self._derivatives[1]
        H, VB = self.horizontal_tension, self._VB
        return (H * dHV_dL[:, 0] + VB * (dHV_dL[:, 1] + self.weight_per_length)) / _values(
            self.tension_at_end)

    def _propagate(self, gd, gL):
        """Make the forces and tensions AutoDiffXd, from the derivatives gd (m, 3, n) of
        end − start and gL (m, n) of L0."""
        dHV_dd, dHV_dL, dF_dd, dF_dL = self._derivatives
        w, H, V, VB = self.weight_per_length, self.horizontal_tension, self.vertical_force, \
            self._VB
        dHV = dHV_dd @ gd + dHV_dL[..., None] * gL[:, None, :]
        gF = dF_dd @ gd + dF_dL[..., None] * gL[:, None, :]
        gF_end = -gF
        gF_end[:, 2, :] -= _column(w) * gL
        TA, TB = self.tension_at_start, self.tension_at_end
        gTA = (H[:, None] * dHV[:, 0] + V[:, None] * dHV[:, 1]) / TA[:, None]
        gTB = (H[:, None] * dHV[:, 0]
               + VB[:, None] * (dHV[:, 1] + _column(w) * gL)) / TB[:, None]
        self.force_on_start = _autodiff(self.force_on_start, gF)
        self.force_on_end = _autodiff(self.force_on_end, gF_end)
        self.tension_at_start = _autodiff(TA, gTA)
        self.tension_at_end = _autodiff(TB, gTB)

    def _coordinates(self, s):
        """(x, y) in the cable's plane at unstretched arc lengths s (m, n) from the start."""
        H = self.horizontal_tension[:, None]
        V = self.vertical_force[:, None]
        w, c = _column(self.weight_per_length), self.compliance
        Vs = V + w * s
        TA = np.sqrt(H * H + V * V)
        Ts = np.sqrt(H * H + Vs * Vs)
        x = H * s * c + H * _asinh_difference(V, Vs, H, TA, Ts, w * s) / w
        y = (V * s + 0.5 * w * s * s) * c + s * (V + Vs) / (TA + Ts)
        return x, y

    def points(self, n: int = 50) -> np.ndarray:
        """n points along each cable from start to end, equally spaced in unstretched length,
        (m, n, 3)."""
        s = self.unstretched_length[:, None] * np.linspace(0.0, 1.0, int(n))[None, :]
        x, y = self._coordinates(s)
        return (self.start[:, None, :] + x[..., None] * self._e_h[:, None, :]
                + y[..., None] * _EZ)

    @property
    def lowest_height(self) -> np.ndarray:
        """The height of each cable's lowest point (m): where V + w s = 0 if that lies on it,
        else its lower end."""
        s = np.clip(-self.vertical_force / self.weight_per_length, 0.0,
                    self.unstretched_length)[:, None]
        _, y = self._coordinates(s)
        return self.start[:, 2] + y[:, 0]

    @property
    def sag(self) -> np.ndarray:
        """The largest vertical distance from the chord down to the cable (m, ≥ 0), at the point
        where the cable is parallel to the chord, V + w s = H h / l."""
        H, V, w = self.horizontal_tension, self.vertical_force, self.weight_per_length
        slope = (self.end[:, 2] - self.start[:, 2]) / self._l
        s = np.clip((H * slope - V) / w, 0.0, self.unstretched_length)[:, None]
        x, y = self._coordinates(s)
        return np.maximum(slope * x[:, 0] - y[:, 0], 0.0)


def load_rotations(load) -> np.ndarray:
    """R (k, 3, 3), world → load frame, for loads q (k, 3): a rotation taking "up", −q̂, to e_z.
    Rodrigues' formula for the smallest such rotation, R = I + [v]× + [v]×² / (1 + c) with
    v = u × e_z, c = u_z (u = −q̂), preceded by a half-turn about x when c < 0 (so that 1 + c
    stays ≥ 1). Any R with R(−q̂) = e_z gives the same cable: the hanging catenary depends on its
    end points only through their distances along and across "down" (module docstring)."""
    up = -load / np.linalg.norm(load, axis=1)[:, None]
    flip = up[:, 2] < 0.0
    half_turn = np.where(flip[:, None, None], np.diag([1.0, -1.0, -1.0]), np.eye(3))
    u = (half_turn @ up[:, :, None])[:, :, 0]
    v = np.cross(u, _EZ)
    cross = np.zeros((u.shape[0], 3, 3))
    cross[:, 0, 1], cross[:, 0, 2], cross[:, 1, 2] = -v[:, 2], v[:, 1], -v[:, 0]
    cross -= np.swapaxes(cross, 1, 2)
    R = np.eye(3) + cross + cross @ cross / (1.0 + u[:, 2])[:, None, None]
    return R @ half_turn


class LoadedCatenarySolution:
    """The elastic catenaries of m cables under a distributed load q per unstretched metre off
    −e_z (`ElasticCatenary(load_per_length=q)`), with the fields of `CatenarySolution` in world
    coordinates: each cable is `local`, the hanging catenary of weight |q| solved in its load
    frame (R q = −|q| e_z, `load_rotations`), turned back by Rᵀ.

    `horizontal_tension` and `vertical_force` (and `guess`, `span_jacobian`, `d_hv_d_length`) are
    the load frame's: the components across and against q. `sag` is measured along q, from the
    chord in the plane of the chord and q; `lowest_height` is the lowest world z of the cable."""

    def __init__(self, local: CatenarySolution, rotations, start, end, load_per_length):
        self.local, self._R = local, rotations
        self.start, self.end = start, end
        self.load_per_length = load_per_length
        self.unstretched_length = local.unstretched_length
        self.weight_per_length, self.compliance = local.weight_per_length, local.compliance
        self.horizontal_tension, self.vertical_force = (local.horizontal_tension,
                                                        local.vertical_force)
        self.force_on_start = self._world(local.force_on_start)
        self.force_on_end = self._world(local.force_on_end)
        self.tension_at_start, self.tension_at_end = local.tension_at_start, local.tension_at_end

    def _world(self, vectors):
        """Load-frame vectors (m, 3) in world coordinates, Rᵀ v (float or AutoDiffXd)."""
        return (vectors[:, None, :] @ self._R)[:, 0, :]

    @property
    def guess(self) -> np.ndarray:
        return self.local.guess

    @property
    def span_jacobian(self):
        return self.local.span_jacobian

    @property
    def stiffness(self) -> np.ndarray:
        """K = −∂ force_on_start / ∂ start (m, 3, 3), N/m, world: Rᵀ K_local R."""
        return np.swapaxes(self._R, 1, 2) @ self.local.stiffness @ self._R

    @property
    def d_force_d_length(self) -> np.ndarray:
        return self._world(self.local.d_force_d_length)

    @property
    def d_hv_d_length(self) -> np.ndarray:
        return self.local.d_hv_d_length

    @property
    def d_tension_at_end_d_start(self) -> np.ndarray:
        return self._world(self.local.d_tension_at_end_d_start)

    @property
    def d_tension_at_end_d_length(self) -> np.ndarray:
        return self.local.d_tension_at_end_d_length

    @property
    def sag(self) -> np.ndarray:
        return self.local.sag

    def points(self, n: int = 50) -> np.ndarray:
        """n points along each cable from start to end, equally spaced in unstretched length,
        (m, n, 3), world."""
        return self.local.points(n) @ self._R

    @property
    def lowest_height(self) -> np.ndarray:
        """The lowest world z of each cable (m): at an end or where the tangent, along
        (H, V + |q| s) in the load frame, is horizontal in the world, H a + (V + |q| s) b = 0
        (a, b the world z of the load frame's e_h and e_z)."""
        local, R = self.local, self._R
        H, V, w = local.horizontal_tension, local.vertical_force, local.weight_per_length
        a = np.broadcast_to((R[:, :, 2] * local._e_h).sum(axis=1), H.shape)
        b = np.broadcast_to(R[:, 2, 2], H.shape)
        level = b != 0.0
        s = -(H * a / np.where(level, b, 1.0) + V) / w
        s = np.where(level, np.clip(s, 0.0, local.unstretched_length), 0.0)
        x, y = local._coordinates(s[:, None])
        turn = self.start[:, 2] + a * x[:, 0] + b * y[:, 0]
        return np.minimum(turn, np.minimum(self.start[:, 2], self.end[:, 2]))


class ElasticCatenary:
    """A rope with weight `weight_per_length` w (N per unstretched metre) and axial stiffness
    `axial_stiffness` EA (N; `np.inf` for an inextensible cable), as an elastic catenary (Irvine
    1981; module docstring). It reduces to the paper's straight cable (eq. 4) as w → 0 and to the
    inextensible catenary y = a cosh(x / a) + c as EA → ∞.

    `load_per_length` q = (q_x, q_y, q_z), N per unstretched metre, one row (3,) for every cable
    or one per cable (m, 3), is the whole distributed load (weight and steady wind together); it
    replaces (0, 0, −w) in the statics, and w stays the rope's own weight. A load along −z of one
    size takes the vertical path (the compiled kernel) with w = −q_z; any other load is solved in
    each cable's load frame (`LoadedCatenarySolution`) by the numpy path, not the kernel."""

    def __init__(self, weight_per_length: float, axial_stiffness: float = np.inf,
                 load_per_length=None):
        self.weight_per_length = positive_number(weight_per_length, "weight_per_length", "N/m")
        if not (isinstance(axial_stiffness, (int, float, np.floating)) and not isinstance(
                axial_stiffness, bool) and axial_stiffness > 0.0):
            raise InputError(f"axial_stiffness = {axial_stiffness!r}: must be a positive number "
                             "(N), or inf for an inextensible cable")
        self.axial_stiffness = float(axial_stiffness)
        self.compliance = 1.0 / self.axial_stiffness
        self.load_per_length = None if load_per_length is None else _load(load_per_length)
        self._vertical = self._frames = None
        if self.load_per_length is not None:
            rows = self.load_per_length.reshape(-1, 3)
            if (rows[:, :2] == 0.0).all() and (rows[:, 2] == rows[0, 2]).all() \
                    and rows[0, 2] < 0.0:
                if -rows[0, 2] != self.weight_per_length:
                    self._vertical = ElasticCatenary(-rows[0, 2], axial_stiffness)
            else:
                size = np.linalg.norm(rows, axis=1)
                self._frames = (load_rotations(rows), _LoadFrame(
                    size[0] if self.load_per_length.ndim == 1 else size, self.axial_stiffness))

    def __repr__(self):
        load = "" if self.load_per_length is None else \
            f", load_per_length={self.load_per_length.tolist()!r}"
        return (f"ElasticCatenary(weight_per_length={self.weight_per_length!r}, "
                f"axial_stiffness={self.axial_stiffness!r}{load})")

    def _rotations(self, m):
        """The load frames' rotations for m cables (`load_rotations`)."""
        R = self._frames[0]
        if R.shape[0] not in (1, m):
            raise InputError(f"load_per_length: {R.shape[0]} rows for {m} cables; must be one "
                             "row (q_x, q_y, q_z) for every cable or one per cable (N/m)")
        return R

    def _solve_loaded(self, start, end, lengths, guess) -> LoadedCatenarySolution:
        """`solve` under a load off −z: the hanging catenary in each cable's load frame."""
        p, q, L0 = self._inputs(start, end, lengths)
        m = L0.shape[0]
        R = self._rotations(m)
        if any(np.asarray(x).dtype == object for x in (start, end, lengths)):
            p = np.broadcast_to(np.asarray(start).reshape(-1, 3), (m, 3))
            q = np.broadcast_to(np.asarray(end).reshape(-1, 3), (m, 3))
            L0 = np.broadcast_to(np.asarray(lengths).reshape(-1), (m,))
        if isinstance(guess, LoadedCatenarySolution):
            guess = guess.local
        elif isinstance(guess, CatenarySolution):
            guess = None
        local = self._frames[1].solve((R @ p[:, :, None])[:, :, 0], (R @ q[:, :, None])[:, :, 0],
                                      L0, guess)
        return LoadedCatenarySolution(local, R, p, q, self.load_per_length)

    def _inputs(self, start, end, unstretched_length):
        if (type(start) is np.ndarray and type(end) is np.ndarray
                and type(unstretched_length) is np.ndarray and start.dtype == float
                and end.dtype == float and unstretched_length.dtype == float
                and start.ndim == 2 and start.shape == end.shape and start.shape[1] == 3
                and unstretched_length.shape == start.shape[:1]):
            if np.isfinite(start.sum() + end.sum()) and unstretched_length.min() > 0.0 \
                    and np.isfinite(unstretched_length.sum()):
                return start, end, unstretched_length
        start_v, end_v = _values(start), _values(end)
        m = max(start_v.reshape(-1, 3).shape[0] if start_v.size else 0,
                end_v.reshape(-1, 3).shape[0] if end_v.size else 0)
        L0 = _values(unstretched_length, "unstretched_length").reshape(-1)
        if start_v.ndim not in (1, 2) or start_v.shape[-1] != 3 or end_v.ndim not in (1, 2) \
                or end_v.shape[-1] != 3:
            raise InputError(f"start, end: must be points (3,) or (m, 3) (m), got shapes "
                             f"{start_v.shape} and {end_v.shape}")
        m = max(m, L0.size)
        try:
            start_v = np.broadcast_to(start_v.reshape(-1, 3), (m, 3)).copy()
            end_v = np.broadcast_to(end_v.reshape(-1, 3), (m, 3)).copy()
            L0 = np.broadcast_to(L0, (m,)).copy()
        except ValueError:
            raise InputError(f"start, end, unstretched_length: shapes {start_v.shape}, "
                             f"{end_v.shape}, {L0.shape} do not fit m cables") from None
        if not (np.all(np.isfinite(start_v)) and np.all(np.isfinite(end_v))):
            raise InputError("start, end: must be finite (m)")
        if not (np.all(np.isfinite(L0)) and np.all(L0 > 0.0)):
            raise InputError(f"unstretched_length = {L0.tolist()}: must be positive numbers (m)")
        return start_v, end_v, L0

    def solve(self, start, end, unstretched_length, guess=None) -> CatenarySolution:
        """The catenary of each cable from `start` (its end-effector end, (3,) or (m, 3)) to `end`
        (its pulley) with unstretched length L0 (m,). `guess`: a previous solution (its
        derivatives predict the new one) or its `guess` (H, V).
        AutoDiffXd inputs give AutoDiffXd forces and tensions (by the implicit-function theorem on
        Irvine's equations). Float inputs take the compiled kernel (`catenary_kernels`); under a
        load off −z (`load_per_length`) it is a `LoadedCatenarySolution` of the numpy path."""
        if self._vertical is not None:
            return self._vertical.solve(start, end, unstretched_length, guess)
        if self._frames is not None:
            return self._solve_loaded(start, end, unstretched_length, guess)
        if JIT:
            solution = self._solve_compiled(start, end, unstretched_length, guess)
            if solution is not None:
                return solution
        p, q, L0 = self._inputs(start, end, unstretched_length)
        w, c = self.weight_per_length, self.compliance
        d = q - p
        l = np.hypot(d[:, 0], d[:, 1])
        h = d[:, 2]
        chord = np.hypot(l, h)
        if chord.min() <= 0.0:
            raise InputError(f"start, end: cables {np.flatnonzero(chord <= 0.0).tolist()} have "
                             "coincident ends")
        l = np.maximum(l, VERTICAL_CHORD * chord)
        if c == 0.0 and (L0 <= chord).any():
            bad = np.flatnonzero(L0 <= chord)
            raise InputError(f"unstretched_length = {L0[bad].tolist()}: an inextensible cable "
                             f"must be longer than its chord {chord[bad].tolist()} (cables "
                             f"{bad.tolist()})")
        if isinstance(guess, CatenarySolution) and guess.start.shape == p.shape:
            # first-order prediction from the previous solution's span Jacobian: the change of
            # (l, h) less what the change of L0 gives, through ∂(l, h)/∂(H, V)
            l_H, l_V, l_L, h_H, h_V, h_L = guess.span_jacobian
            dL = L0 - guess.unstretched_length
            r1 = l - guess._l - l_L * dL
            r2 = h - (guess.end[:, 2] - guess.start[:, 2]) - h_L * dL
            det = l_H * h_V - l_V * h_H
            H = guess.horizontal_tension + (h_V * r1 - l_V * r2) / det
            V = guess.vertical_force + (l_H * r2 - h_H * r1) / det
            if H.min() <= 0.0:
                H, V = guess.horizontal_tension, guess.vertical_force
        elif guess is not None and np.shape(guess) == (2, p.shape[0]) and guess[0].min() > 0.0:
            H, V = guess[0], guess[1]
        else:
            H, V = initial_guess(l, h, L0, w, c)
        H, V, jac = _newton(l, h, L0, w, c, H, V)
        return self._solution(start, end, unstretched_length, p, q, L0, l, H, V, jac)

    def _solve_compiled(self, start, end, lengths, guess):
        """`solve` by `catenary_kernels.solve_into` for float inputs; None for AutoDiffXd inputs
        and for inputs the numpy path rejects (it raises the error)."""
        if (type(start) is np.ndarray and type(end) is np.ndarray and type(lengths) is np.ndarray
                and start.dtype == float and end.dtype == float and lengths.dtype == float
                and start.ndim == 2 and start.shape == end.shape and start.shape[1] == 3
                and lengths.shape == start.shape[:1] and start.flags.c_contiguous
                and end.flags.c_contiguous and lengths.flags.c_contiguous):
            p, q, L0 = start, end, lengths
        else:
            if any(np.asarray(x).dtype == object for x in (start, end, lengths)):
                return None
            p, q, L0 = self._inputs(start, end, lengths)
        p, q, L0 = _writable(p), _writable(q), _writable(L0)
        m = L0.shape[0]
        if isinstance(guess, CatenarySolution) and guess.start.shape == p.shape:
            previous = guess.rows
        elif guess is not None and np.shape(guess) == (2, m):
            previous = np.ascontiguousarray(guess, dtype=float)
        else:
            previous = _NO_GUESS
        rows = np.empty((kernels.NUM_ROWS, m))
        vectors = np.empty((3, m, 3))
        status = kernels.solve_into(p, q, L0, self.weight_per_length, self.compliance, previous,
                                    rows, vectors)
        if status == kernels.OK:
            return CatenarySolution._from_kernel(p, q, L0, self.weight_per_length,
                                                 self.compliance, rows, vectors)
        if status == kernels.NOT_CONVERGED:
            norm = rows[kernels.ROW_NORM]
            bad = np.flatnonzero(norm > rows[kernels.ROW_TOL])
            raise CatenaryError(f"the catenary of cables {bad.tolist()} did not converge "
                                f"(span residual {norm[bad].max():.3g} m)")
        return None

    def _solution(self, start, end, lengths, p, q, L0, l, H, V, jac=None):
        solution = CatenarySolution(p, q, L0, self.weight_per_length, self.compliance, l, H, V,
                                    jac)
        n = 0 if p is start and q is end and L0 is lengths else _num_derivatives(
            start, end, lengths)
        if n:
            m = p.shape[0]
            gd = (np.broadcast_to(_gradients(end, n).reshape(-1, 3, n), (m, 3, n))
                  - np.broadcast_to(_gradients(start, n).reshape(-1, 3, n), (m, 3, n)))
            gL = np.broadcast_to(_gradients(lengths, n).reshape(-1, n), (m, n))
            solution._propagate(gd, gL)
        return solution

    def unstretched_length(self, start, end, tension, at: str = "end",
                           max_iterations: int = 200) -> np.ndarray:
        """The inverse: the unstretched length L0 (m,) that gives `tension` (N, (m,) or one) at
        the cable's `at` end ("end": the pulley, what the winch sees; "start": the end-effector).

        The taut branch: of the two lengths that give a tension above the least one a cable
        between these points can have (a short taut cable and a long hanging one), the shorter.
        Newton's method on L0 from the straight stretched cable, L0 = chord / (1 + T / EA)."""
        if at not in ("end", "start"):
            raise InputError(f"at = {at!r}: must be one of end, start")
        p, q, _ = self._inputs(start, end, 1.0)
        m = p.shape[0]
        wanted = np.broadcast_to(np.asarray(tension, dtype=float).reshape(-1), (m,)).copy() \
            if np.size(tension) in (1, m) else None
        if wanted is None or not (np.all(np.isfinite(wanted)) and np.all(wanted > 0.0)):
            raise InputError(f"tension = {tension!r}: must be 1 or {m} positive numbers (N)")
        chord = np.linalg.norm(q - p, axis=1)
        L0 = chord / (1.0 + wanted * self.compliance)
        if self.compliance == 0.0:
            L0 = chord * (1.0 + 1e-9)
        low, high = np.zeros(m), np.full(m, np.inf)
        guess = None
        for _ in range(max_iterations):
            s = self.solve(p, q, L0, guess)
            guess = s.guess
            if at == "end":
                T, dT = s.tension_at_end, s.d_tension_at_end_d_length
            else:
                T, dHV = s.tension_at_start, s.d_hv_d_length
                dT = (s.horizontal_tension * dHV[:, 0] + s.vertical_force * dHV[:, 1]) / T
            error = T - wanted
            # the catenary resolves the tension to about EA/L × its span tolerance
            done = np.abs(error) <= 1e-9 * wanted
            if np.all(done):
                return L0
            taut = dT < 0.0
            low = np.where(taut & (error > 0.0), L0, low)
            high = np.where(taut & (error > 0.0), high, L0)
            newton = L0 - error / np.where(taut, dT, -1.0)
            inside = taut & (newton > low) & (newton < high)
            middle = np.where(np.isfinite(high), 0.5 * (low + high), 1.5 * L0)
            L0 = np.where(done, L0, np.where(inside, newton, middle))
            closed = (high - low <= 1e-12 * L0) & (error > 0.0)
            if closed.any():
                bad = np.flatnonzero(closed)
                raise InputError(f"tension = {wanted[bad].tolist()} N at the {at}: below the "
                                 f"least tension {T[bad].tolist()} N that cables {bad.tolist()} "
                                 "can have between these points")
        raise CatenaryError(f"the unstretched lengths for tension {wanted.tolist()} N did not "
                            "converge")

    def solve_for_horizontal_tension(self, start, end, horizontal_tension,
                                     guess=None) -> CatenarySolution:
        """The catenary between `start` and `end` (float (m, 3)) whose horizontal tension is H
        (m,): Irvine's two equations solved for (V, L0) instead of (H, V). One cable between two
        points has exactly one catenary for each H > 0 (the family from hanging, H → 0, to
        stretched straight, H → ∞). `guess`: (V, L0) of a previous call, (2, m). Float arrays
        take the compiled kernel (`catenary_kernels`). Under a load off −z, H is the tension's
        component across the load (`LoadedCatenarySolution`)."""
        if self._vertical is not None:
            return self._vertical.solve_for_horizontal_tension(start, end, horizontal_tension,
                                                               guess)
        if self._frames is not None:
            p, q, _ = self._inputs(start, end, 1.0)
            R = self._rotations(p.shape[0])
            local = self._frames[1].solve_for_horizontal_tension(
                (R @ p[:, :, None])[:, :, 0], (R @ q[:, :, None])[:, :, 0], horizontal_tension,
                guess)
            return LoadedCatenarySolution(local, R, p, q, self.load_per_length)
        if JIT:
            solution = self._horizontal_compiled(start, end, horizontal_tension, guess)
            if solution is not None:
                return solution
        p, q, _ = self._inputs(start, end, 1.0)
        H = np.broadcast_to(np.asarray(horizontal_tension, dtype=float), p.shape[:1]).copy()
        if not (np.all(np.isfinite(H)) and np.all(H > 0.0)):
            raise InputError(f"horizontal_tension = {H.tolist()}: must be positive numbers (N)")
        w, c = self.weight_per_length, self.compliance
        d = q - p
        chord = np.linalg.norm(d, axis=1)
        l = np.maximum(np.hypot(d[:, 0], d[:, 1]), VERTICAL_CHORD * chord)
        h = d[:, 2]
        if guess is not None and np.shape(guess) == (2, p.shape[0]):
            V, L0 = np.array(guess[0], dtype=float), np.array(guess[1], dtype=float)
        else:
            # The inextensible catenary of this H (a = H / w) or the straight stretched cable,
            # whichever is longer; V from its slope at the start.
            a = H / w
            half = np.minimum(l / (2.0 * a), 300.0)
            hanging = np.hypot(h, 2.0 * a * np.sinh(half))
            x0 = 0.5 * l - a * np.arcsinh(h / (2.0 * a * np.sinh(half)))
            straight = chord / (1.0 + H * chord / l * c)
            L0 = np.maximum(straight, hanging)
            V = np.where(hanging > straight, -H * np.sinh(np.clip(x0 / a, -300.0, 300.0)),
                         H * h / l - 0.5 * w * L0)

        def evaluate(V, L0, jacobian):
            x, y, jac = spans(H, V, L0, w, c, jacobian)
            return x - l, y - h, jac

        tol = RELATIVE_TOLERANCE * np.maximum(chord, L0)
        V, L0, jac, norm = _damped_newton(evaluate, V, L0, (1, 2), 1, 0.5, tol)
        if np.all(norm <= tol):
            return self._solution(p, q, L0, p, q, L0, l, H, V, jac)
        if guess is not None:
            return self.solve_for_horizontal_tension(p, q, H)
        bad = np.flatnonzero(norm > tol)
        raise CatenaryError(f"the catenary of cables {bad.tolist()} for horizontal tension "
                            f"{H[bad].tolist()} N did not converge")

    def _horizontal_compiled(self, start, end, H, guess):
        """`solve_for_horizontal_tension` by `catenary_kernels.solve_horizontal_into` for float
        (m, 3), (m, 3), (m,) arrays; None otherwise and for inputs the numpy path rejects."""
        if not (type(start) is np.ndarray and type(end) is np.ndarray and type(H) is np.ndarray
                and start.dtype == float and end.dtype == float and H.dtype == float
                and start.ndim == 2 and start.shape == end.shape and start.shape[1] == 3
                and H.shape == start.shape[:1] and start.flags.c_contiguous
                and end.flags.c_contiguous and H.flags.c_contiguous):
            return None
        start, end, H = _writable(start), _writable(end), _writable(H)
        m = H.shape[0]
        previous = (np.ascontiguousarray(guess, dtype=float)
                    if guess is not None and np.shape(guess) == (2, m) else _NO_GUESS)
        rows = np.empty((kernels.NUM_ROWS, m))
        vectors = np.empty((3, m, 3))
        status = kernels.solve_horizontal_into(start, end, H, self.weight_per_length,
                                               self.compliance, previous, rows, vectors)
        if status == kernels.OK:
            return CatenarySolution._from_kernel(start, end, rows[kernels.ROW_L0],
                                                 self.weight_per_length, self.compliance, rows,
                                                 vectors)
        if status == kernels.NOT_CONVERGED:
            bad = np.flatnonzero(rows[kernels.ROW_NORM] > rows[kernels.ROW_TOL])
            raise CatenaryError(f"the catenary of cables {bad.tolist()} for horizontal tension "
                                f"{H[bad].tolist()} N did not converge")
        return None


class _LoadFrame(ElasticCatenary):
    """The hanging catenary of weight |q| (a float or one per cable, (m,)) in the load frames:
    the numpy path only (the kernel takes one float w)."""

    def __init__(self, weight_per_length, axial_stiffness):
        self.weight_per_length = weight_per_length
        self.axial_stiffness = axial_stiffness
        self.compliance = 1.0 / axial_stiffness
        self.load_per_length = self._vertical = self._frames = None

    def _solve_compiled(self, start, end, lengths, guess):
        return None

    def _horizontal_compiled(self, start, end, H, guess):
        return None


def _load(value) -> np.ndarray:
    """`load_per_length` as a float (3,) or (m, 3) array of finite rows, none zero."""
    try:
        q = np.array(value, dtype=float)
    except (TypeError, ValueError):
        q = np.empty(0)
    if isinstance(value, bool) or q.ndim not in (1, 2) or q.shape[-1] != 3 or q.size == 0 \
            or not np.all(np.isfinite(q)) or not np.all(np.any(q.reshape(-1, 3) != 0.0, axis=1)):
        shown = value.tolist() if isinstance(value, np.ndarray) else value
        raise InputError(f"load_per_length = {shown!r}: must be 3 finite numbers (q_x, q_y, q_z), "
                         "or one such row per cable, none all zero (N per unstretched metre)")
    q.flags.writeable = False
    return q


def family_derivatives(solution: CatenarySolution):
    """Along the catenaries between fixed end points, parameterised by the horizontal tension H:
    d force_on_start / dH (m, 3), d tension_at_end / dH (m,) and dL0 / dH (m,)
    (from l(H, V, L0) and h(H, V, L0) held fixed)."""
    s = solution
    H, V, L0, w = s.horizontal_tension, s.vertical_force, s.unstretched_length, \
        s.weight_per_length
    l_H, l_V, l_L, h_H, h_V, h_L = s.span_jacobian
    det = l_V * h_L - l_L * h_V
    dV = -(h_L * l_H - l_L * h_H) / det
    dL = -(l_V * h_H - h_V * l_H) / det
    dF = s._e_h + dV[:, None] * _EZ
    VB = V + w * L0
    dT = (H + VB * (dV + w * dL)) / np.hypot(H, VB)
    return dF, dT, dL
