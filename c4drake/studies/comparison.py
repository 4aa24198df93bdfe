"""The controllers compared (`c4drake compare`): each controller of the library on each plant
with winches, on the shipped realistic paths (the paper's circle at its three layers, the
contour-crafting wall), sampled at 1 kHz, with the estimated state — peak and RMS position error
after the ramp-in, tensions, motor torque and power; a run whose error exceeds `max_error` is
stopped and reported as diverged.

Each case is a scenario file with the YAML overrides of its controller (`CONTROLLERS`) and of its
plant (`PLANTS`), so any case is reproduced by `c4drake simulate FILE --set '…'` with the text
`case_overrides` gives. The choices, per plant:

- "elastic": straight elastic ropes on winches, t_min = 100 N (the paper's floor; the straight
  QP allocation at 500 N drives the lower cables of the z = 3 m layer to t_max and the LQR,
  designed on a smooth allocation, then diverges);
- "catenary": the ropes sag, t_min = 500 N (at 100 N the far upper cables hang metres slack);
  computed torque allocates with sag (`allocator.cables: catenary`, as its certification
  does); the composite controller and the LQR keep the straight allocation they are built on,
  the LQR designed on the elastic twin (`c4drake.design.lqr_schedule.design_twin`).

The controllers keep the tunings of their shipped files: computed torque at the paper's
ω_n = 50 rad/s, the scheduled LQR at ω_n = 20 rad/s (a 9 × 9 schedule), the composite controller at
ω_n = 15 rad/s with ζ_f = 0.5, the cascade as in `realistic_circle_z3.yaml`.
"""

from __future__ import annotations

import dataclasses
import time
from pathlib import Path

import numpy as np

from c4drake.errors import InputError
from c4drake.io import atomic_path, csv_text
from c4drake.scenario import load_scenario
from c4drake.run.simulation import simulate
from c4drake.studies.executors import Failed, default_executor, failure_counts, recorded

#: The controllers compared, by `controller.kind`: their overrides.
CONTROLLERS = {
    "computed_torque": {"controller": {"kind": "computed_torque", "omega_n": 50.0, "zeta": 1.0},
                        "allocator": {"method": "qp", "saturation": "scale"}},
    "lqr_scheduled": {"controller": {"kind": "lqr_scheduled", "omega_n": 20.0, "zeta": 1.0,
                                     "schedule": {"grid": 9}},
                      "allocator": {"method": "qp", "saturation": "scale"}},
    "composite": {"controller": {"kind": "composite", "omega_n": 15.0, "zeta": 1.0,
                                 "composite": {"fast_damping": 0.5, "reel_feedforward": True}},
                  "allocator": {"method": "qp", "saturation": "scale"}},
    "cascade": {"controller": {"kind": "cascade"}},
}

#: The plants, by `plant.model`: their overrides.
PLANTS = {
    "catenary": {"plant": {"model": "catenary"}, "allocator": {"t_min": 500.0}},
    "elastic": {"plant": {"model": "elastic"}, "allocator": {"t_min": 100.0}},
}

#: The controllers that allocate with sag on the catenary plant.
SAGGING_ALLOCATION = ("computed_torque",)

#: The paths compared: the shipped realistic scenario files (in `diagrams/`).
PATHS = ("realistic_wall.yaml", "realistic_circle_z3.yaml", "realistic_circle_z18.yaml",
         "realistic_circle_z33.yaml")

#: The columns of a row (`run_case`), after the case's controller, plant and path. `status`:
#: "ok", "slack" (a cable went slack), "diverged" (stopped at `max_error`) or "failed" (the
#: integrator stopped, or the case raised); `failure`: why a failed case failed (the stop
#: event's kind, "integrator_failure", or the exception's type; its `message` says more).
COLUMNS = ("status", "failure", "t_end", "peak_error_tracking", "rms_error_tracking", "peak_error",
           "min_applied_tension", "max_applied_tension", "peak_motor_torque",
           "peak_motor_power", "peak_braking_power", "peak_total_power", "wall_time",
           "message")


def _merge(into: dict, more: dict) -> dict:
    for key, value in more.items():
        if isinstance(value, dict) and isinstance(into.get(key), dict):
            _merge(into[key], value)
        else:
            into[key] = value
    return into


def case_overrides(controller: str, plant: str) -> str:
    """The YAML overrides of a case (for `--set`): the controller's, the plant's, the estimator
    on."""
    import copy
    import json

    if controller not in CONTROLLERS:
        raise InputError(f"controller = {controller!r}: must be one of {list(CONTROLLERS)}")
    if plant not in PLANTS:
        raise InputError(f"plant = {plant!r}: must be one of {list(PLANTS)}")
    text = _merge(copy.deepcopy(CONTROLLERS[controller]), PLANTS[plant])
    _merge(text, {"estimator": {"source": "estimate"}})
    if plant == "catenary" and controller in SAGGING_ALLOCATION:
        _merge(text, {"allocator": {"cables": "catenary"}})
    return json.dumps(text)


def case_scenario(path, controller: str, plant: str, duration=None, overrides=None):
    """The scenario of a case: the file `path` with `case_overrides`, then the user's
    `overrides` (YAML, `--set`)."""
    return load_scenario(path, text=(case_overrides(controller, plant), overrides),
                         duration=duration)


def run_case(path, controller: str, plant: str, duration=None, max_error=0.1,
             overrides=None) -> dict:
    """One case (runs in a worker): its row (`COLUMNS`)."""
    import warnings


    start = time.perf_counter()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        scenario = case_scenario(path, controller, plant, duration, overrides)
    result = simulate(scenario, max_error=max_error)
    summary = result.summary()
    kinds = {e.kind for e in result.events}
    status = ("diverged" if "diverged" in kinds else "failed" if result.partial
              else "slack" if result.slack_events else "ok")
    row = {"controller": controller, "plant": plant, "path": Path(path).stem, "status": status,
           "failure": result.events[-1].kind if status == "failed" else "",
           "t_end": float(result.t[-1]) if len(result.t) else 0.0,
           "wall_time": time.perf_counter() - start, "message": result.message}
    for key in COLUMNS:
        if key not in row:
            value = summary.get(key)
            row[key] = np.nan if value is None else float(value)
    return row


def failed_case(path, controller: str, plant: str, failure) -> dict:
    """The row of a case that raised (`failure`, an `executors.Failed`): no figures, its
    cause as the message."""
    row = {key: np.nan for key in COLUMNS}
    row.update(controller=controller, plant=plant, path=Path(path).stem, status="failed",
               failure=failure.kind, message=failure.cause)
    return row


@dataclasses.dataclass
class Comparison:
    """The rows (one per case, `COLUMNS` after controller, plant and path) and the wall time."""

    rows: list
    wall_time: float

    def failure_counts(self) -> dict:
        """The failed cases counted by cause (`failure`)."""

        return failure_counts(row["failure"] for row in self.rows)

    def write_csv(self, path):
        keys = ("controller", "plant", "path") + COLUMNS
        with atomic_path(path) as tmp, open(tmp, "w") as f:
            f.write(",".join(keys) + "\n")
            for row in self.rows:
                cells = [f"{row[k]:.6g}" if isinstance(row[k], float) else
                         csv_text(row[k]) if k == "message" else str(row[k]) for k in keys]
                f.write(",".join(cells) + "\n")
        return path


def compare(controllers=tuple(CONTROLLERS), plants=tuple(PLANTS), paths=None, duration=None,
            max_error=0.1, executor=None, progress=None, overrides=None) -> Comparison:
    """Every case of `controllers` × `plants` × `paths` (scenario files; default the shipped
    `PATHS`), each `duration` s (default the file's), stopped where the error exceeds
    `max_error` m, with the YAML `overrides` (`--set`) on every case, on `executor` (default a `RecyclingProcessPool` over the cores);
    `progress(done, total)`. Every case's scenario is loaded first (a bad one: InputError
    before any run); a case that raises is a row with its cause (`failed_case`) and the others
    go on."""

    if paths is None:
        folder = Path(__file__).resolve().parents[2] / "diagrams"
        paths = [folder / name for name in PATHS]
    cases = [(str(p), c, q) for p in paths for q in plants for c in controllers]
    for case in cases:
        case_scenario(*case, duration, overrides)                     # a bad case fails here
    own = executor is None
    executor = default_executor() if own else executor
    start = time.perf_counter()
    try:
        futures = [executor.submit(recorded, run_case, *case, duration, max_error,
                                   overrides)
                   for case in cases]
        rows = []
        for k, (case, future) in enumerate(zip(cases, futures)):
            row = future.result()
            rows.append(failed_case(*case, row) if isinstance(row, Failed) else row)
            if progress is not None:
                progress(k + 1, len(cases))
    finally:
        if own:
            executor.shutdown()
    return Comparison(rows, time.perf_counter() - start)
