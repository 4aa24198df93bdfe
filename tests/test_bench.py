"""`c4drake bench --quick`: structure of the report and correctness of its comparisons.

Nothing here asserts a speed: the quick run only checks that every workload runs, that the
c4drake answers agree with the peers' and that the report (table and JSON) is complete.
"""

import argparse
import contextlib
import io
import json

import numpy as np
import pytest

from c4drake import bench
from c4drake.bench import peers, speed, workloads
from c4drake.commands import bench as command
from c4drake.errors import InputError
from c4drake.model.tensions import TensionQP

T_MAX = 10_000.0


#: The quick run's workloads: all but W11 (whole commands in their own processes, timed in
#: `test_w11_times_whole_commands_and_the_first_run` on a smaller job).
QUICK_RUN = tuple(w for w in bench.WORKLOADS if w != "W11")


@pytest.fixture(scope="module")
def quick_run(tmp_path_factory):
    """One `c4drake bench --quick --json FILE`: the printed table and the JSON report."""
    path = tmp_path_factory.mktemp("bench") / "bench.json"
    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        code = command.run(_parser().parse_args(["--quick", "--json", str(path), "--only",
                                                 ",".join(QUICK_RUN)]))
    assert code == 0
    return out.getvalue(), json.loads(path.read_text())


def _parser():
    parser = argparse.ArgumentParser()
    command.add_arguments(parser)
    return parser


def _workload(report, key):
    return next(w for w in report["workloads"] if w["key"] == key)


def test_report_has_every_workload_and_the_machine(quick_run):
    text, report = quick_run
    assert report["quick"] is True
    assert [w["key"] for w in report["workloads"]] == list(QUICK_RUN)
    machine = report["machine"]
    for field in ("cpu", "cores", "memory_gb", "python", "numpy", "drake", "OPENBLAS_CORETYPE"):
        assert field in machine
    assert machine["cores"] >= 1 and machine["memory_gb"] > 0
    assert machine["cpu"] in text and "drake" in text
    for w in report["workloads"]:
        if w["skipped"]:
            assert w["skipped"] in text
            continue
        assert w["rows"], w["key"]
        for row in w["rows"]:
            assert row["variant"] in text
            assert 0 < row["median"] <= row["p95"] * (1 + 1e-12) or row["count"] == 1
            assert row["count"] >= 1 and row["total"] > 0 and row["peak_memory_mb"] > 0
            for ratio in row["ratios"].values():
                assert np.isfinite(ratio) and ratio > 0


def test_w3_pool_linearizer_and_closed_loop_poles_agree(quick_run):
    checks = _workload(quick_run[1], "W3")["checks"]
    assert checks["pool_vs_single_max_pole_difference"] <= 1e-9
    assert checks["linearizer_vs_closed_loop_poles_max_pole_difference"] <= 1e-9


def test_w1_allocator_agrees_with_quadprog_on_every_set(quick_run):
    pytest.importorskip("quadprog", reason="the bench extra is not installed")
    w1 = _workload(quick_run[1], "W1")
    checks = {k: v for k, v in w1["checks"].items() if k.endswith(": quadprog")}
    assert len(checks) == 3
    for check in checks.values():
        assert check["max_tension_difference"] <= 1e-6 * T_MAX
    ours = [r for r in w1["rows"] if "c4drake" in r["variant"]]
    assert len(ours) == 3 and all(len(r["ratios"]) == 3 for r in ours)


def test_quadprog_formulation_matches_tension_qp(rng):
    """The peer solves the same QP: an independent check on random feasible problems."""
    pytest.importorskip("quadprog", reason="the bench extra is not installed")
    *_, (name, t_min, Js, ws, warm) = workloads.allocation_sets(quick=True)
    peer, qp = peers.QuadprogAllocation(50.0, T_MAX), TensionQP(50.0, T_MAX)
    for J, w in list(zip(Js, ws))[:20]:
        T = peer(J, w)
        np.testing.assert_allclose(J @ T, w, atol=1e-8)
        assert T.min() >= 50.0 - 1e-8 and T.max() <= T_MAX + 1e-8
        np.testing.assert_allclose(T, qp.solve(J, w).tensions, atol=1e-6)


def test_w2_both_integrations_reach_the_same_state(quick_run):
    pytest.importorskip("scipy", reason="the bench extra is not installed")
    w2 = _workload(quick_run[1], "W2")
    for label in ("continuous", "sampled 1 kHz"):
        gap = w2["checks"][f"{label}: scipy solve_ivp (RK23)"]["final_position_gap_m"]
        assert gap < 1e-3, label  # same equations, same tolerance: the lap ends at one point
        assert w2["checks"][f"{label}: c4drake Diagram + Simulator"]["realtime_factor"] > 0


def test_closed_loop_ode_matches_the_diagram_derivatives():
    """The scipy baseline's right-hand side is the Diagram's ẋ at the same state and time."""
    from c4drake.build import build_closed_loop

    scenario = workloads._circle_scenario(0.0, 1.0)
    loop = build_closed_loop(scenario)
    context = loop.diagram.CreateDefaultContext()
    plant_context = loop.plant.GetMyMutableContextFromRoot(context)
    x = np.array([15.2, 0.3, 3.1, 0.01, -0.02, 0.005, 0.1, 1.5, -0.05, 0.01, 0.0, -0.02])
    context.SetTime(2.0)
    plant_context.get_mutable_continuous_state_vector().SetFromVector(x)
    expected = loop.plant.EvalTimeDerivatives(plant_context).CopyToVector()
    np.testing.assert_allclose(peers.ClosedLoopODE(scenario)(2.0, x), expected, rtol=1e-9,
                               atol=1e-9)


def test_w4_verdicts_agree_with_highs(quick_run):
    pytest.importorskip("scipy", reason="the bench extra is not installed")
    w4 = _workload(quick_run[1], "W4")
    check = w4["checks"]["scipy linprog (HiGHS)"]
    assert check["verdict_disagreements_clear"] == 0
    assert check["max_margin_difference"] <= 1e-6 * T_MAX
    assert w4["checks"]["batch_equals_loop"]
    assert 0.0 < w4["checks"]["feasible_fraction"] < 1.0  # the set has both kinds of pose


def test_w5_child_reports_its_peak_memory(quick_run):
    w5 = _workload(quick_run[1], "W5")
    assert w5["checks"]["simulated_s"] == pytest.approx(10.0, abs=0.05)
    assert 50.0 < w5["checks"]["peak_rss_mb"] < 24_000.0
    assert w5["checks"]["num_layers"] >= 20  # a build of about an hour


def test_w9_simulates_the_house_print(quick_run):
    w9 = _workload(quick_run[1], "W9")
    assert w9["checks"]["rigid"]["simulated_s"] == pytest.approx(10.0, abs=0.05)
    assert w9["checks"]["realistic"]["simulated_s"] == pytest.approx(2.0, abs=0.05)
    assert not w9["checks"]["realistic"]["partial"]
    baseline, rigid, realistic = w9["rows"]
    assert baseline["baseline"] and baseline["variant"].startswith("baseline: W2's sampled")
    assert rigid["count"] == 10 and realistic["count"] == 2
    assert baseline["count"] == 4                     # 2 s of the circle, before and after
    for row, key in ((rigid, "rigid"), (realistic, "realistic")):
        assert row["median"] > 0.0
        assert row["ratios"][baseline["variant"]] == pytest.approx(
            row["median"] / baseline["median"])
        checks = w9["checks"][key]
        assert checks["cpu_ratio"] == pytest.approx(
            checks["cpu_per_simulated_s"] / w9["checks"]["baseline"]["cpu_per_simulated_s"])
    assert [t["text"][:24] for t in w9["targets"]] == ["rigid plant at 1 kHz: ≥ ",
                                                       "realistic plant at 1 kHz"]


def test_wall_build_lasts_about_an_hour():
    scenario = workloads.wall_build(3600.0)
    per_layer = scenario.simulation_duration() / scenario.trajectory.num_layers
    assert abs(scenario.simulation_duration() - 3600.0) <= per_layer


def test_unknown_workload_is_an_input_error():
    with pytest.raises(InputError, match="W99"):
        bench.run(quick=True, workloads=("W99",))


def test_command_rejects_a_bad_only():
    with pytest.raises(InputError, match="--only"):
        command.run(_parser().parse_args(["--quick", "--only", "W1,X"]))


def test_w6_has_a_row_per_tension_method_against_quadprog(quick_run):
    """A row per registered method (p_norm as p = 1, 2, 4), each with its ratio to quadprog on
    the same poses; the qp method's tensions are quadprog's to 1e-6 t_max; the bounded methods
    keep every tension within [10, 10 000] N and every method balances w to 1e-6 N."""
    pytest.importorskip("quadprog", reason="the bench extra is not installed")
    from c4drake.paper.statics_report import method_variants

    w6 = _workload(quick_run[1], "W6")
    labels = [label for label, _ in method_variants(null_vector=100.0)]
    rows = {r["variant"]: r for r in w6["rows"]}
    assert list(rows) == ["quadprog, bounded QP"] + labels
    assert rows["quadprog, bounded QP"]["baseline"]
    for label in labels:
        assert set(rows[label]["ratios"]) == {"quadprog, bounded QP"}
        assert rows[label]["count"] == 36 and w6["checks"][label]["max_residual"] < 1e-6
    assert w6["checks"]["qp vs quadprog"]["max_tension_difference"] <= 1e-6 * T_MAX
    for label in ("qp", "min_max", "max_margin", "dykstra", "analytic_centre"):
        assert w6["checks"][label]["within_bounds"] == 36


def test_w7_catenary_agrees_with_fsolve_and_every_equilibrium_holds(quick_run):
    w7 = _workload(quick_run[1], "W7")
    peer = "scipy fsolve per cable, 12 cables (warm)"
    check = w7["checks"][peer]
    assert check["max_force_difference"] <= check["tolerance"]
    row = next(r for r in w7["rows"] if r["variant"] == "c4drake sagging_equilibrium (warm)")
    assert row["notes"].startswith("24/24 ok")


def test_w8_forward_kinematics_agrees_with_scipy(quick_run):
    w8 = _workload(quick_run[1], "W8")
    assert w8["checks"]["all_ok"] and w8["checks"]["max_position_error"] < 1e-9
    peer = w8["checks"].get("scipy least_squares (LM), warm")
    if peer is not None:
        assert peer["max_position_difference"] < 1e-9


def test_the_scenarios_are_package_data_equal_to_diagrams():
    """The bench reads its scenarios beside its code (so that it runs installed, without the
    checkout's diagrams/), declared as package data; they are the shipped files, byte for byte."""
    import re
    import tomllib
    from pathlib import Path

    root = Path(__file__).resolve().parent.parent
    files = sorted(p.name for p in bench.SCENARIOS.iterdir())
    used = sorted(set(re.findall(r'"(\w+\.(?:yaml|gcode))"', Path(workloads.__file__).read_text()
                                 + Path(speed.__file__).read_text())))
    assert set(used) <= set(files)
    assert all((bench.SCENARIOS / n).read_bytes() == (root / "diagrams" / n).read_bytes()
               for n in files)
    declared = tomllib.loads((root / "pyproject.toml").read_text())["tool"]["setuptools"][
        "package-data"]["c4drake.bench"]
    assert all(any(Path(n).match(Path(g).name) for g in declared) for n in files)


def test_w10_compiled_kernels_agree_with_the_numpy_reference(quick_run):
    w10 = _workload(quick_run[1], "W10")
    variants = [r["variant"] for r in w10["rows"]]
    for key, text, *_ in speed.KERNEL_ROWS:
        assert f"{text}: compiled" in variants and f"{text}: numpy reference" in variants
    # forces and tensions (N) to 1e-6, positions (m) to 1e-9, derivatives to 1e-6
    tolerances = {"catenary": 1e-6, "equilibrium": 1e-6, "fk_sag": 1e-9, "plant": 1e-6}
    for key, tolerance in tolerances.items():
        assert w10["checks"][key]["max_difference"] <= tolerance, key


def test_w11_times_whole_commands_and_the_first_run(monkeypatch):
    """W11's plumbing on a small job (the paper's circle, 1 s): a row per mode with the
    simulated time read from summary.json, the ratio, the target and the first-run rows."""
    circle = str(speed.SCENARIOS / "paper_circle.yaml")
    short = ["simulate", circle, "--no-plots", "--no-progress", "--duration", "1"]
    monkeypatch.setattr(speed, "_jobs", lambda quick: [
        ("simulate", "paper_circle", short, short, "rtf", 2.0)])
    monkeypatch.setattr(speed, "_first_run", lambda quick: short)
    w11 = speed.w11_jobs(quick=True)
    rows = {r.variant: r for r in w11.rows}
    for mode in ("compiled", "numpy"):
        row = rows[f"paper_circle: {mode}"]
        assert row.count == 1 and row.median == row.total > 0.0   # wall s per simulated s
    assert set(rows["paper_circle: compiled"].ratios) == {"paper_circle: numpy"}
    assert w11.targets[0].text == "paper_circle ≥ 2× real time"
    assert w11.targets[-1].text.startswith("first run")
    assert {f"first run, {speed.FIRST_RUN}: compile cache {m}"
            for m in ("cached", "empty")} <= set(rows)
