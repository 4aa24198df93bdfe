"""Gain sweeps over the workspace: the poles, margins and largest stable ω_n of the linearised
closed loop (`c4drake.studies.linearization`) at many points and gains, on any executor."""

from __future__ import annotations

import dataclasses
import os

import numpy as np

from c4drake.control.control_law import ControllerGains
from c4drake.design.linearization import OperatingPoint, stability_margin
from c4drake.errors import InputError
from c4drake.io import atomic_path, csv_text
from c4drake.scenario import Scenario
from c4drake.studies.executors import (Failed, cause_kind, default_executor, failure_counts,
                                       recorded)
from c4drake.studies.linearization import damping_ratios, is_stable
from c4drake.validation import vector3


def _portable(scenario: Scenario) -> Scenario:
    """A picklable copy for worker processes (pydrake's SimulatorConfig does not pickle; the
    analysis does not use it)."""
    return dataclasses.replace(scenario, simulator=None)


def largest_stable_omega_n(point: OperatingPoint, zeta, period, omega_n_values=(1.0,),
                           omega_max=1.0e5, rtol=1e-4, omega_min=1e-2) -> float:
    """The upper end of the first stable ω_n interval: scanned over `omega_n_values`, below
    the smallest by halving when that one is unstable (0 if nothing down to `omega_min` is),
    above the largest by doubling (inf if stable up to `omega_max`), then bisection in log ω_n
    to relative `rtol`. Stability between the scanned values is assumed. Where the allocation
    is non-smooth, stable means stable on every smooth piece (`worst_poles`)."""
    discrete = period > 0.0

    def stable(omega_n):
        gains = ControllerGains.from_natural_frequency(omega_n, zeta)
        return is_stable(stability_margin(worst_poles(point, gains, period), discrete), discrete)

    values = np.sort(np.asarray(omega_n_values, dtype=float))
    if not stable(values[0]):
        hi = values[0]
        while True:
            lo = 0.5 * hi
            if lo < omega_min:
                return 0.0
            if stable(lo):
                break
            hi = lo
        values = values[:0]
    else:
        lo, hi = values[0], None
    for value in values[1:]:
        if not stable(value):
            hi = value
            break
        lo = value
    while hi is None:
        if lo >= omega_max:
            return float("inf")
        candidate = min(2.0 * lo, omega_max)
        if stable(candidate):
            lo = candidate
        else:
            hi = candidate
    while hi / lo > 1.0 + rtol:
        mid = np.sqrt(lo * hi)
        lo, hi = (mid, hi) if stable(mid) else (lo, mid)
    return float(lo)


def worst_poles(point: OperatingPoint, gains, period) -> np.ndarray:
    """The closed-loop poles at `point` with `gains`; where the allocation is non-smooth and the
    loop's linearisations on its pieces differ, those of the piece with the largest stability
    margin (a point counts as stable only if every piece is)."""
    discrete = period > 0.0
    poles = [np.linalg.eigvals(loop.A()) for loop in point.closed_loops(gains, period)]
    return max(poles, key=lambda lam: stability_margin(lam, discrete))


def _sweep_point(scenario, position, omega_n_values, zeta_values, period, omega_max, rtol):
    """One workspace point of `gain_sweep` (runs in a worker)."""
    point = OperatingPoint(scenario, position)
    discrete = period > 0.0
    n = point.num_states
    W, Z = len(omega_n_values), len(zeta_values)
    poles = np.zeros((W, Z, n), dtype=complex)
    margin = np.zeros((W, Z))
    min_damping = np.zeros((W, Z))
    for i, omega_n in enumerate(omega_n_values):
        for j, zeta in enumerate(zeta_values):
            gains = ControllerGains.from_natural_frequency(omega_n, zeta)
            lam = worst_poles(point, gains, period)
            lam = lam[np.lexsort((lam.imag, lam.real))]
            poles[i, j] = lam
            margin[i, j] = stability_margin(lam, discrete)
            min_damping[i, j] = np.min(damping_ratios(lam, period))
    largest = np.array([largest_stable_omega_n(point, zeta, period, omega_n_values, omega_max,
                                               rtol) for zeta in zeta_values])
    return poles, margin, min_damping, largest


@dataclasses.dataclass
class GainSweep:
    """Closed-loop poles over workspace points × ω_n × ζ (`gain_sweep`).

    `poles` (P, W, Z, n) complex (continuous s or discrete z, sorted by real part),
    `margin` (P, W, Z): max Re s (continuous, stable < 0) or max |z| (discrete, stable < 1),
    `stable` (P, W, Z), `min_damping_ratio` (P, W, Z) (of s = ln z / Δt when discrete),
    `largest_stable_omega_n` (P, Z) (rad/s; see `largest_stable_omega_n`). At a point where
    the allocation is non-smooth, the poles of its worst smooth piece (`worst_poles`).
    `failures` (P): why a point's analysis raised (`executors.Failed.cause`, e.g. a point the
    allocation cannot hold), "" where it did not; a failed point's figures are NaN and it is
    not stable.
    """

    positions: np.ndarray
    omega_n: np.ndarray
    zeta: np.ndarray
    period: float
    poles: np.ndarray
    margin: np.ndarray
    stable: np.ndarray
    min_damping_ratio: np.ndarray
    largest_stable_omega_n: np.ndarray
    failures: list = dataclasses.field(default_factory=list)

    @property
    def failed(self) -> np.ndarray:
        """The points whose analysis raised (`failures`)."""
        return np.array([bool(c) for c in self.failures] if self.failures
                        else np.zeros(len(self.positions), dtype=bool))

    def failure_counts(self) -> dict:
        """The failed points counted by cause (the exception's type)."""
        return failure_counts(cause_kind(c) for c in self.failures)

    @property
    def discrete(self) -> bool:
        return self.period > 0.0

    @property
    def margin_name(self) -> str:
        """What `margin` is: "max_real_part" (continuous) or "spectral_radius" (sampled)."""
        return "spectral_radius" if self.discrete else "max_real_part"

    def rows(self):
        """One dict per (point, ω_n, ζ), for the CSV (the margin's column named by
        `margin_name`; `failure` last)."""
        failures = self.failures or [""] * len(self.positions)
        for k, p in enumerate(self.positions):
            for i, omega_n in enumerate(self.omega_n):
                for j, zeta in enumerate(self.zeta):
                    yield {"x": p[0], "y": p[1], "z": p[2], "omega_n": omega_n, "zeta": zeta,
                           "period": self.period, self.margin_name: self.margin[k, i, j],
                           "stable": int(self.stable[k, i, j]),
                           "min_damping_ratio": self.min_damping_ratio[k, i, j],
                           "largest_stable_omega_n": self.largest_stable_omega_n[k, j],
                           "failure": failures[k]}

    def write_csv(self, path):
        rows = list(self.rows())
        columns = list(rows[0])
        with atomic_path(path) as tmp, open(tmp, "w") as f:
            f.write(",".join(columns) + "\n")
            for row in rows:
                f.write(",".join(csv_text(row[c]) if c == "failure" else f"{row[c]:.10g}"
                                 for c in columns) + "\n")
        return path


def gain_sweep(scenario: Scenario, positions, omega_n_values, zeta_values, executor=None,
               period=None, omega_max=1.0e5, rtol=1e-4) -> GainSweep:
    """Poles, damping ratios, stability margin and the largest stable ω_n over a grid.

    One task per workspace point (its operating point is linearised once and serves every
    ω_n, ζ); tasks run on `executor`, any `concurrent.futures.Executor` — default a process pool
    over the machine's cores, or e.g. `dask.distributed.Client(...).get_executor()` for a
    cluster. `period` defaults to the scenario's `controller.period` (0: continuous). A point
    whose analysis raises (e.g. `SaturatedPoint`: the allocation cannot hold the end-effector
    there) is recorded with its cause (`GainSweep.failures`) and the others go on.
    """
    scenario.validate()
    positions = np.atleast_2d(np.asarray(positions, dtype=float))
    if positions.ndim != 2 or positions.shape[1] != 3 or not np.all(np.isfinite(positions)):
        raise InputError(f"positions: must be N × 3 finite numbers (m), got shape "
                         f"{positions.shape}")
    omegas = np.asarray(omega_n_values, dtype=float).reshape(-1)
    zetas = np.asarray(zeta_values, dtype=float).reshape(-1)
    if omegas.size == 0 or not np.all(np.isfinite(omegas)) or np.any(omegas <= 0.0):
        raise InputError(f"omega_n_values = {omegas.tolist()}: must be positive numbers (rad/s)")
    if zetas.size == 0 or not np.all(np.isfinite(zetas)) or np.any(zetas < 0.0):
        raise InputError(f"zeta_values = {zetas.tolist()}: must be numbers ≥ 0")
    period = scenario.controller.period if period is None else float(period)
    if not (np.isfinite(period) and period >= 0.0):
        raise InputError(f"period = {period!r}: must be 0 (continuous) or a positive sampling "
                         "period (s)")
    portable = _portable(scenario)
    own = executor is None
    executor = default_executor(min(len(positions), os.cpu_count() or 1)) if own else executor
    try:
        futures = [executor.submit(recorded, _sweep_point, portable, p, omegas, zetas, period,
                                   omega_max, rtol) for p in positions]
        results = [f.result() for f in futures]
    finally:
        if own:
            executor.shutdown()
    done = [r for r in results if not isinstance(r, Failed)]
    n = done[0][0].shape[-1] if done else 0
    W, Z = len(omegas), len(zetas)
    nothing = (np.full((W, Z, n), np.nan + 0j), np.full((W, Z), np.nan),
               np.full((W, Z), np.nan), np.full(Z, np.nan))
    poles, margin, min_damping, largest = (
        np.stack(r) for r in zip(*(nothing if isinstance(r, Failed) else r for r in results)))
    discrete = period > 0.0
    with np.errstate(invalid="ignore"):                   # a failed point's NaN: not stable
        stable = np.vectorize(lambda m: is_stable(m, discrete))(margin).astype(bool)
    return GainSweep(positions, omegas, zetas, period, poles, margin, stable, min_damping,
                     largest, [r.cause if isinstance(r, Failed) else "" for r in results])


def workspace_grid(center, radius, num_radii=3, num_angles=8, heights=None) -> np.ndarray:
    """Points on `num_radii` circles (radii 0 … `radius`, the centre once) × `num_angles`
    azimuths from 0°, at each of `heights` (default the centre's z), (N, 3)."""
    center = vector3(center, "center")
    heights = [center[2]] if heights is None else list(heights)
    points = []
    for z in heights:
        for r in np.linspace(0.0, radius, num_radii):
            angles = [0.0] if r == 0.0 else np.linspace(0.0, 2 * np.pi, num_angles,
                                                        endpoint=False)
            points += [(center[0] + r * np.cos(a), center[1] + r * np.sin(a), z)
                       for a in angles]
    return np.array(points)
