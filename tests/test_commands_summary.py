"""Issue 29, item 2: every command writes summary.json with a `units` map giving each of its
keys' unit, the units of its CSV files' columns (`columns`), and its files relative to --out
— each command run once at a small size."""

import json
from pathlib import Path

import pytest

from c4drake import cli

DIAGRAMS = Path(__file__).resolve().parent.parent / "diagrams"
#: The cascade on elastic cables, true state, a slow circle (as tests/test_monte_carlo.py).
SHORT = ("{plant: {model: elastic}, estimator: {source: true_state}, allocator: {t_min: 100}, "
         "controller: {cascade: {setpoint_spacing: 0.01}}, trajectory: !CircleTrajectory "
         "{center: [0.0, 0.0, 3.0], radius: 15.0, period: 600.0, ramp_time: 0.2}}")
SMALL_GCODE = ("G21\nG90\nM83\nG0 X-400 Y-250 Z50\nG1 X500 E1350 F15000\nG1 Y250 E750\n"
               "G0 X0 Y-220\nG1 Y220 E660\n")

#: Each command at a small size: its arguments (the scenario paths relative to diagrams/).
RUNS = {
    "simulate": ["paper_circle.yaml", "--duration", "0.2", "--no-plots"],
    "diagram": ["paper_circle.yaml", "--format", "dot"],
    "statics": ["robots/cogiro.yaml", "--step", "60"],
    "workspace": ["paper_circle.yaml", "--n", "3", "--z", "5", "--azimuth", "0", "--heights",
                  "3", "--xy", "0,0", "--outline-samples", "5", "--no-plots"],
    "linearize": ["paper_circle.yaml", "--at", "0", "0", "5"],
    "gains": ["paper_circle.yaml", "--grid", "1", "1", "--omega-n", "10", "--workers", "1",
              "--no-plots"],
    "bench": ["--quick", "--only", "W8"],
    "print": ["house_print.yaml", "GCODE", "--no-simulate"],
    "certify": ["paper_circle_ramp_in.yaml", "--set", "{controller: {period: 0.01, omega_n: 10}}",
                "--points", "1", "--workers", "1", "--no-plots"],
    "montecarlo": ["realistic_circle_z3.yaml", "--set", SHORT, "--duration", "0.3", "--runs",
                   "1", "--workers", "1", "--no-plots"],
    "compare": ["realistic_circle_z3.yaml", "--controllers", "cascade", "--plants", "elastic",
                "--duration", "0.3", "--workers", "1", "--no-plots"],
}


def _arguments(name, tmp_path):
    args = []
    for a in RUNS[name]:
        if a == "GCODE":
            path = tmp_path / "small.gcode"
            path.write_text(SMALL_GCODE)
            a = str(path)
        elif a.endswith(".yaml"):
            a = str(DIAGRAMS / a)
        args.append(a)
    return [name] + args + (["--no-progress"] if name not in ("diagram", "linearize") else [])


def test_every_command_is_run():
    assert sorted(RUNS) == sorted(cli.COMMANDS)


@pytest.mark.parametrize("name", sorted(RUNS))
def test_summary_json_has_units_and_relative_files(name, tmp_path):
    out = tmp_path / "out"
    assert cli.main(_arguments(name, tmp_path) + ["--out", str(out)]) == 0
    summary = json.loads((out / "summary.json").read_text())
    units = summary["units"]
    assert units, name
    missing = [k for k, unit in units.items() if unit is None]
    assert not missing, f"{name}: no unit for {missing}"
    assert set(summary) <= set(units)
    for file in summary["files"]:
        assert not Path(file).is_absolute() and ".." not in Path(file).parts, file
        assert (out / file).is_file(), file
    assert "summary.json" in summary["files"]
    for file in (f for f in summary["files"] if f.endswith(".csv")):
        header = (out / file).read_text().splitlines()[0].split(",")
        columns = summary["columns"][file]
        assert list(columns) == header, file
        unknown = [c for c, unit in columns.items() if unit is None]
        assert not unknown, f"{name}: {file}: no unit for {unknown}"
