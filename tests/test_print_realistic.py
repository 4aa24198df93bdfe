"""`c4drake print` on the realistic plant: elastic cables on winches under the gain-scheduled LQR
(`diagrams/house_print_realistic.yaml`, sampled at 1 kHz) and quasi-static elastic catenaries
with the sagging allocator, each on a short toolpath with the nozzle's reaction and the hose."""

import json
from pathlib import Path

import numpy as np
import pytest

from c4drake import cli
from c4drake.scenario import load_scenario

DIAGRAMS = Path(__file__).resolve().parent.parent / "diagrams"
REALISTIC = DIAGRAMS / "house_print_realistic.yaml"
#: One layer: an open 1 m × 0.5 m outline, a travel, a 0.5 m inner wall (as test_print_command).
SMALL = ("G21\nG90\nM83\nG0 X-400 Y-250 Z50\nG1 X500 E1350 F15000\nG1 Y250 E750\n"
         "G1 X-500 E1500\nG1 Y-250 E750\nG0 X0 Y-220\nG1 Y220 E660\n")
#: One 0.6 m line.
LINE = "G21\nG90\nM83\nG0 X-300 Y0 Z50\nG1 X300 E900 F15000\n"


def _print(tmp_path, toolpath, scenario, overrides=None):
    path = tmp_path / "toolpath.gcode"
    path.write_text(toolpath)
    out = tmp_path / "out"
    args = ["print", str(scenario), str(path), "--out", str(out), "--rate", "20",
            "--no-progress"]
    status = cli.main(args + (["--set", overrides] if overrides else []))
    report = json.loads((out / "report.json").read_text())
    return status, report, np.load(out / "result.npz")


def test_the_shipped_scenario_is_the_elastic_plant_under_the_lqr():
    scenario = load_scenario(REALISTIC, check_motion=False)
    assert scenario.plant.model == "elastic"
    assert scenario.controller.kind == "lqr_scheduled"
    assert scenario.controller.period == 0.001
    assert scenario.printing.travel_acceleration == 2.0


@pytest.fixture(scope="module")
def elastic(tmp_path_factory):
    return _print(tmp_path_factory.mktemp("elastic"), SMALL, REALISTIC)


def test_the_print_runs_on_elastic_cables(elastic):
    status, report, result = elastic
    assert status == 0 and report["simulated"] and not report["partial"]
    (layer,) = report["layers"]
    # Measured 2.6 mm RMS, 10.4 mm peak (after the travel, the pitch it excites times the
    # 0.8 m nozzle); the hose (200 N) and the reaction (150 N) are unknown to the LQR.
    assert 1e-3 < layer["rms_nozzle_error"] < 4e-3
    assert layer["peak_nozzle_error"] < 15e-3
    assert 100.0 - 1e-6 <= layer["min_tension"] and layer["peak_tension"] <= 10_000.0 + 1e-6
    assert result["t"][-1] == pytest.approx(report["print_time"], abs=0.06)
    # The elastic cables carry what the winches wind: applied tensions differ from the commands.
    applied, commanded = result["applied_tensions"], result["tensions"]
    assert np.abs(applied - commanded).max() > 1.0
    assert applied.min() > 0.0                          # no cable went slack


def test_the_print_runs_on_sagging_cables(tmp_path):
    # Quasi-static elastic catenaries with the sagging allocator at 20 Hz and computed torque at
    # ω_n = 5 rad/s (stable on this plant up to about 7 rad/s); the clearance of the catenaries.
    status, report, result = _print(
        tmp_path, LINE, REALISTIC,
        "{plant: {model: catenary}, controller: {kind: computed_torque, omega_n: 5.0, "
        "period: 0.05}, allocator: {cables: catenary}, printing: {sag: true}}")
    assert status == 0 and report["simulated"] and not report["partial"]
    (layer,) = report["layers"]
    # The unknown 200 N hose less the 150 N reaction at this gain: ΔF / (m ω_n²) = 19.6 mm
    # steady, the orientation's share on the 0.8 m nozzle on top.
    assert 0.01 < layer["rms_nozzle_error"] < 0.06
    assert layer["peak_nozzle_error"] < 0.15
    assert result["applied_tensions"].min() > 0.0
