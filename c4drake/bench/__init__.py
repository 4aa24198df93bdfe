"""`c4drake bench`: c4drake against peers, measured in the same run. `harness` (rows, timing,
memory, the report), `peers` (quadprog, OSQP, scipy, HiGHS), `workloads` (W1 … W9 and `run`);
the scenario files they run are package data (`scenarios/`)."""

from c4drake.bench.harness import SCENARIOS, WORKLOADS, format_report, write_json
from c4drake.bench.workloads import run

__all__ = ["SCENARIOS", "WORKLOADS", "format_report", "run", "write_json"]
