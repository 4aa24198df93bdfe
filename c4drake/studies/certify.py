"""Certification of a controller over the workspace: the sampled closed loop linearised at every
point of a grid covering the wrench-feasible area of each layer, with its spectral radius, gain
margin and delay margin (`certify`, `c4drake certify`).

At a point p the loop is x_{k+1} = Φ x_k + Γ u_k, u_k = u* + K (x_k − x*): (Φ, Γ) the plant's
zero-order-hold map (Drake's `Linearize` and `DiscreteTimeApproximation`, `OperatingPoint`), K
the controller + allocator's static map (12 × n): ∂u/∂x_ee C_ee + ∂u/∂w ∂w/∂x with the
controller's ∂w/∂x from Drake's `Linearize` of the scenario's controller (`controller.kind`);
for the composite controller plus the ∂τ/∂x of the reel torques it adds to the allocator's.
Where the allocation is non-smooth every smooth piece is certified and the worst counts.

- spectral radius ρ(Φ + Γ K): stable when < 1;
- gain margin: the largest k ≥ 1 with Φ + k' Γ K stable for every k' in [1, k] (the loop gain
  multiplied by k on the control input); also the smallest such k ≤ 1 (`gain_margin_lower`);
- delay margin: the largest whole number of samples d for which u_k = u* + K (x_{k−d} − x*)
  stays stable. The loop first loses stability at a delay d* where z^{−d*} λ_i(z) = 1 on the
  unit circle, λ_i the eigenvalues of the loop transfer L(z) = K (zI − Φ)⁻¹ Γ; so d* = arg λ_i /
  θ at the frequencies θ where |λ_i(e^{jθ})| = 1 (`delay_margin`), checked on the loop
  augmented with the delay line at d and d + 1 where those are at most `DELAY_CHECK_MAX`.
"""

from __future__ import annotations

import dataclasses
import os

import numpy as np
from pydrake.systems.analysis import DiscreteTimeApproximation
from pydrake.systems.primitives import Linearize, LinearSystem

from c4drake.build import add_control_loop, make_controller, set_rest_state
from c4drake.design import design_controller
from c4drake.design.linearization import NoEquilibrium, OperatingPoint
from c4drake.design.lqr_schedule import computed_torque_twin, design_schedule
from c4drake.errors import InputError, SaturatedAllocation
from c4drake.io import atomic_path, csv_text
from c4drake.model.feasibility import shared_lp
from c4drake.model.wrench import required_wrench
from c4drake.scenario import Scenario
from c4drake.scenario.resolve import resolve
from c4drake.studies.cascade_loop import cascade_loop, computed_torque_on_sag
from c4drake.studies.executors import (Failed, cause_kind, default_executor, failure_counts,
                                       recorded)
from c4drake.studies.monte_carlo import ModelErrorSpread, perturbed

#: The paper's three (lower-pulley height h, layer height z) cases (section 3.2), m.
PAPER_LAYERS = ((0.0, 3.0), (15.0, 18.0), (30.0, 33.0))
#: The gain margin is searched up to this factor (beyond it: reported as None, "≥").
GAIN_SEARCH_MAX = 100.0
#: Delay margins up to this many samples are checked on the loop augmented with its delay line.
DELAY_CHECK_MAX = 40
#: Frequencies θ (rad per sample) of the delay-margin search: log-spaced over (0, π].
NUM_FREQUENCIES = 1500
STABLE_TOL = 1e-9


def spectral_radius(M) -> float:
    return float(np.max(np.abs(np.linalg.eigvals(M))))


def _stable(Phi, Gamma, K, k=1.0) -> bool:
    return spectral_radius(Phi + k * Gamma @ K) < 1.0 - STABLE_TOL


def gain_margins(Phi, Gamma, K, k_max=GAIN_SEARCH_MAX, rtol=1e-3) -> tuple:
    """(lower, upper): the interval of loop-gain factors k around 1 over which
    Φ + k Γ K stays stable, found by a scan in steps of 5 % and bisection to `rtol`; upper is
    inf beyond `k_max`, lower 0 below 1/`k_max`. (0, 0) if k = 1 is unstable."""
    if not _stable(Phi, Gamma, K):
        return 0.0, 0.0

    def edge(step, limit):
        good = 1.0
        while True:
            trial = good * step
            if (step > 1 and trial > limit) or (step < 1 and trial < limit):
                return None
            if not _stable(Phi, Gamma, K, trial):
                bad = trial
                break
            good = trial
        while abs(bad / good - 1.0) > rtol:
            mid = np.sqrt(good * bad)
            good, bad = (mid, bad) if _stable(Phi, Gamma, K, mid) else (good, mid)
        return float(good)

    upper, lower = edge(1.05, k_max), edge(1 / 1.05, 1.0 / k_max)
    return (0.0 if lower is None else lower), (np.inf if upper is None else upper)


#: Frequencies per batch of `loop_eigenvalues` (a batch holds that many n × n complex matrices).
FREQUENCY_BATCH = 64


def loop_eigenvalues(Phi, Gamma, K, thetas) -> np.ndarray:
    """(len(thetas), m): row k the eigenvalues of L(e^{jθ}) = K (e^{jθ} I − Φ)⁻¹ Γ at
    θ = thetas[k], sorted by decreasing modulus; a batch of frequencies at a time (numpy's solve
    and eigvals factor each matrix of a stack as they factor one matrix: the same numbers)."""
    thetas = np.asarray(thetas, dtype=float).reshape(-1)
    n = Phi.shape[0]
    eye = np.eye(n)
    rows = []
    for start in range(0, len(thetas), FREQUENCY_BATCH):
        theta = thetas[start:start + FREQUENCY_BATCH]
        A = np.exp(1j * theta)[:, None, None] * eye - Phi
        lam = np.linalg.eigvals(K @ np.linalg.solve(A, np.broadcast_to(
            Gamma, (len(theta),) + Gamma.shape)))
        rows.append(np.take_along_axis(lam, np.argsort(-np.abs(lam), axis=1), axis=1))
    return np.concatenate(rows) if rows else np.zeros((0, K.shape[0]), dtype=complex)


def critical_delay(Phi, Gamma, K, num_frequencies=NUM_FREQUENCIES) -> float:
    """d* (samples, real): the smallest delay at which the loop has a pole on the unit circle
    (module docstring); inf if |λ_i(e^{jθ})| never crosses 1. Each crossing of the sweep is
    bisected (40 halvings of its log-interval), all crossings in one batch per halving."""
    thetas = np.pi * np.logspace(-5, 0, num_frequencies)
    side = np.abs(loop_eigenvalues(Phi, Gamma, K, thetas)) > 1.0
    j, i = np.nonzero(side[:-1] != side[1:])          # crossing between thetas[j], thetas[j + 1]
    if not len(i):
        return float(np.inf)
    lo, hi, below = thetas[j], thetas[j + 1], side[j, i]
    rows = np.arange(len(i))
    for _ in range(40):
        mid = np.sqrt(lo * hi)
        same = (np.abs(loop_eigenvalues(Phi, Gamma, K, mid)[rows, i]) > 1.0) == below
        lo, hi = np.where(same, mid, lo), np.where(same, hi, mid)
    theta = np.sqrt(lo * hi)
    phase = np.angle(loop_eigenvalues(Phi, Gamma, K, theta)[rows, i]) % (2.0 * np.pi)
    return float(np.min(phase / theta))


def delayed_loop(Phi, Gamma, K, d) -> np.ndarray:
    """The loop with u_k = K x_{k−d}: state [x ; u_{k−1} … u_{k−d}]."""
    if d == 0:
        return Phi + Gamma @ K
    n, m = Phi.shape[0], Gamma.shape[1]
    M = np.zeros((n + m * d, n + m * d))
    M[:n, :n] = Phi
    M[:n, n + m * (d - 1):] = Gamma
    M[n:n + m, :n] = K
    M[n + m:, n:n + m * (d - 1)] = np.eye(m * (d - 1))
    return M


def delay_margin(Phi, Gamma, K) -> tuple:
    """(d, checked): the largest whole number of samples of loop delay that stays stable
    (inf if every delay does), and whether the delay line confirmed it (stable at d, unstable
    at d + 1; None where d + 1 > `DELAY_CHECK_MAX`). (0, True) if the loop is unstable."""
    if not _stable(Phi, Gamma, K):
        return 0, True
    d_star = critical_delay(Phi, Gamma, K)
    if not np.isfinite(d_star):
        return np.inf, None
    d = max(int(np.ceil(d_star)) - 1, 0)
    if d + 1 > DELAY_CHECK_MAX:
        return d, None
    checked = (spectral_radius(delayed_loop(Phi, Gamma, K, d)) < 1.0 - STABLE_TOL
               and spectral_radius(delayed_loop(Phi, Gamma, K, d + 1)) >= 1.0 - STABLE_TOL)
    return d, checked


def controller_state_jacobian(scenario: Scenario, point: OperatingPoint, schedule=None):
    """∂w/∂x (6 × n) of the scenario's controller at `point`'s equilibrium (Drake's
    `Linearize` of the controller with its desired inputs at p_d, at rest)."""
    if scenario.controller.kind == "computed_torque":
        return point.controller_jacobian() @ point.plant.C()[:12]
    return controller_output_jacobian(scenario, point, "desired_wrench", schedule)


def controller_output_jacobian(scenario: Scenario, point: OperatingPoint, output: str,
                               schedule=None):
    """∂y/∂x (rows of `output` × n) of the output `output` of the scenario's controller at
    `point`'s equilibrium (Drake's `Linearize` of the controller with its desired inputs at
    p_d, at rest), through its ee_state and cable-state inputs."""

    n = point.num_states
    C_ee = point.plant.C()[:12]
    p = point.regulator.position
    controller = make_controller(scenario, reference_position=p, schedule=(
        design_controller(scenario) if schedule is None else schedule))
    context = controller.CreateDefaultContext()
    for name, value in (("desired_position", p), ("desired_velocity", np.zeros(3)),
                        ("desired_acceleration", np.zeros(3)), ("ee_state", point.x_ee)):
        controller.GetInputPort(name).FixValue(context, value)
    out = controller.GetOutputPort(output)
    port = point.regulator.plant.cable.state_port
    inputs = [("ee_state", C_ee)]
    if port is not None:
        selector = np.hstack([np.zeros((n - 12, 12)), np.eye(n - 12)])
        controller.GetInputPort(port).FixValue(context, selector @ point.x)
        inputs.append((port, selector))
    jacobian = np.zeros((out.size(), n))
    out = out.get_index()
    for name, rows in inputs:
        index = controller.GetInputPort(name).get_index()
        if controller.HasDirectFeedthrough(index, out):
            jacobian += Linearize(controller, context, index, out).D() @ rows
    return jacobian


def sampled_loop(scenario: Scenario, position, schedule=None):
    """(Φ, Γ_u, [K per smooth piece of the allocation]) of the sampled loop at `position`
    (the cascade's: `c4drake.studies.cascade_loop`, on its augmented state; computed torque on
    sagging cables with the sagging allocation: `computed_torque_on_sag`)."""
    if scenario.controller.kind == "cascade":

        Phi, Gamma, K = cascade_loop(scenario, position)
        return Phi, Gamma, [K]
    if scenario.plant.model == "catenary" and scenario.controller.kind == "computed_torque":

        Phi, Gamma, K = computed_torque_on_sag(scenario, position)
        return Phi, Gamma, [K]
    period = scenario.controller.period
    point = OperatingPoint(computed_torque_twin(scenario), position)
    plant = point.plant
    discrete = DiscreteTimeApproximation(
        LinearSystem(plant.A(), plant.B(), plant.C(), plant.D()), period)
    Phi, Gamma = discrete.A(), discrete.B()[:, :12]
    dw_dx = controller_state_jacobian(scenario, point, schedule)
    C_ee = plant.C()[:12]
    # The composite law's reel torques add to the allocator's τ = r T (its fast term).
    du_dx = (controller_output_jacobian(scenario, point, "reel_torques")
             if scenario.controller.kind == "composite" else 0.0)
    return Phi, Gamma, [state @ C_ee + wrench @ dw_dx + du_dx for state, wrench in point.pieces]


def certify_point(scenario: Scenario, position, schedule=None) -> dict:
    """The verdict at one point (runs in a worker): spectral radius, gain margins, delay margin
    (the worst smooth piece of each); {"saturated": True} where the allocation cannot hold the
    end-effector there (saturated, or its KKT system singular: no linearisation)."""
    try:
        Phi, Gamma, gains = sampled_loop(scenario, position, schedule)
    except (SaturatedAllocation, np.linalg.LinAlgError):
        return {"saturated": True}
    rho = max(spectral_radius(Phi + Gamma @ K) for K in gains)
    margins = [gain_margins(Phi, Gamma, K) for K in gains]
    delays = [delay_margin(Phi, Gamma, K) for K in gains]
    delay, checked = min(delays, key=lambda d: d[0])
    return {"saturated": False, "spectral_radius": rho,
            "gain_margin": min(m[1] for m in margins),
            "gain_margin_lower": max(m[0] for m in margins),
            "delay_margin_samples": delay, "delay_checked": checked,
            "pieces": len(gains)}


def layer_points(scenario: Scenario, h, z, points_per_layer=50, extent=None,
                 min_margin=0.0) -> np.ndarray:
    """At least `points_per_layer` wrench-feasible points at height z with the lower pulleys
    at h: the smallest n × n square grid over |x|, |y| ≤ `extent` (default a/2 − s) whose
    feasible points (tension margin s* ≥ `min_margin` N for the static wrench within the
    allocator's bounds, `FeasibilityLP`) number that many."""
    geometry = scenario.geometry.with_lower_pulley_heights([h] * 4)
    if not z > h:
        raise InputError(f"layer (h, z) = ({h:g}, {z:g}): the layer must lie above the lower "
                         "pulleys (z > h)")
    extent = 0.5 * geometry.frame_side - geometry.ee_side if extent is None else float(extent)
    allocation = scenario.allocator
    t_min, t_max = (tuple(b) for b in allocation.bounds(geometry.num_cables))
    lp = shared_lp(geometry.num_cables, t_min, t_max, 10_000.0)
    w = required_wrench(scenario.plant.mass, scenario.plant.cg_offset)
    n = max(2, int(np.ceil(np.sqrt(points_per_layer))))
    while n <= 100:
        x = np.linspace(-extent, extent, n)
        X, Y = np.meshgrid(x, x)
        P = np.column_stack([X.ravel(), Y.ravel(), np.full(X.size, float(z))])
        feasible = np.array([lp.solve(J, w).margin >= min_margin
                             for J in geometry.jacobians(P)])
        if feasible.sum() >= points_per_layer:
            return P[feasible]
        n += 1
    raise InputError(f"layer (h, z) = ({h:g}, {z:g}): fewer than {points_per_layer} "
                     "wrench-feasible points on a 100 × 100 grid")


def layer_scenario(scenario: Scenario, h) -> Scenario:
    return dataclasses.replace(scenario, geometry=scenario.geometry.with_lower_pulley_heights(
        [float(h)] * 4), simulator=None)


def scenario_layer(scenario: Scenario) -> tuple:
    """(h, z) of the scenario itself: its highest lower pulley and its start height."""
    return (float(max(scenario.geometry.lower_pulley_heights)),
            float(scenario.start_position()[2]))


@dataclasses.dataclass
class Certification:
    """Per point of every layer: `layer` (index into `layers`, (h, z) m), `positions` (N, 3),
    `saturated`, `spectral_radius`, `gain_margin` (inf: ≥ `GAIN_SEARCH_MAX`),
    `gain_margin_lower`, `delay_margin_samples` (inf: any delay), `delay_checked` (1 confirmed
    on the delay line, 0 not, −1 not checked), `failures` (why the point's certification
    raised, `executors.Failed.cause`; "" where it did not); `period` (s); `controller`
    (`controller.kind`); `min_margin`: the tension margin (N) every point has at least."""

    controller: str
    plant: str
    period: float
    layers: list
    min_margin: float
    layer: np.ndarray
    positions: np.ndarray
    saturated: np.ndarray
    spectral_radius: np.ndarray
    gain_margin: np.ndarray
    gain_margin_lower: np.ndarray
    delay_margin_samples: np.ndarray
    delay_checked: np.ndarray
    #: Per layer: the scenario certified (its geometry's lower pulleys at h) and the scheduled
    #: LQR's gains (None for computed torque).
    scenarios: list = dataclasses.field(default_factory=list)
    schedules: list = dataclasses.field(default_factory=list)
    failures: list = dataclasses.field(default_factory=list)

    @property
    def failed(self) -> np.ndarray:
        """The points whose certification raised (`failures`)."""
        return np.array([bool(c) for c in self.failures] if self.failures
                        else np.zeros(len(self.positions), dtype=bool))

    @property
    def held(self) -> np.ndarray:
        """The points linearised: neither saturated nor failed."""
        return ~self.saturated & ~self.failed

    @property
    def stable(self) -> np.ndarray:
        return self.held & (self.spectral_radius < 1.0 - STABLE_TOL)

    def summary(self) -> dict:
        """Worst figures over the certified (linearised) points, per layer and overall; the
        points whose certification failed, counted by cause."""
        def worst(mask):
            held = mask & self.held
            counts = {"points": int(mask.sum()), "certified_points": int(held.sum()),
                      "failed_points": int((mask & self.failed).sum())}
            if not held.any():
                return counts
            delay = float(self.delay_margin_samples[held].min())
            gain = float(self.gain_margin[held].min())
            return {**counts,
                    "stable_points": int((self.stable & held).sum()),
                    "all_stable": bool(self.stable[held].all()),
                    "worst_spectral_radius": float(self.spectral_radius[held].max()),
                    "worst_gain_margin": None if np.isinf(gain) else gain,
                    "worst_gain_margin_lower": float(self.gain_margin_lower[held].max()),
                    "worst_delay_margin_samples": None if np.isinf(delay) else int(delay),
                    "worst_delay_margin_s": None if np.isinf(delay) else delay * self.period}
        rows = {f"h{h:g}_z{z:g}": worst(self.layer == i) for i, (h, z) in
                enumerate(self.layers)}
        return {"controller": self.controller, "plant": self.plant, "period": self.period,
                "min_tension_margin": self.min_margin, "gain_search_max": GAIN_SEARCH_MAX,
                "layers": rows,
                "overall": worst(np.ones_like(self.saturated)),
                "failure_causes": failure_counts(cause_kind(c) for c in self.failures)}

    def write_csv(self, path):

        columns = ("h", "z_layer", "x", "y", "z", "saturated", "spectral_radius",
                   "gain_margin", "gain_margin_lower", "delay_margin_samples",
                   "delay_margin_s", "delay_checked", "failure")
        failures = self.failures or [""] * len(self.positions)
        with atomic_path(path) as tmp, open(tmp, "w") as f:
            f.write(",".join(columns) + "\n")
            for k, p in enumerate(self.positions):
                h, z = self.layers[self.layer[k]]
                d = self.delay_margin_samples[k]
                row = (h, z, *p, int(self.saturated[k]), self.spectral_radius[k],
                       self.gain_margin[k], self.gain_margin_lower[k], d, d * self.period,
                       int(self.delay_checked[k]))
                f.write(",".join([f"{v:.10g}" for v in row] + [csv_text(failures[k])])
                        + "\n")
        return path


def failed_point(failure: Failed) -> dict:
    """The verdict of a point whose certification raised (`failure`): none, its cause."""
    return {"saturated": False, "failure": failure.cause}


def _results(futures, progress):
    """The futures' verdicts as they finish (`failed_point` for a task that raised)."""
    results = []
    for k, future in enumerate(futures):
        result = future.result()
        results.append(failed_point(result) if isinstance(result, Failed) else result)
        if progress is not None:
            progress(k + 1, len(futures))
    return results


def certify(scenario: Scenario, layers=None, points_per_layer=50, executor=None,
            progress=None, extent=None, min_margin=0.0) -> Certification:
    """Certify the scenario's controller and plant, sampled every `controller.period`, at
    ≥ `points_per_layer` wrench-feasible points of each layer (`layers`: (h, z) pairs, m;
    default the scenario's own, `scenario_layer`; `PAPER_LAYERS` for the paper's three), those
    whose tension margin is at least `min_margin` N (`layer_points`).

    The scheduled LQR gets its gains designed per layer (`design_schedule` on the layer's
    geometry at its z). Points run on `executor` (any `concurrent.futures.Executor`; default a
    `RecyclingProcessPool` over the cores), `progress(done, total)` called as they finish. A
    point whose certification raises is recorded with its cause (`Certification.failures`)
    and the others go on."""
    scenario.validate()
    period = scenario.controller.period
    if not period > 0.0:
        raise InputError(f"controller.period = {period!r}: certification linearises the sampled "
                         "loop; set a sampling period > 0 (s)")
    layers = [scenario_layer(scenario)] if layers is None else [
        (float(h), float(z)) for h, z in layers]
    if int(points_per_layer) != points_per_layer or points_per_layer < 1:
        raise InputError(f"points_per_layer = {points_per_layer!r}: must be an integer ≥ 1")
    if not (np.isfinite(min_margin) and min_margin >= 0.0):
        raise InputError(f"min_margin = {min_margin!r}: must be a finite number ≥ 0 (N)")
    tasks, index, positions, scenarios, schedules = [], [], [], [], []
    for i, (h, z) in enumerate(layers):
        layered = layer_scenario(scenario, h)
        points = layer_points(layered, h, z, int(points_per_layer), extent, min_margin)
        schedule = None
        if scenario.controller.kind == "lqr_scheduled":
            config = dataclasses.replace(layered.controller.schedule, heights=[z])
            layered = dataclasses.replace(layered, controller=dataclasses.replace(
                layered.controller, schedule=config))
            schedule = design_schedule(layered)
        tasks += [(layered, p, schedule) for p in points]
        scenarios.append(layered)
        schedules.append(schedule)
        index += [i] * len(points)
        positions.append(points)
    own = executor is None
    executor = default_executor(min(len(tasks), os.cpu_count() or 1)) if own else executor
    try:
        results = _results([executor.submit(recorded, certify_point, *task) for task in tasks],
                           progress)
    finally:
        if own:
            executor.shutdown()

    def column(name, default):
        return np.array([r.get(name, default) for r in results], dtype=float)

    return Certification(
        scenario.controller.kind, scenario.plant.model, period, layers, float(min_margin),
        np.array(index),
        np.vstack(positions), np.array([r["saturated"] for r in results]),
        column("spectral_radius", np.nan), column("gain_margin", 0.0),
        column("gain_margin_lower", 0.0), column("delay_margin_samples", 0.0),
        np.array([{True: 1, False: 0, None: -1}[r.get("delay_checked")] for r in results]),
        scenarios, schedules, [r.get("failure", "") for r in results])


@dataclasses.dataclass
class NonlinearCheck:
    """A nonlinear run of the regulating loop at `position`, started `perturbation` (m) off it
    along x: the position error's norm at the start, its peak over the last `tail` of the run
    and the verdict, "settles" (below half the start), "diverges" (above twice the start, or
    the run failed) or "undecided"."""

    position: np.ndarray
    duration: float
    initial_error: float
    final_peak_error: float
    verdict: str
    message: str = ""


def regulate(scenario: Scenario, position, offset, duration, schedule=None):
    """Simulate the sampled loop regulating to `position` (the scenario's plant, controller
    and allocator, the plant built there) for `duration` s (Drake's simulator, the scenario's
    integrator), from rest at the static equilibrium with `offset` added to the first
    len(offset) entries of the plant's state (an estimator starts at the state it observes). Returns (t, the plant's ee_state log (N, 12),
    the start state, a message where the run stopped early, else "")."""
    from pydrake.systems.analysis import ApplySimulatorConfig, Simulator, SimulatorConfig
    from pydrake.systems.framework import DiagramBuilder
    from pydrake.systems.primitives import ConstantVectorSource, LogVectorOutput


    p = np.asarray(position, dtype=float)
    builder = DiagramBuilder()
    plant, controller, allocator = add_control_loop(builder, dataclasses.replace(
        resolve(scenario, design_controller(scenario) if schedule is None else schedule),
        reference_position=p, hold=p))
    for name, value in (("desired_position", p), ("desired_velocity", np.zeros(3)),
                        ("desired_acceleration", np.zeros(3))):
        source = builder.AddSystem(ConstantVectorSource(value))
        builder.Connect(source.get_output_port(), controller.GetInputPort(name))
    period = scenario.controller.period
    log = LogVectorOutput(plant.GetOutputPort("ee_state"), builder, publish_period=period)
    diagram = builder.Build()
    simulator = Simulator(diagram)
    ApplySimulatorConfig(scenario.simulator or SimulatorConfig(), simulator)
    context = simulator.get_mutable_context()
    plant_context = plant.GetMyMutableContextFromRoot(context)
    set_rest_state(plant, allocator, plant_context, p,
                   required_wrench(scenario.plant.mass, scenario.plant.cg_offset))
    x = plant_context.get_continuous_state_vector().CopyToVector()
    offset = np.asarray(offset, dtype=float)
    x[:offset.size] += offset
    plant_context.SetContinuousState(x)
    if diagram.HasSubsystemNamed("state_estimator"):
        estimator = diagram.GetSubsystemByName("state_estimator")
        estimator.SetEstimate(estimator.GetMyMutableContextFromRoot(context), x[:12])
    message = ""
    try:
        simulator.AdvanceTo(duration)
    except (RuntimeError, InputError) as error:
        message = f"the run stopped at t = {context.get_time():.3g} s: {error}"
    data = log.FindLog(context)
    return data.sample_times(), data.data().T, x, message


def nonlinear_check(scenario: Scenario, position, duration=2.0, perturbation=1e-3, tail=0.2,
                    schedule=None) -> NonlinearCheck:
    """`regulate` to `position` from rest moved by `perturbation` along x, for `duration` s,
    judged on the peak error over the last `tail` of the run (`NonlinearCheck`)."""
    p = np.asarray(position, dtype=float)
    t, states, x, message = regulate(scenario, p, [perturbation], duration, schedule)
    error = np.linalg.norm(states[:, :3] - p, axis=1)
    error = np.where(np.isfinite(error), error, np.inf)
    start = float(np.linalg.norm(x[:3] - p))
    late = error[t >= (1.0 - tail) * t[-1]] if len(t) else np.array([np.inf])
    peak = float(late.max()) if late.size else float("inf")
    if message or peak > 2.0 * start:
        verdict = "diverges"
    elif peak < 0.5 * start:
        verdict = "settles"
    else:
        verdict = "undecided"
    return NonlinearCheck(p, float(duration), start, peak, verdict, message)


def least_stable(certification: Certification, count: int) -> list:
    """The `count` certified points of largest spectral radius (the least stable, or the most
    unstable), spread over the layers: first the worst of each layer, then the next worst."""
    held = np.flatnonzero(certification.held)
    order = held[np.argsort(-certification.spectral_radius[held], kind="stable")]
    chosen, layers = [], set()
    for k in order:                       # first the worst of each layer, then the next worst
        if certification.layer[k] not in layers:
            chosen.append(k)
            layers.add(certification.layer[k])
    chosen += [k for k in order if k not in chosen]
    return [int(k) for k in chosen[:count]]


def nonlinear_agreement(certification: Certification, count=5, duration=2.0, executor=None):
    """`nonlinear_check` at the `count` `least_stable` points: [(index, linear verdict
    "stable"/"unstable", NonlinearCheck)], and whether every nonlinear verdict agrees
    (stable ↔ "settles", unstable ↔ "diverges"). A check that raises has the verdict "failed"
    and its cause as its message (and does not agree)."""
    chosen = least_stable(certification, count)
    own = executor is None
    executor = default_executor(min(len(chosen), os.cpu_count() or 1)) if own else executor
    try:
        futures = [executor.submit(
            recorded, nonlinear_check, certification.scenarios[certification.layer[k]],
            certification.positions[k], duration, 1e-3, 0.2,
            certification.schedules[certification.layer[k]]) for k in chosen]
        checks = [f.result() for f in futures]
        checks = [NonlinearCheck(certification.positions[k], float(duration), np.nan, np.nan,
                                 "failed", check.cause) if isinstance(check, Failed) else check
                  for k, check in zip(chosen, checks)]
    finally:
        if own:
            executor.shutdown()
    rows = [(int(k), "stable" if certification.stable[k] else "unstable", check)
            for k, check in zip(chosen, checks)]
    agree = all((verdict == "stable") == (check.verdict == "settles")
                and (verdict == "unstable") == (check.verdict == "diverges")
                for _, verdict, check in rows)
    return rows, agree


def model_error_corners(spread=None) -> np.ndarray:
    """The corners of the model-error box (`c4drake.studies.monte_carlo.ModelErrorSpread`) as
    draws in the order of `monte_carlo.COLUMNS`: the end-effector's mass, the ropes' EA and the
    reels' inertia each at 1 ± its spread (8), times the CG offset at +spread or −spread on
    every axis (2): 16 rows, without encoder noise (the linear loop has none)."""

    spread = spread or ModelErrorSpread()
    spread.validate()
    rows = []
    for sign_cg in (1.0, -1.0):
        for signs in np.ndindex(2, 2, 2):
            s = 1.0 - 2.0 * np.array(signs, dtype=float)
            rows.append([1.0 + s[0] * spread.mass, 1.0 + s[1] * spread.axial_stiffness,
                         1.0 + s[2] * spread.reel_inertia, *(sign_cg * spread.cg_offset
                                                             * np.ones(3)), 0.0])
    return np.array(rows)


def _certify_drawn(scenario: Scenario, position, schedule=None) -> dict:
    """`certify_point` of a drawn plant (runs in a worker); {"saturated": True,
    "no_equilibrium": True} where its regulating loop has no equilibrium near the point."""

    try:
        return certify_point(scenario, position, schedule)
    except NoEquilibrium:
        return {"saturated": True, "no_equilibrium": True}


def certify_model_error(certification: Certification, count=5, spread=None, executor=None,
                        progress=None):
    """The certificate under model error: at each of the `count` `least_stable` points, the
    loop linearised again for every corner of the model-error box (`model_error_corners`) — the
    plant drawn there, the controller keeping its nominal model
    (`c4drake.studies.monte_carlo.perturbed`), the plant linearised at its own rest at the point
    (the offset of the equilibrium that the model error makes is left out; computed torque's
    and the LQR's loops are linearised at the drawn loop's own equilibrium, which may not
    exist: then `no_equilibrium`; a case that raises otherwise: `failed_point`). Returns
    [(point index, corner index, `certify_point` result)], the corners."""

    chosen = least_stable(certification, count)
    corners = model_error_corners(spread)
    tasks = []
    for k in chosen:
        layered = certification.scenarios[certification.layer[k]]
        schedule = certification.schedules[certification.layer[k]]
        tasks += [(k, j, perturbed(layered, corner), schedule) for j, corner in
                  enumerate(corners)]
    own = executor is None
    executor = default_executor(min(len(tasks), os.cpu_count() or 1)) if own else executor
    try:
        results = _results([executor.submit(recorded, _certify_drawn, drawn,
                                            certification.positions[k], schedule)
                            for k, _, drawn, schedule in tasks], progress)
    finally:
        if own:
            executor.shutdown()
    return [(k, j, result) for (k, j, _, _), result in zip(tasks, results)], corners


def model_error_summary(rows, period) -> dict:
    """The worst figures of `certify_model_error`'s rows; the cases that failed, counted by
    cause."""
    failures = [r["failure"] for _, _, r in rows if r.get("failure")]
    held = [r for _, _, r in rows if not r["saturated"] and not r.get("failure")]
    counts = {"points": len({k for k, _, _ in rows}), "cases": len(rows),
              "certified": len(held),
              "no_equilibrium": sum(bool(r.get("no_equilibrium")) for _, _, r in rows),
              "failed": len(failures),
              "failure_causes": failure_counts(cause_kind(c) for c in failures)}
    if not held:
        return counts
    rho = max(r["spectral_radius"] for r in held)
    gain = min(r["gain_margin"] for r in held)
    delay = min(r["delay_margin_samples"] for r in held)
    return {**counts, "stable": sum(r["spectral_radius"] < 1.0 - STABLE_TOL for r in held),
            "worst_spectral_radius": float(rho),
            "worst_gain_margin": None if np.isinf(gain) else float(gain),
            "worst_delay_margin_samples": None if np.isinf(delay) else int(delay),
            "worst_delay_margin_s": None if np.isinf(delay) else float(delay * period)}
