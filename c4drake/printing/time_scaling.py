"""Time scaling of a toolpath: when the end-effector is where, with the extrusion in step.

A print is a sequence of pieces, each from rest to rest:

- a **print chain**: consecutive printing moves of one layer (lines and arcs) whose corners are
  blended by fillet arcs, traversed at one rate v (the feed rate unless an arc or the chain's
  length forbids it) between two quintic-smoothstep ramps (`start_stop_progress`): the tangential
  acceleration stays within a_max (peak 15 v / (8 τ)) and the jerk within j_max (peak
  10 v / (√3 τ²)); the normal acceleration v² κ is kept within a_max by the fillet radius
  (r ≥ v² / a_max) and the arcs' rate (v ≤ √(a_max R)). The extrusion follows the arc length,
  Ė = ρ ṡ with ρ the move's E per metre, so the bead is uniform whatever the speed;
- a **travel line** (a move without extrusion): the time-optimal s(t) under the cable tension
  limits (`travel_bounds`: the largest and smallest s̈ that tensions in the box balance at each
  point, an LP per grid point) and a speed cap, found by the forward–backward (reachability)
  pass over a grid with constant s̈ per interval.

`PrintTrajectory` holds the pieces and is a trajectory config of the diagram (q_d, q̇_d, q̈_d of
the end-effector centre P, the orientation held at zero).
"""

import bisect
import copy
import dataclasses
import math

import numpy as np
from pydrake.solvers import ClpSolver, MathematicalProgram

from c4drake.errors import InputError
from c4drake.model.jit import ENABLED as JIT_ENABLED
from c4drake.model.tensions import check_bounds
from c4drake.model.trajectories import (PlanarPath, evaluate_planar_path, ramp_progress_scalar,
                                        start_stop_progress)
from c4drake.printing.time_scaling_compiled import evaluate_kernel, pack_pieces, wrench_kernel

#: Peaks of the quintic smoothstep σ(x) = 10x³ − 15x⁴ + 6x⁵: max σ' = 15/8, max |σ''| = 10/√3.
SMOOTHSTEP_PEAK_RATE = 15.0 / 8.0
SMOOTHSTEP_PEAK_ACCEL = 10.0 / math.sqrt(3.0)
#: The quintic smoothstep σ(x) = 10x³ − 15x⁴ + 6x⁵ as a polynomial: a ramp's speed fraction ṡ / v
#: (`ramp_progress_scalar`).
SMOOTHSTEP = np.polynomial.Polynomial([0.0, 0.0, 0.0, 10.0, -15.0, 6.0])
#: Two directions are tangent (no corner) below this angle (rad).
TANGENT_ANGLE = 1e-9
#: The travel LP's bound on |s̈| (m/s²), so that it is always bounded.
ACCELERATION_CAP = 100.0


def ramp_time(rate: float, max_acceleration: float, max_jerk: float) -> float:
    """The shortest smoothstep ramp to `rate` within the acceleration and jerk limits:
    τ = max(15 v / (8 a_max), √(10 v / (√3 j_max)))."""
    return max(SMOOTHSTEP_PEAK_RATE * rate / max_acceleration,
               math.sqrt(SMOOTHSTEP_PEAK_ACCEL * rate / max_jerk))


def limited_rate(rate: float, length: float, max_acceleration: float, max_jerk: float) -> float:
    """`rate`, lowered where needed so that both ramps fit in `length` (v τ(v) ≤ L):
    v ≤ √(8 L a_max / 15) and v ≤ (√3 L² j_max / 10)^(1/3)."""
    return min(rate, math.sqrt(length * max_acceleration / SMOOTHSTEP_PEAK_RATE),
               (length * length * max_jerk / SMOOTHSTEP_PEAK_ACCEL) ** (1.0 / 3.0))


def flow_polynomials(piece) -> list:
    """The flow fraction φ = ṡ / v of a print chain (`ChainPiece`) on its own clock τ as
    polynomials, [(τ_k, coefficients of φ in τ − τ_k, lowest first)] from τ = 0 on:
    φ = σ(τ / τ_r) − σ((τ − L / v) / τ_r), σ held at 0 below 0 and at 1 above 1 (the start
    ramp minus itself delayed, `start_stop_progress`); a step for ramps of no duration."""
    delay, ramp = piece.length / piece.rate, piece.ramp
    if ramp <= 0.0:
        return [(0.0, np.ones(1)), (delay, np.zeros(1))]
    cuts = sorted({0.0, ramp, delay, delay + ramp})
    out = []
    for a, b in zip(cuts[:-1], cuts[1:]):
        phi = np.polynomial.Polynomial([0.0])
        for sign, start in ((1.0, 0.0), (-1.0, delay)):
            x = (0.5 * (a + b) - start) / ramp
            if x >= 1.0:
                phi = phi + sign
            elif x > 0.0:
                phi = phi + sign * SMOOTHSTEP(np.polynomial.Polynomial([(a - start) / ramp,
                                                                        1.0 / ramp]))
        out.append((a, phi.coef))
    out.append((delay + ramp, np.zeros(1)))
    return out


# ---------------------------------------------------------------------------------------------
# Pieces
# ---------------------------------------------------------------------------------------------

@dataclasses.dataclass
class ChainPiece:
    """A planar chain of lines and arcs at height z (EE centre), traversed by the smoothstep
    start-stop profile at `rate` with ramps `ramp`; `density` E per metre of each segment,
    `lines` the G-code line of each segment, `deviation` the largest corner cut (m)."""

    path: PlanarPath
    z: float
    rate: float
    ramp: float
    density: np.ndarray
    lines: np.ndarray
    prints: bool
    layer: int
    deviation: float = 0.0
    kind: str = "chain"

    @property
    def length(self) -> float:
        return self.path.length

    @property
    def duration(self) -> float:
        return self.length / self.rate + self.ramp

    def progress(self, tau):
        return start_stop_progress(tau, self.rate, self.ramp, self.length)

    def evaluate(self, tau):
        s, sd, sdd = self.progress(tau)
        u = np.clip(s, 0.0, np.nextafter(self.length, 0.0))
        pxy, vxy, axy = evaluate_planar_path(self.path, u, sd, sdd)
        zeros = np.zeros_like(s)[..., None]
        return (np.concatenate([pxy, zeros + self.z], axis=-1),
                np.concatenate([vxy, zeros], axis=-1), np.concatenate([axy, zeros], axis=-1))

    def progress_scalar(self, tau: float):
        """`progress` at one float time (`math`, no numpy)."""
        s0, v0, a0 = ramp_progress_scalar(tau, self.rate, self.ramp)
        s1, v1, a1 = ramp_progress_scalar(tau - self.length / self.rate, self.rate, self.ramp)
        return s0 - s1, v0 - v1, a0 - a1

    def evaluate_rows(self, tau: float):
        """`evaluate` at one float time as three 3-tuples (the trajectory source's fast path):
        on the segment with start A, tangent e, normal n, curvature κ, at φ = κ w,
        p = A + e sin φ/κ + n (1 − cos φ)/κ (as `evaluate_planar_path`)."""
        s, sd, sdd = self.progress_scalar(tau)
        if not hasattr(self, "_rows"):
            self._rows = (self.path.breaks.tolist(), self.path.starts.tolist(),
                          self.path.tangents.tolist(), self.path.curvatures.tolist())
        breaks, starts, tangents, curvatures = self._rows
        u = min(max(s, 0.0), breaks[-1])
        k = min(max(bisect.bisect_right(breaks, u) - 1, 0), len(curvatures) - 1)
        w, kappa = u - breaks[k], curvatures[k]
        (ax, ay), (ex, ey) = starts[k], tangents[k]
        nx, ny = -ey, ex
        if kappa == 0.0:
            along, across, c, sn = w, 0.0, 1.0, 0.0
        else:
            phi = kappa * w
            c, sn = math.cos(phi), math.sin(phi)
            along, across = sn / kappa, 2.0 * math.sin(0.5 * phi) ** 2 / kappa
        tx, ty = ex * c + nx * sn, ey * c + ny * sn
        mx, my = nx * c - ex * sn, ny * c - ey * sn
        an = kappa * sd * sd
        return ((ax + ex * along + nx * across, ay + ey * along + ny * across, self.z),
                (tx * sd, ty * sd, 0.0), (tx * sdd + an * mx, ty * sdd + an * my, 0.0))

    def extrusion(self, tau):
        """(E laid since the piece's start, Ė) at local times `tau`."""
        s, sd, _ = self.progress(tau)
        breaks = self.path.breaks
        k = np.clip(np.searchsorted(breaks, s, side="right") - 1, 0, len(self.density) - 1)
        cumulative = np.concatenate([[0.0], np.cumsum(self.density * np.diff(breaks))])
        return cumulative[k] + self.density[k] * (s - breaks[k]), self.density[k] * sd

    def line_at(self, tau):
        s, _, _ = self.progress(tau)
        k = np.clip(np.searchsorted(self.path.breaks, s, side="right") - 1, 0,
                    len(self.lines) - 1)
        return self.lines[k]


@dataclasses.dataclass
class TravelPiece:
    """A straight travel from `start` along the unit `direction` for `length` (EE centre), with
    s̈ = `accelerations[i]` on [times[i], times[i+1]] from s = `s[i]`, ṡ = `speeds[i]`."""

    start: np.ndarray
    direction: np.ndarray
    length: float
    times: np.ndarray
    s: np.ndarray
    speeds: np.ndarray
    accelerations: np.ndarray
    layer: int
    line: int
    constant_speed_duration: float = math.nan
    prints: bool = False
    kind: str = "travel"

    @property
    def duration(self) -> float:
        return float(self.times[-1])

    def progress(self, tau):
        tau = np.clip(np.asarray(tau, dtype=float), 0.0, self.duration)
        i = np.clip(np.searchsorted(self.times, tau, side="right") - 1, 0,
                    len(self.accelerations) - 1)
        dt = tau - self.times[i]
        a = self.accelerations[i]
        inside = (np.asarray(tau) < self.duration)
        s = np.minimum(self.s[i] + self.speeds[i] * dt + 0.5 * a * dt * dt, self.length)
        return s, np.where(inside, self.speeds[i] + a * dt, 0.0), np.where(inside, a, 0.0)

    def evaluate(self, tau):
        s, sd, sdd = self.progress(tau)
        e = self.direction
        return (self.start + s[..., None] * e, sd[..., None] * e, sdd[..., None] * e)

    def evaluate_rows(self, tau: float):
        """`evaluate` at one float time as three 3-tuples (`math`, no numpy)."""
        if not hasattr(self, "_rows"):
            self._rows = (self.times.tolist(), self.s.tolist(), self.speeds.tolist(),
                          self.accelerations.tolist(), self.start.tolist(),
                          self.direction.tolist())
        times, s_grid, speeds, accels, (x, y, z), (ex, ey, ez) = self._rows
        if tau >= times[-1]:
            s, sd, sdd = self.length, 0.0, 0.0
        else:
            tau = max(tau, 0.0)
            i = min(bisect.bisect_right(times, tau) - 1, len(accels) - 1)
            dt, sdd = tau - times[i], accels[i]
            s, sd = min(s_grid[i] + speeds[i] * dt + 0.5 * sdd * dt * dt, self.length), \
                speeds[i] + sdd * dt
        return ((x + ex * s, y + ey * s, z + ez * s), (ex * sd, ey * sd, ez * sd),
                (ex * sdd, ey * sdd, ez * sdd))

    def extrusion(self, tau):
        zero = np.zeros_like(np.asarray(tau, dtype=float))
        return zero, zero

    def line_at(self, tau):
        return np.full(np.shape(tau), self.line)


# ---------------------------------------------------------------------------------------------
# Print chains
# ---------------------------------------------------------------------------------------------

def _tangent(move, at_end: bool) -> np.ndarray:
    """Unit horizontal tangent of a move at its start or end."""
    a, b = np.asarray(move.start[:2]), np.asarray(move.end[:2])
    if move.kind == "line":
        d = b - a
        return d / np.linalg.norm(d)
    c = np.asarray(move.centre)
    p = b if at_end else a
    r = (p - c) / np.linalg.norm(p - c)
    left = np.array([-r[1], r[0]])
    return left if move.sweep > 0 else -left


def _turn(e_in, e_out) -> float:
    return math.atan2(e_in[0] * e_out[1] - e_in[1] * e_out[0], float(e_in @ e_out))


def split_chains(moves, feed_radius):
    """Group consecutive printing moves (same feed, joined end to start) into chains, breaking
    at corners that cannot be blended: a corner at an arc, or one whose fillet of radius
    `feed_radius(move)` does not fit in half of each adjacent line. Returns lists of moves."""
    chains = []
    for move in moves:
        if chains:
            last = chains[-1][-1]
            joined = (last.end == move.start and last.feed == move.feed)
            if joined:
                delta = _turn(_tangent(last, True), _tangent(move, False))
                if abs(delta) > TANGENT_ANGLE:
                    lines = last.kind == "line" and move.kind == "line"
                    setback = feed_radius(move) * math.tan(0.5 * abs(delta))
                    joined = lines and abs(delta) < math.pi - 1e-6 and setback <= 0.5 * min(
                        last.length, move.length)
            if joined:
                chains[-1].append(move)
                continue
        chains.append([move])
    return chains


def chain_piece(moves, offset, radius, max_acceleration, max_jerk, layer) -> ChainPiece:
    """The `ChainPiece` of one chain of `split_chains` (file coordinates + `offset` → EE centre),
    corners blended by fillets of `radius`."""
    n = len(moves)
    delta = [_turn(_tangent(moves[i], True), _tangent(moves[i + 1], False))
             for i in range(n - 1)]
    setback = [radius * math.tan(0.5 * abs(d)) if abs(d) > TANGENT_ANGLE else 0.0
               for d in delta]
    starts, tangents, curvatures, lengths, density, lines = [], [], [], [], [], []
    off = np.asarray(offset[:2])
    for i, m in enumerate(moves):
        rho = m.extrusion / m.length
        trim0 = setback[i - 1] if i > 0 else 0.0
        trim1 = setback[i] if i < n - 1 else 0.0
        if m.kind == "line":
            e = _tangent(m, False)
            starts.append(np.asarray(m.start[:2]) + off + trim0 * e)
            tangents.append(e)
            curvatures.append(0.0)
            lengths.append(m.length - trim0 - trim1)
        else:
            starts.append(np.asarray(m.start[:2]) + off)
            tangents.append(_tangent(m, False))
            curvatures.append(math.copysign(1.0 / m.radius, m.sweep))
            lengths.append(m.length)
        density.append(rho)
        lines.append(m.line)
        if i < n - 1 and setback[i] > 0.0:
            e = _tangent(m, True)
            starts.append(np.asarray(m.end[:2]) + off - setback[i] * e)
            tangents.append(e)
            curvatures.append(math.copysign(1.0 / radius, delta[i]))
            lengths.append(radius * abs(delta[i]))
            density.append(rho)
            lines.append(m.line)
    tangents = np.array(tangents)
    breaks = np.concatenate([[0.0], np.cumsum(lengths)])
    path = PlanarPath(np.array(starts), tangents, np.stack([-tangents[:, 1], tangents[:, 0]], 1),
                      np.array(curvatures), breaks)
    rate = min(m.feed for m in moves)
    arcs = [m.radius for m in moves if m.kind == "arc"]
    if arcs:
        rate = min(rate, math.sqrt(max_acceleration * min(arcs)))
    rate = limited_rate(rate, path.length, max_acceleration, max_jerk)
    deviation = max([radius * (1.0 / math.cos(0.5 * abs(d)) - 1.0)
                     for d, s in zip(delta, setback) if s > 0.0], default=0.0)
    return ChainPiece(path, moves[0].start[2] + offset[2], rate,
                      ramp_time(rate, max_acceleration, max_jerk), np.array(density),
                      np.array(lines), moves[0].prints, layer, deviation)


# ---------------------------------------------------------------------------------------------
# Travel: time-optimal under the tension limits
# ---------------------------------------------------------------------------------------------

class TravelBoundsLP:
    """max / min s̈ such that J T = w₀ + s̈ b with t_min + δ ≤ T ≤ t_max − δ (eq. 3 along a
    line: w = m [s̈ e − g ; r_CG × (s̈ e − g)] − W_R, so b = m [e ; r_CG × e]); a Drake LP built
    once (Clp), its equality and cost updated per point. `t_min`, `t_max`: one value each or
    one per cable (`c4drake.model.tensions.check_bounds`); `margin` δ (N, a box it empties gives no
    s̈: nan)."""

    def __init__(self, num_cables, t_min, t_max, max_acceleration=ACCELERATION_CAP,
                 margin=0.0):
        t_min, t_max = check_bounds(t_min, t_max, num_cables)
        t_min, t_max = t_min + margin, t_max - margin
        prog = self._prog = MathematicalProgram()
        self._T = prog.NewContinuousVariables(num_cables, "T")
        self._a = prog.NewContinuousVariables(1, "a")
        x = np.concatenate([self._T, self._a])
        self._eq = prog.AddLinearEqualityConstraint(np.zeros((6, num_cables + 1)), np.zeros(6),
                                                    x)
        prog.AddBoundingBoxConstraint(t_min, t_max, self._T)
        prog.AddBoundingBoxConstraint(-max_acceleration, max_acceleration, self._a)
        self._cost = prog.AddLinearCost([-1.0], 0.0, self._a)
        self._solver = ClpSolver()

    def bounds(self, J, w0, b):
        """(a_low, a_high), or (nan, nan) when no s̈ is feasible."""
        self._eq.evaluator().UpdateCoefficients(np.column_stack([J, -b]), w0)
        out = []
        for sign in (1.0, -1.0):
            self._cost.evaluator().UpdateCoefficients([-sign], 0.0)
            result = self._solver.Solve(self._prog)
            out.append(float(result.GetSolution(self._a)[0]) if result.is_success() else math.nan)
        return out[1], out[0]


def travel_bounds(geometry, points, direction, mass, cg_offset, base_wrench, t_min, t_max,
                  margin, max_acceleration=ACCELERATION_CAP):
    """(a_low, a_high) (N,) at each point of a straight travel: the s̈ range the tensions in
    [t_min + margin, t_max − margin] can give (`TravelBoundsLP`), within ±`max_acceleration`;
    `base_wrench` (6,) w₀, the wrench at rest (eq. 3 with the external wrench); `t_min`,
    `t_max` one value each or one per cable (`c4drake.model.tensions.check_bounds`)."""
    lp = TravelBoundsLP(geometry.num_cables, t_min, t_max, max_acceleration, margin)
    e = np.asarray(direction, dtype=float)
    b = mass * np.concatenate([e, np.cross(cg_offset, e)])
    Js = geometry.jacobians(points)
    bounds = np.array([lp.bounds(J, base_wrench, b) for J in Js])
    return bounds[:, 0], bounds[:, 1]


def reachability_profile(length, a_low, a_high, speed_cap):
    """Time-optimal s(t) on the grid s_i = i L / N (N + 1 = len(a_low)) from rest to rest with
    s̈ in [a_low, a_high] (each interval: the tighter bound of its two ends) and ṡ ≤ speed_cap:
    the forward pass at the largest s̈, the backward pass at the smallest (x = ṡ²).
    Returns (times, s, speeds, accelerations) or None if a grid point allows no s̈ ≈ 0."""
    n = len(a_low) - 1
    if np.any(~np.isfinite(a_low)) or np.any(a_low > 0.0) or np.any(a_high < 0.0):
        return None
    ds = length / n
    hi = np.minimum(a_high[:-1], a_high[1:])
    lo = np.maximum(a_low[:-1], a_low[1:])
    x = np.full(n + 1, speed_cap ** 2)
    x[0] = 0.0
    for i in range(n):
        x[i + 1] = min(x[i + 1], x[i] + 2.0 * ds * hi[i])
    x[n] = 0.0
    for i in range(n - 1, -1, -1):
        x[i] = min(x[i], x[i + 1] - 2.0 * ds * lo[i])
    v = np.sqrt(np.maximum(x, 0.0))
    u = (x[1:] - x[:-1]) / (2.0 * ds)
    dt = 2.0 * ds / np.maximum(v[:-1] + v[1:], 1e-300)
    times = np.concatenate([[0.0], np.cumsum(dt)])
    return times, np.linspace(0.0, length, n + 1), v, u


def constant_speed_duration(length, a_low, a_high, speed_cap, speeds=24, tol=1e-3):
    """Duration of the fastest feasible constant-speed plan: the smoothstep start-stop profile
    at a speed v ≤ speed_cap with ramps τ (v τ ≤ L), s̈ within [a_low, a_high] (linearly
    interpolated on the grid); the least L / v + τ over `speeds` speeds up to the cap, τ bisected
    to `tol` for each. The baseline the time-optimal plan is compared with; inf if none is
    feasible."""
    grid = np.linspace(0.0, length, len(a_low))

    def feasible(rate, tau):
        t = np.linspace(0.0, length / rate + tau, 2001)
        s, _, a = start_stop_progress(t, rate, tau, length)
        return bool(np.all((a <= np.interp(s, grid, a_high))
                           & (a >= np.interp(s, grid, a_low))))

    best = math.inf
    for rate in speed_cap * np.arange(1, speeds + 1) / speeds:
        lo, hi = 0.0, length / rate
        if not feasible(rate, hi):
            continue
        while hi - lo > tol * hi:
            mid = 0.5 * (lo + hi)
            lo, hi = (lo, mid) if feasible(rate, mid) else (mid, hi)
        best = min(best, length / rate + hi)
    return best


# ---------------------------------------------------------------------------------------------
# The trajectory
# ---------------------------------------------------------------------------------------------

@dataclasses.dataclass
class PrintTrajectory:
    """A planned print (`c4drake.printing.planning.plan_print`) as a trajectory config: its pieces from
    rest to rest, one after the other, the desired end-effector centre at time t. Before the
    start and after the end it rests at the first and last points. Made from a G-code toolpath
    by `c4drake print` (`toolpath` names the file); it cannot be written in a scenario file.

    `loads`: (nozzle offset (3,), nozzle reaction at the nominal flow (3,), hose weight (N),
    hose attachment (3,)), for `external_wrench`.
    """

    toolpath: str = ""

    def __post_init__(self):
        self._pieces, self._starts, self._loads = [], [0.0], None
        self._packed = None

    @classmethod
    def from_pieces(cls, pieces, toolpath: str = "", loads=None) -> "PrintTrajectory":
        trajectory = cls(toolpath)
        trajectory._pieces = list(pieces)
        trajectory._starts = list(np.concatenate([[0.0], np.cumsum(
            [p.duration for p in pieces])]))
        trajectory._loads = loads
        trajectory.validate()
        return trajectory

    @property
    def pieces(self) -> list:
        return list(self._pieces)

    def piece_start(self, k: int) -> float:
        return self._starts[k]

    def validate(self) -> None:
        if not self._pieces:
            raise InputError("trajectory: !PrintTrajectory is made by `c4drake print` from a "
                             "G-code toolpath; it cannot be given in a scenario file")

    def duration(self) -> float:
        return float(self._starts[-1])

    def start_position(self) -> np.ndarray:
        return self.evaluate(0.0)[0]

    def _split(self, t):
        t = np.asarray(t, dtype=float)
        k = np.clip(np.searchsorted(self._starts, t, side="right") - 1, 0,
                    len(self._pieces) - 1)
        return t, k, t - np.asarray(self._starts)[k]

    def _gather(self, name, t):
        t, k, tau = self._split(t)
        flat_k, flat_tau = k.reshape(-1), tau.reshape(-1)
        outs = None
        for j in np.unique(flat_k):
            mask = flat_k == j
            values = getattr(self._pieces[j], name)(flat_tau[mask])
            if outs is None:
                outs = [np.zeros((flat_k.size,) + np.shape(v)[1:]) for v in values]
            for out, value in zip(outs, values):
                out[mask] = value
        return tuple(o.reshape(t.shape + o.shape[1:]) for o in outs)

    def _piece(self, t: float) -> int:
        return min(max(bisect.bisect_right(self._starts, t) - 1, 0), len(self._pieces) - 1)

    def evaluate(self, t):
        """Desired position, velocity and acceleration of P at time(s) t."""
        if isinstance(t, (float, int)):
            return tuple(np.array(row) for row in self.evaluate_rows(float(t)))
        return self._gather("evaluate", t)

    def evaluate_rows(self, t: float):
        """`evaluate` at one float time as three 3-tuples of floats: the source's fast path."""
        j = self._piece(t)
        return self._pieces[j].evaluate_rows(t - self._starts[j])

    def _compiled(self) -> tuple:
        """The pieces and loads packed for the compiled kernels (`pack_pieces`), made once."""
        if getattr(self, "_packed", None) is None:
            self._packed = pack_pieces(self._pieces, self._starts, self._load_wrenches()
                                       if self._loads is not None else None)
        return self._packed

    def evaluate_into(self, t: float, out) -> None:
        """`evaluate_rows(t)` written into `out` (3 × 3 float array, rows q_d, q̇_d, q̈_d):
        one compiled call (`evaluate_kernel`) when the kernels are on, else the rows."""
        if JIT_ENABLED:
            evaluate_kernel(*self._compiled(), float(t), out)
        else:
            out[:] = self.evaluate_rows(float(t))

    def extrusion(self, t):
        """(E laid from the start, Ė) at time(s) t (m and m/s of the E axis)."""
        t = np.asarray(t, dtype=float)
        done = np.concatenate([[0.0], np.cumsum([p.extrusion(np.array([p.duration]))[0][0]
                                                 for p in self._pieces])])
        e, rate = self._gather("extrusion", t)
        _, k, _ = self._split(t)
        return done[k] + e, rate

    def printing(self, t):
        """Whether the nozzle lays material at time(s) t (Ė > 0)."""
        return self.extrusion(t)[1] > 0.0

    def gcode_line(self, t):
        """The G-code line being executed at time(s) t."""
        t, k, tau = self._split(np.atleast_1d(t))
        return np.array([self._pieces[j].line_at(np.array([x]))[0] for j, x in zip(k, tau)])

    def external_wrench(self, t) -> np.ndarray:
        """W_R = [F ; M about P] (N, N·m) at time t, end-effector level: the nozzle's reaction
        (scaled by the flow fraction ṡ / feed) at the nozzle tip and the hose's weight at its
        attachment: W_R = φ [F_n ; c × F_n] + [F_h ; a_h × F_h]."""
        if self._loads is None:
            return np.zeros(6)
        if JIT_ENABLED:
            out = np.empty(6)
            wrench_kernel(*self._compiled(), float(t), out)
            return out
        j = self._piece(float(t))
        piece = self._pieces[j]
        flow = piece.progress_scalar(float(t) - self._starts[j])[1] / piece.rate \
            if piece.prints else 0.0
        nozzle_wrench, hose_wrench = self._load_wrenches()
        return flow * nozzle_wrench + hose_wrench

    def external_wrench_polynomial(self):
        """`external_wrench` as a Drake `PiecewisePolynomial` (6 × 1) in t, equal to it to
        round-off: on each printing chain `flow_polynomials` times the nozzle's wrench plus the
        hose's, the hose's alone elsewhere, before the start and after the end (Drake holds
        the end values beyond its breaks). For Drake's `TrajectorySource`, which evaluates it
        without Python (`c4drake.systems.external_wrench`)."""
        from pydrake.polynomial import Polynomial
        from pydrake.trajectories import PiecewisePolynomial

        if self._loads is None:
            return PiecewisePolynomial(np.zeros((6, 1)))
        nozzle, hose = self._load_wrenches()
        end = self.duration()
        segments = [(-1.0, np.zeros(1))]
        for j, piece in enumerate(self._pieces):
            start = self._starts[j]
            for tau, coefficients in (flow_polynomials(piece) if piece.prints
                                      else [(0.0, np.zeros(1))]):
                t = start + tau
                if t >= end:
                    break
                if t <= segments[-1][0]:        # at a break the later piece holds (bisect_right)
                    segments.pop()
                segments.append((t, coefficients))
        segments.append((end, np.zeros(1)))
        matrices = []
        for _, c in segments:
            entries = [Polynomial(n * c + np.eye(1, len(c))[0] * h) for n, h in zip(nozzle, hose)]
            matrices.append(np.array(entries, dtype=object).reshape(6, 1))
        return PiecewisePolynomial(matrices, [t for t, _ in segments] + [end + 1.0])

    def _load_wrenches(self) -> tuple:
        """(nozzle wrench at the nominal flow, hose wrench): [F_n ; c × F_n], [F_h ; a_h × F_h]."""
        if not hasattr(self, "_wrenches"):
            nozzle, reaction, hose_weight, hose_at = self._loads
            f_hose = np.array([0.0, 0.0, -hose_weight])
            self._wrenches = (np.concatenate([reaction, np.cross(nozzle, reaction)]),
                              np.concatenate([f_hose, np.cross(hose_at, f_hose)]))
        return self._wrenches

    def segment(self, first: int, last: int) -> "PrintTrajectory":
        """The pieces first … last − 1 as a trajectory of their own, starting at t = 0."""
        return PrintTrajectory.from_pieces(self._pieces[first:last], self.toolpath, self._loads)

    def __deepcopy__(self, memo):
        return PrintTrajectory.from_pieces(copy.copy(self._pieces), self.toolpath, self._loads) \
            if self._pieces else PrintTrajectory(self.toolpath)

