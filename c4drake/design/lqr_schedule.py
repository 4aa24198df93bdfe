"""The scheduled LQR's gains (`c4drake.control.lqr`): LQR on the controller's model of the plant
(`controller.model`, `Scenario.controller_view`) + allocator linearised by Drake at the nodes of
a grid over the workspace (`controller.schedule`).

At a node p the loop is linearised at the computed-torque loop's equilibrium (the same rest
state: w_ff holds the end-effector there) by `OperatingPoint`: the plant's (A, B) with Drake's
`Linearize` (and `DiscreteTimeApproximation`, zero-order hold, when sampled) and the allocator's
∂u/∂x_ee, ∂u/∂w. The LQR's input is the wrench w: A_w = A + B_u ∂u/∂x_ee C_ee, B_w = B_u ∂u/∂w
(for the sampled loop the same on Φ, Γ); K from Drake's `LinearQuadraticRegulator` or
`DiscreteTimeLinearQuadraticRegulator` with `c4drake.control.lqr.lqr_weights`.
"""

from __future__ import annotations

import dataclasses

import numpy as np
from pydrake.systems.analysis import DiscreteTimeApproximation
from pydrake.systems.primitives import LinearSystem

from c4drake.model.cables import CABLE_MODELS
from c4drake.design.linearization import NoEquilibrium, OperatingPoint
from c4drake.errors import InputError, SaturatedAllocation
from c4drake.control.lqr import GainSchedule, lqr_gain, lqr_weights
from c4drake.scenario import Scenario
from c4drake.scenario.resolve import resolve


def computed_torque_twin(scenario: Scenario) -> Scenario:
    """The scenario with computed torque in place of its controller: the loop whose equilibrium
    and plant + allocator linearisation the LQR is designed on."""
    return dataclasses.replace(scenario, controller=dataclasses.replace(
        scenario.controller, kind="computed_torque"))


def design_twin(scenario: Scenario) -> Scenario:
    """The loop the LQR is designed on (`lqr_at`): the `computed_torque_twin` of the
    controller's view (`Scenario.controller_view`: the plant is the controller's model, so
    under model error the gains are the nominal ones) on the true state (the gains are designed
    for the plant, the estimator apart: the separation principle) and, for sagging cables,
    their straight elastic twin (the same EA, reels and tension limits; the loop with sag has no
    Drake linearisation, `OperatingPoint`): the LQR then runs on the sagging plant with gains
    designed without sag."""
    twin = computed_torque_twin(scenario.controller_view())
    straight = CABLE_MODELS[twin.plant.model].straight_twin
    plant = twin.plant if straight is None else dataclasses.replace(twin.plant, model=straight)
    return dataclasses.replace(twin, plant=plant, estimator=dataclasses.replace(
        twin.estimator, source="true_state"))


def wrench_model(point: OperatingPoint, period: float, piece: int = 0):
    """(A_w, B_w): the plant + allocator from the wrench w to the state, continuous
    (`period` 0) or the zero-order-hold map sampled every `period` s, on the smooth piece
    `piece` of the allocation."""
    A, B, C, D = (point.plant.A(), point.plant.B(), point.plant.C(), point.plant.D())
    if period > 0.0:
        discrete = DiscreteTimeApproximation(LinearSystem(A, B, C, D), period)
        A, B = discrete.A(), discrete.B()
    state, wrench = point.pieces[piece]
    B_u = B[:, :12]
    return A + B_u @ state @ C[:12], B_u @ wrench


def _worst_margin(models, K, period) -> float:
    """The largest spectral radius (sampled) or real part (continuous) of A_w − B_w K over
    the pieces' `models`."""
    poles = [np.linalg.eigvals(A - B @ K) for A, B in models]
    return max(float(np.max(np.abs(p)) if period > 0.0 else np.max(p.real)) for p in poles)


def lqr_at(scenario: Scenario, position, period=None) -> np.ndarray:
    """K (6 × n) of the LQR at `position` (see the module docstring). Where the allocation is
    non-smooth the LQR of each smooth piece and that of the pieces' mean model are tried on
    every piece, and the one with the smallest worst stability margin kept (at a frame corner
    of the layer h = 15 m, z = 18 m only the mean model's stabilises both pieces)."""
    period = scenario.controller.period if period is None else float(period)
    point = OperatingPoint(design_twin(scenario), position)
    models = [wrench_model(point, period, k) for k in range(len(point.pieces))]
    config = scenario.controller
    model = resolve(scenario).controller_model
    Q, R = lqr_weights(model.mass, model.inertia, config.omega_n, config.zeta, models[0][0].shape[0])
    candidates = models if len(models) == 1 else models + [
        tuple(np.mean(matrices, axis=0) for matrices in zip(*models))]
    gains = [lqr_gain(A_w, B_w, Q, R, period) for A_w, B_w in candidates]
    return min(gains, key=lambda K: _worst_margin(models, K, period))


def schedule_axes(scenario: Scenario) -> tuple:
    """The grid of `controller.schedule`: (x, y, z) axes."""
    config, geometry = scenario.controller.schedule, scenario.geometry
    extent = (0.5 * geometry.frame_side - geometry.ee_side if config.extent is None
              else float(config.extent))
    xy = np.linspace(-extent, extent, config.grid)
    heights = ([float(scenario.start_position()[2])] if config.heights is None
               else list(config.heights))
    return xy, xy.copy(), np.asarray(heights, dtype=float)


def design_schedule(scenario: Scenario) -> GainSchedule:
    """LQR gains at every node of `controller.schedule` (`lqr_at`). A node the allocation
    cannot hold (saturated at the node or on the way to the loop's equilibrium near it, under
    model error: `SaturatedAllocation`; held by fewer cables than its KKT system needs; or,
    under model error, with no equilibrium of the loop found near it: `NoEquilibrium`) takes
    the gains of the nearest node that it can; InputError if none can."""
    axes = schedule_axes(scenario)
    nodes = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1)
    flat = nodes.reshape(-1, 3)
    gains, held = [None] * len(flat), []
    for k, p in enumerate(flat):
        try:
            gains[k] = lqr_at(scenario, p)
            held.append(k)
        except (SaturatedAllocation, NoEquilibrium, np.linalg.LinAlgError):
            continue
    if not held:
        raise InputError("controller.schedule: the allocation cannot hold the end-effector at "
                         "any node of the grid (no gains to schedule)")
    for k in range(len(flat)):
        if gains[k] is None:
            nearest = min(held, key=lambda j: np.linalg.norm(flat[j] - flat[k]))
            gains[k] = gains[nearest]
    K = np.stack(gains).reshape(nodes.shape[:3] + gains[0].shape)
    return GainSchedule(axes, K)
