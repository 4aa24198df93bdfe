"""The cables' own dynamics (issue 15, item 5): the transverse and axial modes of the lumped-mass
cables at a pose, the modes of the whole lumped-mass plant, and how they sit against the
controller's bandwidth ω_n."""

from __future__ import annotations

import dataclasses

import numpy as np

from c4drake.build import build_closed_loop, set_start_state
from c4drake.design import design_controller
from c4drake.errors import InputError
from c4drake.model.lumped_mass import chain_modes, chain_points, static_chain, static_chain_length
from c4drake.model.wrench import GRAVITY
from c4drake.run.simulation import simulate


@dataclasses.dataclass
class CableModes:
    """Per cable (m,): chord `length` (m), `unstretched_length` L0 (m), `sag` (m, largest
    vertical distance chord − chain), `pulley_tension` (N), the lowest `transverse` and `axial`
    natural frequencies (rad/s) of the chain with both ends held, and the taut string's
    `string` = (π/L) √(T/μ) and rod's `rod` = (π/L0) √(EA/μ) for comparison."""

    length: np.ndarray
    unstretched_length: np.ndarray
    sag: np.ndarray
    pulley_tension: np.ndarray
    transverse: np.ndarray
    axial: np.ndarray
    string: np.ndarray
    rod: np.ndarray


def cable_modes(geometry, position, pulley_tensions, weight_per_length, axial_stiffness,
                num_segments=20, unstretched_lengths=None):
    """The modes of each cable at the end-effector position `position` (orientation zero), its
    chain in static equilibrium with `pulley_tensions` (N) at the pulleys (or with
    `unstretched_lengths`). Returns (`CableModes`, the list of each cable's frequencies)."""
    p = np.asarray(position, dtype=float)
    start, end = geometry.attachment_points(p), geometry.anchor_points()
    args = (num_segments, weight_per_length, axial_stiffness)
    L0 = (static_chain_length(start, end, pulley_tensions, *args)
          if unstretched_lengths is None else np.asarray(unstretched_lengths, dtype=float))
    nodes, _, on_end = static_chain(start, end, L0, *args)
    points = chain_points(start, nodes, end)
    chord = end - start
    length = np.linalg.norm(chord, axis=1)
    along = ((points - start[:, None]) @ np.array([0.0, 0.0, 1.0]))
    horizontal = np.linalg.norm((points - start[:, None])[..., :2], axis=-1)
    span = np.maximum(np.linalg.norm(chord[:, :2], axis=1), 1e-12)
    sag = np.max(chord[:, 2, None] * horizontal / span[:, None] - along, axis=1)
    mu = weight_per_length / GRAVITY
    transverse, axial, frequencies = [], [], []
    for k in range(len(L0)):
        omega, share = chain_modes(points[k], L0[k], weight_per_length, axial_stiffness)
        transverse.append(omega[share < 0.5][0])
        axial.append(omega[share >= 0.5][0])
        frequencies.append(omega)
    tension = np.linalg.norm(on_end, axis=1)
    return CableModes(length, L0, sag, tension, np.array(transverse), np.array(axial),
                      np.pi / length * np.sqrt(tension / mu),
                      np.pi / L0 * np.sqrt(axial_stiffness / mu)), frequencies


def plant_modes(plant, context, step=1e-6):
    """The undamped modes of a `LumpedMassPlant` about the state in `context` with its reels
    locked: ω (rad/s, ascending) from the eigenvalues of −∂(accelerations)/∂(positions) of the
    end-effector pose and the nodes (central differences of `step` m, rad), and each mode's
    end-effector share of its kinetic energy (the rest is in the cables)."""
    x0 = context.get_continuous_state_vector().CopyToVector()
    _, _, nodes, velocities = plant.state_slices()
    q = np.r_[np.arange(6), np.arange(nodes.start, nodes.stop)]
    a = np.r_[np.arange(6, 12), np.arange(velocities.start, velocities.stop)]

    def accelerations(x):
        context.SetContinuousState(x)
        return plant.EvalTimeDerivatives(context).CopyToVector()[a]

    A = np.empty((q.size, q.size))
    for j, i in enumerate(q):
        e = np.zeros_like(x0)
        e[i] = step
        A[:, j] = (accelerations(x0 + e) - accelerations(x0 - e)) / (2 * step)
    context.SetContinuousState(x0)
    eigenvalues, vectors = np.linalg.eig(-A)
    order = np.argsort(eigenvalues.real)
    omega = np.sqrt(np.maximum(eigenvalues.real[order], 0.0))
    vectors = vectors[:, order]
    mass = np.r_[np.full(3, plant.mass), np.diag(plant.inertia),
                 np.repeat(_node_masses(plant, x0), 3)]
    energy = mass[:, None] * np.abs(vectors) ** 2
    return omega, energy[:6].sum(axis=0) / energy.sum(axis=0)


def _node_masses(plant, x):
    cable = plant.cable
    free = cable.unstretched_lengths - cable.reel_radius * x[plant.state_slices()[0]]
    return np.repeat(cable.weight_per_length * free / cable.num_segments / GRAVITY,
                     cable.num_nodes)


@dataclasses.dataclass
class PlantComparison:
    """The end-effector's path in the same closed loop on the quasi-static catenary plant and
    on the lumped-mass plant: sample times `t` (s), `catenary` and `lumped_mass` positions
    (n, 3), m, and the two `SimulationResult`s."""

    t: np.ndarray
    catenary: np.ndarray
    lumped_mass: np.ndarray
    results: tuple

    def gap(self, until=None) -> float:
        """The largest distance between the two paths (m), up to time `until` (s)."""
        keep = slice(None) if until is None else self.t <= until
        return float(np.linalg.norm(self.lumped_mass[keep] - self.catenary[keep], axis=1).max())


def compare_plants(scenario, lumped_simulator=None, num_segments=None) -> PlantComparison:
    """Simulate `scenario` (from rest in the sagging equilibrium) with `plant.model` catenary
    and lumped_mass (`num_segments`, default the scenario's; `lumped_simulator`, a
    `SimulatorConfig` for the stiffer lumped-mass run, default the scenario's)."""

    plant = scenario.plant
    catenary = simulate(dataclasses.replace(
        scenario, plant=dataclasses.replace(plant, model="catenary")))
    if lumped_simulator is None:
        lumped_simulator = scenario.simulator
    lumped = simulate(dataclasses.replace(
        scenario, plant=dataclasses.replace(
            plant, model="lumped_mass",
            num_segments=plant.num_segments if num_segments is None else num_segments),
        simulator=lumped_simulator))
    n = min(len(catenary.t), len(lumped.t))
    return PlantComparison(catenary.t[:n], catenary.position[:n], lumped.position[:n],
                           (catenary, lumped))


def closed_loop_eigenvalues(scenario, step=1e-7) -> np.ndarray:
    """The eigenvalues (1/s, largest real part first) of `scenario`'s closed loop linearised
    at rest at its start position (`set_start_state`; for cables that sag, their static
    equilibrium), by central differences of `step` of the whole diagram's derivatives: the
    route for the plants and allocators Drake's `Linearize` cannot take (the lumped-mass
    plant's hundreds of states, the float-only `SaggingAllocator`). Continuous control only."""

    if scenario.controller.period != 0.0:
        raise InputError(f"controller.period = {scenario.controller.period!r}: the eigenvalues "
                         "are of the continuous loop (period 0)")
    loop = build_closed_loop(scenario, schedule=design_controller(scenario))
    context = loop.diagram.CreateDefaultContext()
    set_start_state(loop, scenario, context)
    x0 = context.get_continuous_state_vector().CopyToVector()

    def derivatives(x):
        context.SetContinuousState(x)
        return loop.diagram.EvalTimeDerivatives(context).CopyToVector()

    A = np.column_stack([(derivatives(x0 + step * e) - derivatives(x0 - step * e)) / (2 * step)
                         for e in np.eye(x0.size)])
    eigenvalues = np.linalg.eigvals(A)
    return eigenvalues[np.argsort(-eigenvalues.real)]
