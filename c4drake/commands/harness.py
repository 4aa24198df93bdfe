"""What the commands share, so that every command speaks the same way (`c4drake COMMAND
[INPUT…] [options]`): the scenario as the first positional (the old `--scenario FILE` kept with a
deprecation note), `--out DIR`, `--set YAML`, `--workers`/`--dask`, `--no-plots`, `--no-progress`
and its progress display; errors naming the flag the user typed; `summary.json` with a `units`
map and the files relative to `--out`; the output folder checked and locked before any work."""

from __future__ import annotations

import argparse
import contextlib
import json
import math
import sys
import time
from concurrent.futures import Executor
from pathlib import Path

from c4drake.errors import InputError
from c4drake.io import OutputFolder, output_lock, write_text
from c4drake.studies.executors import default_executor

SCENARIO_HELP = "scenario YAML file, e.g. diagrams/paper_circle.yaml"


def add_scenario(parser, help: str = SCENARIO_HELP, optional: bool = False,
                 deprecated_option: bool = False) -> None:
    """The scenario, the command's first positional (`optional`: it may be left out).
    `deprecated_option`: the old `--scenario FILE` is still accepted (hidden from the help;
    `scenario_from_option` resolves it with a one-line note)."""
    parser.add_argument("scenario", type=Path, nargs="?" if optional else None,
                        default=None, metavar="SCENARIO", help=help)
    if deprecated_option:
        parser.add_argument("--scenario", dest="scenario_option", type=Path, default=None,
                            help=argparse.SUPPRESS)


def deprecated(command: str, old: str, new: str) -> None:
    """The one-line note on stderr for an old form that still works."""
    print(f"c4drake {command}: note: {old} is deprecated; write {new}", file=sys.stderr)


def add_out(parser, help: str, default=None) -> None:
    parser.add_argument("--out", type=Path, default=default, metavar="DIR", help=help)


def add_set(parser, help: str = "YAML overrides merged into the scenario, e.g. "
                                "'{controller: {omega_n: 250}}'") -> None:
    parser.add_argument("--set", dest="overrides", default=None, metavar="YAML", help=help)


def add_executor(parser) -> None:
    """`--workers N` (a local process pool) and `--dask ADDRESS`."""
    parser.add_argument("--workers", type=int, default=None,
                        help="processes of the local pool (default: the machine's cores)")
    parser.add_argument("--dask", default=None, metavar="ADDRESS",
                        help="run on the Dask scheduler at ADDRESS (needs dask[distributed])")


def add_no_plots(parser, help: str = "skip the PNG plots") -> None:
    parser.add_argument("--no-plots", action="store_true", help=help)


def add_no_progress(parser) -> None:
    parser.add_argument("--no-progress", action="store_true",
                        help="no progress display (done of how many, time left) on stderr")


def out_path(args, default: str) -> Path:
    """`--out`, or results/`default` when it is not given."""
    return args.out if args.out is not None else Path("results") / default


def at_least(value, option: str, minimum: int = 1) -> None:
    """InputError unless the count option `option` is ≥ `minimum` (None: not given, accepted)."""
    if value is not None and value < minimum:
        raise InputError(f"{option} {value}: must be ≥ {minimum}")


def typed(option: str, value) -> str:
    """`option` with `value` as the user typed it: "--omega-n -5 10", "--z 80"."""
    values = value if isinstance(value, (list, tuple)) else [value]
    return " ".join([option] + [f"{v:g}" if isinstance(v, float) else str(v) for v in values])


@contextlib.contextmanager
def flag_names(names: dict):
    """Errors of the code inside named by the flag the user typed: an InputError whose message
    starts with an internal name of `names` ("omega_n_values = [-5.0]: …",
    "geometry.lower_pulley_heights[0] = -1.0: …", "grid: …") is raised again as
    "<flag as typed>: …" (`names`: internal name → flag text, e.g. `typed("--z", args.z)`)."""
    try:
        yield
    except InputError as e:
        text = str(e)
        for internal, flag in names.items():
            if text.startswith(internal) and text[len(internal):len(internal) + 1] in " [=:":
                reason = text.split(": ", 1)[1] if ": " in text else text
                raise InputError(f"{flag}: {reason}") from None
        raise


def frame_statement(geometry) -> str:
    """The one statement of where the end-effector centre may be, for every command that takes
    workspace points (linearize, workspace, certify): |x|, |y| < a/2 − s/2 and
    s/2 ≤ z ≤ H − s/2 (`diagrams/conventions.md`)."""
    half, s = 0.5 * (geometry.frame_side - geometry.ee_side), geometry.ee_side
    return (f"the end-effector centre must lie inside the frame, |x|, |y| < {half:g} m and "
            f"{0.5 * s:g} ≤ z ≤ {geometry.frame_height - 0.5 * s:g} m")


def in_frame(geometry, x: float, y: float, z: float | None = None) -> bool:
    """Whether (x, y[, z]) satisfies `frame_statement`."""
    half = 0.5 * (geometry.frame_side - geometry.ee_side)
    inside = abs(x) < half and abs(y) < half
    if z is not None:
        inside = inside and 0.5 * geometry.ee_side <= z <= (geometry.frame_height
                                                             - 0.5 * geometry.ee_side)
    return inside


def in_output_folder(out: Path, files, work) -> int:
    """`work(folder)` with `out` checked and locked first (`OutputFolder`: only `files` may be
    there), the folder committed when it returns; its exit status."""
    with OutputFolder(out, "--out", files) as folder:
        code = work(folder)
        folder.commit()
    return code


def locked(out: Path, work) -> int:
    """`work()` with `out` checked and locked before it starts (`output_lock`)."""
    with output_lock(out, "--out"):
        return work()


class Progress:
    """A `progress(done, total)` callback showing "  done of total <what>, E s, about L s left"
    on stderr (left: the elapsed time per item times the items left), at the first and the last
    item and otherwise at most every `interval` seconds; silent when not `enabled`."""

    def __init__(self, what: str, enabled: bool = True, interval: float = 2.0, stream=None):
        self.what, self.enabled, self.interval = what, enabled, interval
        self.stream = stream
        self.start = time.perf_counter()
        self.shown = -math.inf

    def __call__(self, done: int, total: int) -> None:
        if not self.enabled:
            return
        now = time.perf_counter()
        if 0 < done < total and now - self.shown < self.interval:
            return
        self.shown = now
        elapsed = now - self.start
        line = f"  {done} of {total} {self.what}, {elapsed:.0f} s"
        if 0 < done < total:
            line += f", about {elapsed / done * (total - done):.0f} s left"
        print(line, file=self.stream or sys.stderr, flush=True)


class CountingExecutor(Executor):
    """`inner` (any `concurrent.futures.Executor`) calling `progress(done, submitted)` as each
    task finishes: a progress display for a study that takes an executor but no callback."""

    def __init__(self, inner, progress):
        self.inner, self.progress = inner, progress
        self.submitted = self.done = 0

    def submit(self, fn, /, *args, **kwargs):
        future = self.inner.submit(fn, *args, **kwargs)
        self.submitted += 1
        future.add_done_callback(self._finished)
        return future

    def _finished(self, _future) -> None:
        self.done += 1
        self.progress(self.done, self.submitted)

    def shutdown(self, wait=True, **kwargs):
        self.inner.shutdown(wait, **kwargs)


@contextlib.contextmanager
def counted(executor, progress, workers=None):
    """`executor` (None: a `default_executor(workers)`, closed on exit) wrapped in a
    `CountingExecutor` reporting to `progress`."""
    own = executor is None
    inner = default_executor(workers) if own else executor
    try:
        yield CountingExecutor(inner, progress)
    finally:
        if own:
            inner.shutdown()


#: Units of the keys every command's summary.json may hold ("" for text, counts and other
#: numbers without a unit); each command adds its own.
UNITS = {"files": "", "scenario": "", "checks": "", "toolpath": "", "partial": "", "message": "",
         "failure": "", "wall_time_s": "s", "wall_time": "s", "t_min": "N", "t_max": "N",
         "plant": "", "controller": "", "period": "s", "units": "", "columns": "",
         "failure_causes": "", "failed_points": "", "points": "", "name": "", "title": ""}


def keys(value, named=()) -> list[str]:
    """Every key of `value`'s dicts, nested in dicts and lists, in order, once; the keys of a
    dict that maps names to values (`NAMED` and `named`: e.g. `failure_causes`, a dict per
    cable) are not keys."""
    found, named = [], set(NAMED) | set(named)

    def walk(v, as_names=False):
        if isinstance(v, dict):
            for k, item in v.items():
                if not as_names and k not in found:
                    found.append(k)
                if as_names or k not in OPAQUE:
                    walk(item, as_names=not as_names and k in named)
        elif isinstance(v, (list, tuple)):
            for item in v:
                walk(item)

    walk(value)
    return found


#: Keys whose values are not walked for keys: the maps of units themselves, and bench's
#: `checks` (each named by what it measures, its unit in its name: "final_position_gap_m").
OPAQUE = ("columns", "units", "checks")
#: Keys whose dict maps names (a failure kind, a status, a file) to values, not keys to values.
NAMED = ("failure_causes", "status_counts", "event_counts")


def units_of(summary: dict, units: dict, named=()) -> dict:
    """The `units` map of `summary`: each of its keys (`keys`) → its unit from `units` or the
    shared `UNITS`; a key with no unit known maps to None (tests/test_commands_summary.py
    fails on it)."""
    table = {**UNITS, **units}
    return {k: table.get(k) for k in keys(summary, named)}


def relative_files(files, out: Path) -> list[str]:
    """File names relative to `out` (a path inside `out`, or already relative)."""
    names = []
    for f in files:
        f = Path(f)
        try:
            names.append(f.relative_to(out).as_posix() if f.is_absolute() or
                         f.parts[:len(out.parts)] == out.parts else f.as_posix())
        except ValueError:
            names.append(f.name)
    return names


def summary_text(summary: dict, units: dict, columns: dict | None = None, named=()) -> str:
    """`summary` as summary.json: with its `units` map (and `columns`: each CSV's column →
    unit, when the command writes CSV files; `named`: the keys whose dicts map names to values,
    `keys`)."""
    out = dict(summary)
    if columns:
        out["columns"] = columns
    out["units"] = {}
    out["units"] = units_of(out, units, named)
    return json.dumps(_clean(out), indent=1, allow_nan=False) + "\n"


def _clean(value):
    """`value` as plain JSON data: numpy scalars and arrays as numbers and lists, paths as
    text, a number that is not finite as None."""
    if isinstance(value, dict):
        return {str(k): _clean(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_clean(v) for v in value]
    if hasattr(value, "tolist"):
        return _clean(value.tolist())
    if isinstance(value, Path):
        return value.as_posix()
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


def write_summary(path: Path, summary: dict, units: dict, columns: dict | None = None,
                  named=()) -> Path:
    """Write `summary_text` to `path` (atomically); returns `path`."""
    write_text(Path(path), summary_text(summary, units, columns, named))
    return Path(path)



def finite(value):
    """`value` for JSON: a float, or None where it is not finite."""
    value = float(value)
    return value if math.isfinite(value) else None


def csv_columns(folder: Path, files, units: dict) -> dict:
    """Each CSV file of `files` (in `folder`) → its columns (its header) → their units from
    `units` (None where unknown: tests/test_commands_summary.py fails on it)."""
    table = {}
    for name in files:
        if str(name).endswith(".csv") and (Path(folder) / name).exists():
            with open(Path(folder) / name) as f:
                header = f.readline().strip()
            table[str(name)] = {c: {**UNITS, **units}.get(c) for c in header.split(",") if c}
    return table


def counts_text(row) -> str:
    """Counts of points in the one vocabulary of gains and certify (console, files, maps):
    "9 points: 7 stable, 0 unstable, 2 saturated (not linearised)[, 1 failed]" from a row with
    `points`, `stable_points`, `unstable_points`, `saturated_points` and `failed_points`."""
    return (f"{row['points']} points: {row['stable_points']} stable, {row['unstable_points']} "
            f"unstable, {row['saturated_points']} saturated (not linearised)"
            + (f", {row['failed_points']} failed" if row["failed_points"] else ""))


#: Units of a simulation's summary (`SimulationResult.summary`), for simulate and print.
RESULT_UNITS = {"duration": "s", "num_steps": "", "peak_error": "m", "peak_error_xyz": "m",
                "peak_error_tracking": "m", "rms_error_tracking": "m",
                "steady_state_error": "m", "steady_state_error_xyz": "m",
                "min_tension": "N", "max_tension": "N", "min_applied_tension": "N",
                "max_applied_tension": "N", "num_slack_events": "", "status_counts": "",
                "event_counts": ""}


def result_columns(folder: Path, stem: str = "result") -> dict:
    """The units of the columns of a simulation's CSV files (`run.results.write_result`) in
    `folder`: time s, positions m, angles rad, tensions N."""
    units = {"t": "s", "x": "m", "y": "m", "z": "m", "x_d": "m", "y_d": "m", "z_d": "m",
             "roll": "rad", "pitch": "rad", "yaw": "rad", "allocation_status": "",
             "time": "s", "kind": "", "cable": "", "detail": "", "event": ""}
    names = [f"{stem}.csv", f"{stem}_events.csv", f"{stem}_slack_events.csv"]
    table = csv_columns(folder, names, units)
    for column in table.get(f"{stem}.csv", {}):
        if column.startswith("T_"):
            table[f"{stem}.csv"][column] = "N"
    return table
