"""The closed loop driven by what a real C4 measures: forward kinematics' sensitivity to cable-
length errors over the workspace, the tracking error with the estimator in the loop against the
true-state loop, the poles of the linearised loop with the estimator, and how far the rigid
forward kinematics is off when the cables sag and stretch.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from c4drake.model.kinematics import (forward_kinematics, length_sensitivity,
                                      sagging_forward_kinematics, sagging_inverse_kinematics,
                                      worst_case_position_error)
from c4drake.model.sensing import observer_covariance
from c4drake.scenario import Scenario
from c4drake.run.simulation import simulate
from c4drake.studies.linearization import linearize_closed_loop


def worst_case_gains(geometry, positions) -> np.ndarray:
    """max ‖δP‖ per unit bound on every cable's length error (m/m, i.e. mm per mm) at each of
    the (N, 3) `positions` (orientation zero; `worst_case_position_error`)."""
    positions = np.atleast_2d(np.asarray(positions, dtype=float))
    return np.array([worst_case_position_error(geometry, p, 1.0) for p in positions])


@dataclasses.dataclass
class SensitivityMap:
    """`gains` (N,) of `worst_case_gains` at `positions` (N, 3); `worst` the index of the
    largest."""

    positions: np.ndarray
    gains: np.ndarray

    @property
    def worst(self) -> int:
        return int(np.argmax(self.gains))

    def summary(self) -> str:
        p = self.positions[self.worst]
        return (f"worst-case position error per mm of cable-length error: "
                f"{self.gains.min():.3g} … {self.gains.max():.3g} mm/mm, worst at "
                f"({p[0]:.3g}, {p[1]:.3g}, {p[2]:.3g}) m")


def sensitivity_map(geometry, x, y, z) -> SensitivityMap:
    """`worst_case_gains` on the grid x × y × z (1-D arrays, m)."""
    grid = np.stack(np.meshgrid(x, y, z, indexing="ij"), axis=-1).reshape(-1, 3)
    return SensitivityMap(grid, worst_case_gains(geometry, grid))


def with_estimator(scenario: Scenario, counts_per_turn=None, noise=None, bandwidth=None,
                   period=None) -> Scenario:
    """`scenario` with `estimator.source` "estimate" and the encoder resolution, noise (m),
    sampling period (s) and observer bandwidth (rad/s) given (others unchanged)."""
    encoders = scenario.sensors.encoders
    changes = {k: v for k, v in (("counts_per_turn", counts_per_turn), ("noise", noise),
                                 ("period", period)) if v is not None}
    sensors = dataclasses.replace(scenario.sensors,
                                  encoders=dataclasses.replace(encoders, **changes))
    estimator = dataclasses.replace(scenario.estimator, source="estimate",
                                    **({} if bandwidth is None else {"bandwidth": bandwidth}))
    result = dataclasses.replace(scenario, sensors=sensors, estimator=estimator)
    result.validate()
    return result


@dataclasses.dataclass
class TrackingRow:
    """One run: its label, peak and RMS position error (m) over the run, and the estimate's peak
    and RMS position error ‖P̂ − P‖ (m; NaN for the true-state loop)."""

    label: str
    peak_error: float
    rms_error: float
    estimate_error: float
    estimate_rms: float = np.nan


def tracking_errors(result) -> TrackingRow:
    e = np.linalg.norm(result.position_error(), axis=1)
    estimate = result.signals.get("estimated_state")
    if estimate is None:
        return TrackingRow("", float(e.max()), float(np.sqrt(np.mean(e**2))), np.nan)
    d = np.linalg.norm(estimate[:, :3] - result.position, axis=1)
    return TrackingRow("", float(e.max()), float(np.sqrt(np.mean(e**2))), float(d.max()),
                       float(np.sqrt(np.mean(d**2))))


def tracking_study(scenario: Scenario, settings) -> list[TrackingRow]:
    """The true-state loop of `scenario`, then the estimator's loop for each of `settings`
    (dicts of `with_estimator`'s keywords), each simulated over the scenario's duration."""
    rows = []
    for label, config in [("true state", None)] + [
            (", ".join(f"{k} {v:g}" for k, v in s.items()), s) for s in settings]:
        run = scenario if config is None else with_estimator(scenario, **config)
        row = tracking_errors(simulate(run))
        row.label = label
        rows.append(row)
    return rows


def quantisation_deviation(scenario: Scenario, position) -> np.ndarray:
    """The estimate's steady-state standard deviation (m, per axis x, y, z) at `position` if the
    encoders' quantisation were white noise: each reading off by a uniform error of variance
    Δ²/12 (plus `sensors.encoders.noise`²), through forward kinematics (G = ∂P/∂ℓ) to the
    position's variance per axis, as a spectral density r = σ² Δt for readings every Δt, into
    the observer's covariance (`observer_covariance`, P₁₁). A model, not a bound: at low speeds
    the quantisation error is slow and far from white."""
    encoders = scenario.sensors.encoders
    variance = scenario.encoder_resolution() ** 2 / 12.0 + encoders.noise ** 2
    G = length_sensitivity(scenario.geometry, position)[:3]
    density = (G * G).sum(axis=1) * variance * encoders.period
    return np.sqrt([observer_covariance(scenario.estimator.bandwidth, scenario.estimator.damping,
                                        r)[0, 0] for r in density])


def estimator_poles(scenario: Scenario, position) -> np.ndarray:
    """The poles of the regulating loop at `position` with the estimator in the loop
    (`estimator.source` "estimate", continuous encoders and control), sorted by real part."""
    estimating = scenario if scenario.estimator.source == "estimate" else with_estimator(
        scenario)
    poles = np.linalg.eigvals(linearize_closed_loop(estimating, position, period=0.0).A())
    return poles[np.argsort(poles.real)]


def sagging_lengths(geometry, rope, position, rotation=None, wrench=None, t_min=200.0,
                    t_max=10_000.0):
    """Unstretched lengths L0 (m) for which catenary cables of `rope` hold the end-effector in
    equilibrium at the pose (`position`, `rotation`) against `wrench` (default the paper's
    1000 N), with pulley tensions in [t_min, t_max] (`c4drake.model.kinematics.
    sagging_inverse_kinematics`). Returns (L0, the catenary solution)."""
    e = sagging_inverse_kinematics(geometry, position, rope, wrench, t_min, t_max,
                                   rotation=rotation)
    if not e.ok:
        raise RuntimeError(f"no sagging equilibrium found at {np.asarray(position).tolist()} "
                           f"({e.status}, |residual| {np.abs(e.residual).max():.3g} N)")
    return e.unstretched_lengths, e.catenary


@dataclasses.dataclass
class SagRow:
    """At one position: the largest sag (m), the pulley tensions' range (N), the rigid forward
    kinematics' position error on the unstretched lengths (m) and its status, and the sagging
    forward kinematics' error (m)."""

    position: np.ndarray
    sag: float
    tension_range: tuple
    rigid_error: float
    rigid_status: str
    sagging_error: float


def sag_study(geometry, rope, positions, t_min=200.0) -> list[SagRow]:
    """`SagRow`s at `positions`: what the rigid forward kinematics makes of the lengths of
    sagging, stretching cables, and what the elasto-geometric one does."""
    rows = []
    for p in np.atleast_2d(positions):
        L0, solution = sagging_lengths(geometry, rope, p, t_min=t_min)
        rigid = forward_kinematics(geometry, L0, guess=p)
        sagging = sagging_forward_kinematics(geometry, L0, rope, guess=p + 1.0)
        T = solution.tension_at_end
        rows.append(SagRow(np.asarray(p, float), float(solution.sag.max()),
                           (float(T.min()), float(T.max())),
                           float(np.linalg.norm(rigid.position - p)), rigid.status,
                           float(np.linalg.norm(sagging.position - p))))
    return rows

