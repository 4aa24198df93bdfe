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

A run that raises (e.g. a drawn plant whose loop cannot be built) or stops early is a result:
recorded with its cause, counted in the summary, and the others go on. The figure, the peak
tracking error, is measured after the trajectory's ramp-in, so a duration that ends inside it is
refused before any run (`check_outlasts_ramp_in`).
"""

from __future__ import annotations

import dataclasses
import time

import numpy as np

from c4drake.errors import InputError
from c4drake.io import atomic_path, csv_text
from c4drake.run.results import ramp_in_time
from c4drake.scenario import Scenario
from c4drake.run.simulation import simulate
from c4drake.studies.executors import Failed, default_executor, failure_counts, recorded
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


def check_outlasts_ramp_in(scenario: Scenario, field: str = "duration",
                           source: str = "the scenario") -> None:
    """InputError unless the runs of `scenario` end after its trajectory's ramp-in by at least
    one log sample: the study's figure is the tracking error after it (a run inside the ramp-in
    has none). `field` names the duration's option, `source` where the ramp-in comes from."""
    ramp = ramp_in_time(scenario.trajectory)
    duration = scenario.simulation_duration()
    start = float(getattr(scenario.simulator, "start_time", 0.0) or 0.0)
    needed = ramp + scenario.log_period - start
    if ramp > 0.0 and duration < needed - 1e-9:                 # 1 ns: the sum's round-off
        raise InputError(
            f"{field} = {duration:g} s: the runs would end inside the trajectory's ramp-in "
            f"(trajectory.ramp_time = {ramp:g} s, from {source}) or before a log sample after "
            f"it, where the Monte-Carlo measures the tracking error; give at least {needed:g} s "
            f"(the ramp-in and one log period, log_period = {scenario.log_period:g} s)")


def run_drawn(scenario: Scenario, simulator_yaml: str, draw, seed: int) -> dict:
    """One nonlinear run (runs in a worker; `scenario` without its `SimulatorConfig`, which does
    not pickle, given as `simulator_yaml`): its peak tracking error after the ramp-in, peak
    error, applied tension range, whether it ended early and why (`failure`, the cause; `kind`,
    the stop event's: "integrator_failure" or "interrupted"; both "" for a run to its end)."""
    from pydrake.common.yaml import yaml_load_typed
    from pydrake.systems.analysis import SimulatorConfig


    simulator = yaml_load_typed(schema=SimulatorConfig, data=simulator_yaml)
    result = simulate(perturbed(dataclasses.replace(scenario, simulator=simulator), draw, seed))
    summary = result.summary()
    tracking = summary.get("peak_error_tracking")
    return {"peak_error_tracking": np.inf if tracking is None or result.partial else tracking,
            "peak_error": summary.get("peak_error", np.inf),
            "min_tension": float(result.applied_tensions.min()) if len(result.t) else np.nan,
            "max_tension": float(result.applied_tensions.max()) if len(result.t) else np.nan,
            "partial": bool(result.partial),
            "failure": result.message if result.partial else "",
            "kind": result.events[-1].kind if result.partial and result.events else ""}


def failed_run(failure: Failed) -> dict:
    """The results of a run that raised (`failure`): no figures, its cause."""
    return {"peak_error_tracking": np.nan, "peak_error": np.nan, "min_tension": np.nan,
            "max_tension": np.nan, "partial": True, "failure": failure.cause,
            "kind": failure.kind}


@dataclasses.dataclass
class MonteCarlo:
    """The draws (runs, 7), each run's results (`run_drawn`; `failed_run` for one that
    raised), the wall time (s) and the seed."""

    draws: np.ndarray
    results: list
    wall_time: float
    seed: int

    def peak_errors(self) -> np.ndarray:
        """Each run's peak tracking error (m): inf for a run that stopped early, NaN for one
        that raised."""
        return np.array([r["peak_error_tracking"] for r in self.results])

    def failed(self) -> np.ndarray:
        """Whether each run failed: it raised or stopped before its end (its `failure`)."""
        return np.array([bool(r["failure"]) for r in self.results])

    def summary(self) -> dict:
        """The peak tracking error's percentiles and maximum over the runs that ended (None
        without one), the applied tensions' range over every run that has samples, and the
        failed runs, counted by cause (`kind`: the exception's type or the stop event's)."""
        e = self.peak_errors()[~self.failed()]
        e = e[np.isfinite(e)]                         # valid JSON whatever a run measured
        stats = {f"p{q}": float(np.percentile(e, q)) for q in (50, 90, 95, 99)} if e.size else {}
        high = [r["max_tension"] for r in self.results if np.isfinite(r["max_tension"])]
        low = [r["min_tension"] for r in self.results if np.isfinite(r["min_tension"])]
        return {"runs": len(self.results), "seed": self.seed,
                "failed_runs": int(self.failed().sum()),
                "failure_causes": failure_counts(r["kind"] for r in self.results),
                "peak_error_tracking": {**stats, "max": float(e.max()) if e.size else None},
                "max_tension": float(max(high)) if high else None,
                "min_tension": float(min(low)) if low else None,
                "wall_time_s": round(self.wall_time, 1)}

    def write_csv(self, path):
        """runs.csv: per run its draws, its figures and, last, why it failed ("" if not)."""

        keys = ("peak_error_tracking", "peak_error", "min_tension", "max_tension", "partial")
        with atomic_path(path) as tmp, open(tmp, "w") as f:
            f.write(",".join(("run",) + COLUMNS + keys + ("failure",)) + "\n")
            for k, (draw, result) in enumerate(zip(self.draws, self.results)):
                f.write(",".join([str(k)] + [f"{v:.10g}" for v in draw]
                                 + [f"{float(result[key]):.10g}" for key in keys]
                                 + [csv_text(result["failure"])]) + "\n")
        return path


def monte_carlo(scenario: Scenario, runs=200, seed=0, spread=None, executor=None,
                progress=None) -> MonteCarlo:
    """`runs` nonlinear runs of `scenario` under drawn model error (module docstring) on
    `executor` (default a `RecyclingProcessPool` over the cores); `progress(done, total)`. A run
    that raises is recorded with its cause (`failed_run`) and the others go on; a bad scenario
    (InputError) stops the study before any run."""
    if isinstance(runs, bool) or not isinstance(runs, int) or runs < 1:
        raise InputError(f"runs = {runs!r}: must be an integer ≥ 1")
    scenario.validate()
    check_outlasts_ramp_in(scenario)
    draws = draw_model_errors(runs, seed, spread or ModelErrorSpread())
    perturbed(scenario, draws[0], seed)                 # a bad scenario fails here, once
    from pydrake.common.yaml import yaml_dump_typed

    own = executor is None
    executor = default_executor() if own else executor
    simulator_yaml = yaml_dump_typed(scenario.simulator)
    portable = dataclasses.replace(scenario, simulator=None)
    start = time.perf_counter()
    try:
        futures = [executor.submit(recorded, run_drawn, portable, simulator_yaml, draw,
                                   seed + 1 + k) for k, draw in enumerate(draws)]
        results = []
        for k, future in enumerate(futures):
            result = future.result()
            results.append(failed_run(result) if isinstance(result, Failed) else result)
            if progress is not None:
                progress(k + 1, runs)
    finally:
        if own:
            executor.shutdown()
    return MonteCarlo(draws, results, time.perf_counter() - start, seed)
