"""Monte-Carlo of the closed loop under model error (`c4drake montecarlo`): nonlinear runs of a
scenario whose plant is drawn about the controller's model, on the executors.

Each run keeps the controller's model at the scenario's (nominal) values (`controller.model`:
mass, inertia, CG, EA, reel inertia, rope weight, damping ratio; everything on the controller's
side is built from it, `Scenario.controller_view`) and draws the plant's, independently and
uniformly within `ModelErrorSpread`: the end-effector's mass (±10 %), the ropes' EA (±20 %,
given as `plant.cable.EA`), the reels' inertia (±20 %) and the CG (±5 cm per axis); the encoders
read with a Gaussian length noise of `encoder_noise` (m) and the run's own seed. The rope's weight
and the geometry stay exact. The draws come from one seeded generator, so a study is
reproducible run for run.
"""

from __future__ import annotations

import dataclasses
import time

import numpy as np

from c4drake.errors import InputError
from c4drake.scenario import Scenario
from c4drake.studies.executors import default_executor
from c4drake.validation import finite_number

#: The draws' columns.
COLUMNS = ("mass_factor", "axial_stiffness_factor", "reel_inertia_factor", "cg_x", "cg_y",
           "cg_z", "encoder_noise")


@dataclasses.dataclass
class ModelErrorSpread:
    """Half-widths of the uniform draws: relative for `mass`, `axial_stiffness` and
    `reel_inertia`, metres per axis for `cg_offset`; `encoder_noise` the encoders' length noise
    (m, standard deviation)."""

    mass: float = 0.10
    axial_stiffness: float = 0.20
    reel_inertia: float = 0.20
    cg_offset: float = 0.05
    encoder_noise: float = 1.0e-6

    def validate(self) -> None:
        for name in ("mass", "axial_stiffness", "reel_inertia"):
            value = finite_number(getattr(self, name), name, "relative", 0.0)
            if value >= 1.0:
                raise InputError(f"{name} = {value!r}: a relative spread must be below 1")
        finite_number(self.cg_offset, "cg_offset", "m", 0.0)
        finite_number(self.encoder_noise, "encoder_noise", "m", 0.0)


def draw_model_errors(runs: int, seed: int, spread: ModelErrorSpread) -> np.ndarray:
    """(runs, 7) draws in the order of `COLUMNS`."""
    spread.validate()
    rng = np.random.default_rng(seed)
    u = rng.uniform(-1.0, 1.0, size=(runs, 6))
    factors = 1.0 + u[:, :3] * [spread.mass, spread.axial_stiffness, spread.reel_inertia]
    return np.column_stack([factors, spread.cg_offset * u[:, 3:],
                            np.full(runs, spread.encoder_noise)])


def perturbed(scenario: Scenario, draw, seed: int = 0) -> Scenario:
    """The scenario with its plant drawn (`draw`, one row of `draw_model_errors`: the EA as
    `plant.cable.EA`, the rope's weight held) and its controller's model held at the nominal
    values (`ControllerModelConfig.resolved`: every field given, so nothing on the controller's
    side follows the drawn plant)."""
    plant, cable = scenario.plant, scenario.plant.cable
    mass_f, ea_f, reel_f = (float(v) for v in draw[:3])
    nominal = scenario.controller.model.resolved(plant, scenario.geometry.ee_side)
    drawn = dataclasses.replace(
        plant, mass=plant.mass * mass_f, inertia=(plant.inertia_moments(
            scenario.geometry.ee_side) * mass_f).tolist(),
        cg_offset=[float(c + d) for c, d in zip(plant.cg_offset, draw[3:6])],
        cable=dataclasses.replace(cable, EA=cable.axial_stiffness() * ea_f,
                                  weight_per_length=cable.weight(),
                                  reel_inertia=cable.reel_inertia * reel_f))
    encoders = dataclasses.replace(scenario.sensors.encoders, noise=float(draw[6]),
                                   seed=int(seed))
    return dataclasses.replace(
        scenario, plant=drawn, controller=dataclasses.replace(scenario.controller,
                                                              model=nominal),
        sensors=dataclasses.replace(scenario.sensors, encoders=encoders))


def run_drawn(scenario: Scenario, simulator_yaml: str, draw, seed: int) -> dict:
    """One nonlinear run (runs in a worker; `scenario` without its `SimulatorConfig`, which does
    not pickle, given as `simulator_yaml`): its peak tracking error after the ramp-in, peak
    error, applied tension range, whether it ended early."""
    from pydrake.common.yaml import yaml_load_typed
    from pydrake.systems.analysis import SimulatorConfig

    from c4drake.simulation import simulate

    simulator = yaml_load_typed(schema=SimulatorConfig, data=simulator_yaml)
    result = simulate(perturbed(dataclasses.replace(scenario, simulator=simulator), draw, seed))
    summary = result.summary()
    tracking = summary.get("peak_error_tracking")
    return {"peak_error_tracking": np.inf if tracking is None or result.partial else tracking,
            "peak_error": summary.get("peak_error", np.inf),
            "min_tension": float(result.applied_tensions.min()) if len(result.t) else np.nan,
            "max_tension": float(result.applied_tensions.max()) if len(result.t) else np.nan,
            "partial": bool(result.partial)}


@dataclasses.dataclass
class MonteCarlo:
    """The draws (runs, 7), each run's results, the wall time (s) and the seed."""

    draws: np.ndarray
    results: list
    wall_time: float
    seed: int

    def peak_errors(self) -> np.ndarray:
        return np.array([r["peak_error_tracking"] for r in self.results])

    def summary(self) -> dict:
        e = self.peak_errors()
        finite = e[np.isfinite(e)]
        stats = {f"p{q}": float(np.percentile(finite, q)) for q in (50, 90, 95, 99)} \
            if finite.size else {}
        return {"runs": len(self.results), "seed": self.seed,
                "failed_runs": int(np.sum(~np.isfinite(e))),
                "peak_error_tracking": {**stats, "max": float(e.max()) if e.size else None},
                "max_tension": float(max(r["max_tension"] for r in self.results)),
                "min_tension": float(min(r["min_tension"] for r in self.results)),
                "wall_time_s": round(self.wall_time, 1)}

    def write_csv(self, path):
        from c4drake.io import atomic_path

        keys = ("peak_error_tracking", "peak_error", "min_tension", "max_tension", "partial")
        with atomic_path(path) as tmp, open(tmp, "w") as f:
            f.write(",".join(("run",) + COLUMNS + keys) + "\n")
            for k, (draw, result) in enumerate(zip(self.draws, self.results)):
                f.write(",".join([str(k)] + [f"{v:.10g}" for v in draw]
                                 + [f"{float(result[key]):.10g}" for key in keys]) + "\n")
        return path


def monte_carlo(scenario: Scenario, runs=200, seed=0, spread=None, executor=None,
                progress=None) -> MonteCarlo:
    """`runs` nonlinear runs of `scenario` under drawn model error (module docstring) on
    `executor` (default a `RecyclingProcessPool` over the cores); `progress(done, total)`."""
    if isinstance(runs, bool) or not isinstance(runs, int) or runs < 1:
        raise InputError(f"runs = {runs!r}: must be an integer ≥ 1")
    scenario.validate()
    draws = draw_model_errors(runs, seed, spread or ModelErrorSpread())
    perturbed(scenario, draws[0], seed)                 # a bad scenario fails here, once
    from pydrake.common.yaml import yaml_dump_typed

    own = executor is None
    executor = default_executor() if own else executor
    simulator_yaml = yaml_dump_typed(scenario.simulator)
    portable = dataclasses.replace(scenario, simulator=None)
    start = time.perf_counter()
    try:
        futures = [executor.submit(run_drawn, portable, simulator_yaml, draw, seed + 1 + k)
                   for k, draw in enumerate(draws)]
        results = []
        for k, future in enumerate(futures):
            results.append(future.result())
            if progress is not None:
                progress(k + 1, runs)
    finally:
        if own:
            executor.shutdown()
    return MonteCarlo(draws, results, time.perf_counter() - start, seed)
