"""The bench's harness: rows, targets and workloads, per-item timing and peak memory, the
machine's description, the report's table and JSON. The scenarios the workloads run are package
data (`SCENARIOS`), so that `c4drake bench` runs from an installed package."""

from __future__ import annotations

import dataclasses
import json
import math
import os
import platform
import time
from importlib import metadata
from pathlib import Path
from typing import Callable, Optional

import numpy as np

from c4drake.io import write_text


#: The scenario files the workloads run: copies of diagrams/ shipped as package data.
SCENARIOS = Path(__file__).resolve().parent / "scenarios"


WORKLOADS = ("W1", "W2", "W3", "W4", "W5", "W6", "W7", "W8", "W9", "W10", "W11")


_SEED = 20260808


@dataclasses.dataclass
class Row:
    """One variant of a workload: per-item times (s), throughput and peak memory (MB)."""

    variant: str
    item: str
    count: int
    median: float
    p95: float
    total: float
    peak_memory_mb: float
    baseline: bool = False
    ratios: dict = dataclasses.field(default_factory=dict)   # baseline variant → ratio
    notes: str = ""

    @property
    def per_second(self) -> float:
        return self.count / self.total if self.total > 0 else math.inf


@dataclasses.dataclass
class Target:
    text: str
    met: bool
    detail: str


@dataclasses.dataclass
class Workload:
    key: str
    title: str
    rows: list = dataclasses.field(default_factory=list)
    targets: list = dataclasses.field(default_factory=list)
    notes: list = dataclasses.field(default_factory=list)
    checks: dict = dataclasses.field(default_factory=dict)
    skipped: str = ""

    def row(self, variant) -> Optional[Row]:
        return next((r for r in self.rows if r.variant == variant), None)

    def compare(self, variant, baselines) -> None:
        """Set `variant`'s ratio to each baseline row that ran."""
        mine = self.row(variant)
        for name in baselines:
            other = self.row(name)
            if mine is not None and other is not None and other.median > 0:
                mine.ratios[name] = mine.median / other.median


def _reset_peak_memory() -> None:
    try:
        with open("/proc/self/clear_refs", "w") as f:
            f.write("5")
    except OSError:
        pass


def peak_memory_mb() -> float:
    """Peak resident set size of this process since the last reset (VmHWM), MB."""
    try:
        with open("/proc/self/status") as f:
            for line in f:
                if line.startswith("VmHWM:"):
                    return int(line.split()[1]) / 1024.0
    except OSError:
        pass
    import resource
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


def time_items(fn: Callable, items, warmup: int = 5):
    """Call fn(item) for every item; returns (results, per-item seconds, total seconds)."""
    items = list(items)
    for item in items[:warmup]:
        fn(item)
    results, times = [], np.empty(len(items))
    clock = time.perf_counter
    start = clock()
    for k, item in enumerate(items):
        t0 = clock()
        results.append(fn(item))
        times[k] = clock() - t0
    return results, times, clock() - start


def _row(variant, item, times, total, baseline=False, notes="", count=None) -> Row:
    times = np.asarray(times, dtype=float)
    return Row(variant, item, len(times) if count is None else count,
               float(np.median(times)), float(np.percentile(times, 95)), float(total),
               peak_memory_mb(), baseline, notes=notes)


def _measure(workload, variant, item, fn, items, baseline=False, warmup=5):
    """Time `fn` over `items` as a row of `workload`; returns the results."""
    _reset_peak_memory()
    results, times, total = time_items(fn, items, warmup)
    workload.rows.append(_row(variant, item, times, total, baseline))
    return results


def _have(module) -> bool:
    try:
        __import__(module)
    except ImportError:
        return False
    return True


def _missing(workload, variant, module) -> None:
    workload.notes.append(f"{variant}: skipped, `{module}` is not installed (pip install "
                          "'c4drake[bench]')")


def _version(package) -> str:
    try:
        return metadata.version(package)
    except metadata.PackageNotFoundError:
        return "not installed"


def machine_info() -> dict:
    """CPU model, cores, memory, OS and the versions the numbers depend on."""
    cpu = platform.processor() or platform.machine()
    memory_gb = float("nan")
    try:
        with open("/proc/cpuinfo") as f:
            cpu = next((line.split(":", 1)[1].strip() for line in f
                        if line.startswith("model name")), cpu)
        with open("/proc/meminfo") as f:
            memory_gb = next(int(line.split()[1]) for line in f
                             if line.startswith("MemTotal")) / 1024.0**2
    except (OSError, StopIteration):
        pass
    return {"cpu": cpu, "cores": os.cpu_count(), "memory_gb": round(memory_gb, 1),
            "os": f"{platform.system()} {platform.release()}",
            "python": platform.python_version(), "numpy": np.__version__,
            "drake": _version("drake"), "scipy": _version("scipy"),
            "quadprog": _version("quadprog"),
            "OPENBLAS_CORETYPE": os.environ.get("OPENBLAS_CORETYPE", "not set")}


def _spin(n):
    """CPU-bound pure Python, no memory traffic: what a pool can gain on this machine."""
    total = 0
    for i in range(n):
        total += i * i
    return total


def _pool_ceiling(pool, cores, n=2_000_000):
    """Speed-up of `_spin` on `pool` over this process, 2 items per core, measured now."""
    start = time.perf_counter()
    for _ in range(2 * cores):
        _spin(n)
    one = time.perf_counter() - start
    start = time.perf_counter()
    list(pool.map(_spin, [n] * (2 * cores)))
    return one / (time.perf_counter() - start)


class _CpuClock:
    """A simulator monitor: the process's CPU time at the first and at the last step (the
    integration's, without the diagram's build and the LQR's design)."""

    def __init__(self):
        self.first = self.last = None

    def __call__(self, context):
        self.last = time.process_time()
        if self.first is None:
            self.first = self.last


def _as_dict(workload: Workload) -> dict:
    data = dataclasses.asdict(workload)
    for row, raw in zip(workload.rows, data["rows"]):
        raw["per_second"] = row.per_second
    return data


def _duration(seconds) -> str:
    for unit, scale in (("s", 1.0), ("ms", 1e-3), ("µs", 1e-6)):
        if seconds >= scale or unit == "µs":
            return f"{seconds / scale:.3g} {unit}"


def format_report(report: dict) -> str:
    """The table: workload, variant, median and p95 per item, ratios, peak memory; the machine
    and the targets."""
    m = report["machine"]
    lines = [f"c4drake bench{' --quick' if report['quick'] else ''} — {m['cpu']}, "
             f"{m['cores']} cores, {m['memory_gb']} GB, {m['os']}; Python {m['python']}, "
             f"numpy {m['numpy']}, drake {m['drake']}, scipy {m['scipy']}, quadprog "
             f"{m['quadprog']}, OPENBLAS_CORETYPE {m['OPENBLAS_CORETYPE']}", ""]
    header = ("workload", "variant", "item", "median", "p95", "items/s", "ratio (c4drake ÷ peer)",
              "peak MB", "notes")
    table = []
    for w in report["workloads"]:
        if w["skipped"]:
            table.append((w["key"], w["skipped"], "", "", "", "", "", "", ""))
            continue
        for row in w["rows"]:
            ratios = "; ".join(f"{v:.2f} {k.split(': ')[-1]}" for k, v in row["ratios"].items())
            table.append((w["key"], row["variant"], row["item"], _duration(row["median"]),
                          _duration(row["p95"]), f"{row['per_second']:.4g}",
                          ratios or ("peer" if row["baseline"] else ""),
                          f"{row['peak_memory_mb']:.0f}", row["notes"]))
    widths = [max(len(str(r[i])) for r in table + [header]) for i in range(len(header))]
    for r in [header, tuple("-" * n for n in widths)] + table:
        lines.append("  ".join(str(c).ljust(n) for c, n in zip(r, widths)).rstrip())
    lines.append("")
    for w in report["workloads"]:
        for t in w["targets"]:
            lines.append(f"{w['key']} target {'met   ' if t['met'] else 'MISSED'} {t['text']}: "
                         f"{t['detail']}")
        for note in w["notes"]:
            lines.append(f"{w['key']} note: {note}")
    return "\n".join(lines)


def write_json(report: dict, path) -> Path:
    """The report as JSON, written atomically (`c4drake.io.write_text`)."""

    return write_text(path, json.dumps(report, indent=2, default=float) + "\n")
