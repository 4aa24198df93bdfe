"""The speed workloads (`c4drake bench`, issue "speed"): the compiled kernels and the whole jobs,
each against the numpy reference timed in the same run.

W10 times the hot model maths through its public functions — the twelve cables' elastic catenary
(warm), the catenary plant's time derivative (through Drake's callback), the forward kinematics
with sag (warm, as the estimator calls it) and the sagging equilibrium (warm) — in two fresh
interpreters, one with the compiled kernels and one with `C4DRAKE_JIT=0` (the numpy reference),
on the same inputs; it checks that both give the same answers.

W11 times whole commands as a user runs them, each in its own process: `simulate` of the realistic
loop, `print` of the house on the rigid and the realistic plant, the Monte-Carlo and the cascade's
certificate on two workers, and the first run on an empty compile cache. The numpy reference of
each runs a shorter piece of the same job (its per-simulated-second or per-item rate is what is
compared)."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from c4drake.bench.harness import SCENARIOS, Row, Target, Workload, peak_memory_mb
from c4drake.build import build_closed_loop, set_start_state
from c4drake.design import design_controller
from c4drake.model.geometry import C4Geometry
from c4drake.model.kinematics import sagging_forward_kinematics
from c4drake.model.ropes import ROPES
from c4drake.model.sagging import sagging_equilibrium
from c4drake.model.wrench import PAPER_MASS, required_wrench
from c4drake.scenario import load_scenario

#: W10's rows: (key, what one item is, target s, moonshot s).
KERNEL_ROWS = (("catenary", "12-cable catenary, warm (ElasticCatenary.solve)", 15e-6, 8e-6),
               ("plant", "catenary plant derivative (CalcTimeDerivatives)", 50e-6, 25e-6),
               ("fk_sag", "forward kinematics with sag, warm (sagging_forward_kinematics)",
                150e-6, 60e-6),
               ("equilibrium", "sagging_equilibrium, warm", 1e-3, 0.3e-3))


def _times(fn, items, warmup=5):
    for item in items[:warmup]:
        fn(item)
    out, times = [], []
    for item in items:
        t0 = time.perf_counter()
        out.append(fn(item))
        times.append(time.perf_counter() - t0)
    return out, times


def _kernel_child(quick, path):
    """Run in a fresh interpreter: time W10's four functions; their answers to `path` (npz);
    prints one JSON line of per-item times."""
    geometry = C4Geometry()
    rope = ROPES["steel_6x19_iwrc_8mm"].catenary()
    n = 24 if quick else 360
    theta = np.radians(np.arange(n))
    poses = np.stack([15 * np.cos(theta), 15 * np.sin(theta), np.full(n, 5.0)], axis=1)
    pulleys = geometry.anchor_points()
    starts = [geometry.attachment_points(p) for p in poses]
    lengths = [1.002 * geometry.cable_lengths(p) for p in poses]
    w = required_wrench(PAPER_MASS)
    times, answers = {}, {}
    last = [None]

    def catenary(k):
        last[0] = rope.solve(starts[k], pulleys, lengths[k], last[0])
        return last[0].force_on_start

    out, times["catenary"] = _times(catenary, list(range(n)))
    answers["catenary"] = np.array(out)

    previous = [None]

    def equilibrium(k):
        previous[0] = sagging_equilibrium(geometry, poses[k], rope, w, warm_start=previous[0])
        return previous[0].pulley_tensions

    out, times["equilibrium"] = _times(equilibrium, list(range(n)))
    answers["equilibrium"] = np.array(out)

    # the estimator's call: lengths of the sagging equilibrium along the circle at 100 Hz
    # (1.57 m/s: 16 mm apart), each solve warm from the last pose
    m = 20 if quick else 200
    angle = 2.0 * np.pi * np.arange(m) * 0.01 / 60.0
    track = np.stack([15 * np.cos(angle), 15 * np.sin(angle), np.full(m, 3.0)], axis=1)
    ells, warm = [], None
    for p in track:
        warm = sagging_equilibrium(geometry, p, rope, w, warm_start=warm)
        ells.append(warm.unstretched_lengths)
    guess = [track[0]]

    def fk(k):
        result = sagging_forward_kinematics(geometry, ells[k], rope, guess=guess[0], wrench=w)
        guess[0] = result
        return result.position

    out, times["fk_sag"] = _times(fk, list(range(m)), warmup=0)
    answers["fk_sag"] = np.array(out)

    scenario = load_scenario(SCENARIOS / "realistic_circle_z3.yaml", check_motion=False)
    loop = build_closed_loop(scenario, schedule=design_controller(scenario))
    from pydrake.systems.analysis import Simulator
    simulator = Simulator(loop.diagram)
    context = simulator.get_mutable_context()
    set_start_state(loop, scenario, context)
    simulator.Initialize()
    simulator.AdvanceTo(0.05)
    plant = loop.plant
    plant_context = plant.GetMyMutableContextFromRoot(context)
    x0 = plant_context.get_continuous_state_vector().CopyToVector()
    derivatives = plant.AllocateTimeDerivatives()
    k_items = 200 if quick else 2000
    states = [x0.copy() for _ in range(k_items)]
    for k, x in enumerate(states):
        x[:3] += 1e-5 * k * np.array([1.0, 0.5, -0.2])   # 10 µm steps, as an integrator's

    def derivative(k):
        plant_context.SetContinuousState(states[k])
        plant.CalcTimeDerivatives(plant_context, derivatives)
        return derivatives.CopyToVector()

    out, times["plant"] = _times(derivative, list(range(k_items)))
    answers["plant"] = np.array(out)
    np.savez(path, **answers)
    peak = peak_memory_mb()
    print(json.dumps({key: {"median": float(np.median(t)), "p95": float(np.percentile(t, 95)),
                            "total": float(np.sum(t)), "count": len(t), "peak_mb": peak}
                      for key, t in times.items()}))


def _child(code, env=None, timeout=None):
    """Run `code` in a fresh interpreter; (its last stdout line, wall time)."""
    start = time.perf_counter()
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          check=False, env={**os.environ, **(env or {})}, timeout=timeout)
    wall = time.perf_counter() - start
    if done.returncode != 0:
        raise RuntimeError(f"bench child failed ({done.returncode}):\n{done.stderr[-3000:]}")
    lines = done.stdout.strip().splitlines()
    return (lines[-1] if lines else ""), wall


def w10_kernels(quick=False) -> Workload:
    """W10: the compiled kernels against the numpy reference (C4DRAKE_JIT=0), each in a fresh
    interpreter on the same inputs."""
    workload = Workload("W10", "compiled kernels (each item one call, warm; numpy reference "
                               "C4DRAKE_JIT=0 in the same run)")
    reports, answers = {}, {}
    with tempfile.TemporaryDirectory() as folder:
        for mode, env in (("compiled", {"C4DRAKE_JIT": "1"}), ("numpy", {"C4DRAKE_JIT": "0"})):
            path = Path(folder) / f"{mode}.npz"
            code = ("from c4drake.bench.speed import _kernel_child; "
                    f"_kernel_child({bool(quick)}, {str(path)!r})")
            line, _ = _child(code, env)
            reports[mode] = json.loads(line)
            with np.load(path) as data:
                answers[mode] = {k: data[k] for k in data.files}
    for key, text, target, moonshot in KERNEL_ROWS:
        ours, ref = f"{text}: compiled", f"{text}: numpy reference"
        for variant, mode, baseline in ((ours, "compiled", False), (ref, "numpy", True)):
            r = reports[mode][key]
            workload.rows.append(Row(variant, "call", r["count"], r["median"], r["p95"],
                                     r["total"], r["peak_mb"], baseline=baseline))
        workload.compare(ours, [ref])
        difference = float(np.max(np.abs(answers["compiled"][key] - answers["numpy"][key])))
        workload.row(ours).notes = f"max |compiled − numpy| {difference:.2g}"
        workload.checks[key] = {"max_difference": difference}
        median = workload.row(ours).median
        workload.targets.append(Target(f"{text} ≤ {target * 1e6:g} µs (moonshot "
                                       f"{moonshot * 1e6:g} µs)", median <= target,
                                       f"{median * 1e6:.1f} µs"))
    workload.notes.append("differences: N (catenary forces, equilibrium tensions), m (FK "
                          "positions), derivative units (plant)")
    return workload


def _command(args, out, env=None, timeout=None):
    """`c4drake ARGS --out OUT` in its own process; (summary.json as dict or {}, wall s)."""
    code = f"import sys; from c4drake.cli import main; sys.exit(main({list(args) + ['--out', str(out)]!r}))"
    _, wall = _child(code, env, timeout)
    summary = Path(out) / "summary.json"
    return (json.loads(summary.read_text()) if summary.exists() else {}), wall


def _jobs(quick):
    """W11's jobs: (key, text, the command, the numpy reference's shorter command, "rtf" (real-time
    factor) or "wall" (whole wall time), target)."""
    circle = str(SCENARIOS / "realistic_circle_z3.yaml")
    house = str(SCENARIOS / "house.gcode")
    rigid, real = str(SCENARIOS / "house_print.yaml"), str(SCENARIOS / "house_print_realistic.yaml")
    slow = "{trajectory: !CircleTrajectory {center: [0, 0, 3], radius: 15, period: 600, ramp_time: 0.3}}"
    runs, points = (6, 8) if quick else (200, 50)
    return [
        ("simulate", "realistic_circle_z3, whole `c4drake simulate`",
         ["simulate", circle, "--no-plots", "--no-progress"] + (["--duration", "5"] if quick else []),
         ["simulate", circle, "--no-plots", "--no-progress", "--duration", "2" if quick else "5"],
         "rtf", 2.0),
        ("print_rigid", "house_print.yaml, whole `c4drake print`",
         ["print", rigid, house, "--no-plots", "--no-progress"]
         + (["--layers", "1"] if quick else []),
         ["print", rigid, house, "--no-plots", "--no-progress", "--layers", "1"],
         "rtf", 10.0),
        ("print_realistic", "house_print_realistic.yaml, whole `c4drake print`",
         ["print", real, house, "--no-plots", "--no-progress"]
         + (["--layers", "1"] if quick else []),
         ["print", real, house, "--no-plots", "--no-progress", "--layers", "1"],
         "rtf", 3.0),
        ("montecarlo", f"Monte-Carlo {runs} × 1 s, 2 workers",
         ["montecarlo", circle, "--runs", str(runs), "--duration", "1", "--workers", "2",
          "--set", slow, "--no-plots"],
         ["montecarlo", circle, "--runs", "4", "--duration", "1", "--workers", "2", "--set",
          slow, "--no-plots"],
         "wall", 180.0),
        ("certify", f"certify the cascade, paper layers, {points} points a layer, 2 workers",
         ["certify", circle, "--layers", "paper", "--points", str(points), "--workers", "2",
          "--no-plots"],
         ["certify", circle, "--layers", "0,3", "--points", "4", "--workers", "2",
          "--no-plots"],
         "wall", 180.0),
    ]


#: The first-run row's job (the realistic loop, whose kernels are the most).
FIRST_RUN = "realistic_circle_z3 2 s"


def _first_run(quick):
    """The first-run row's command (`--quick`: 0.2 s of it)."""
    return ["simulate", str(SCENARIOS / "realistic_circle_z3.yaml"), "--no-plots",
            "--no-progress", "--duration", "0.2" if quick else "2"]


def w11_jobs(quick=False) -> Workload:
    """W11: whole commands, compiled (compile cache warm) and the numpy reference on a shorter
    piece of the same job; and the first run on an empty compile cache."""
    workload = Workload("W11", "whole commands (own process each; compile cache warm unless "
                               "said; numpy reference C4DRAKE_JIT=0 on a shorter piece)")
    with tempfile.TemporaryDirectory() as folder:
        folder = Path(folder)
        for key, text, args, ref_args, kind, target in _jobs(quick):
            rates = {}
            for mode, run, env in (("compiled", args, {"C4DRAKE_JIT": "1"}),
                                   ("numpy", ref_args, {"C4DRAKE_JIT": "0"})):
                summary, wall = _command(run, folder / f"{key}_{mode}", env)
                simulated = _simulated(summary)
                items = _items(summary)
                if kind == "rtf":
                    per = wall / simulated if simulated else float("nan")
                    rates[mode] = per
                    notes = f"RTF {1.0 / per:.3g}, {simulated:.4g} s simulated, wall {wall:.1f} s"
                    workload.rows.append(Row(f"{text}: {mode}", "sim s", int(round(simulated)),
                                             per, per, wall, float("nan"),
                                             baseline=mode == "numpy", notes=notes))
                else:
                    per = wall / items if items else float("nan")
                    rates[mode] = per
                    workload.rows.append(Row(f"{text}: {mode}", "item", items, per, per, wall,
                                             float("nan"), baseline=mode == "numpy",
                                             notes=f"wall {wall:.1f} s for {items} items"))
                if mode == "compiled":
                    whole = wall
            workload.compare(f"{text}: compiled", [f"{text}: numpy"])
            if kind == "rtf":
                rtf = 1.0 / rates["compiled"]
                workload.targets.append(Target(f"{text} ≥ {target:g}× real time", rtf >= target,
                                               f"{rtf:.3g}×"))
            elif not quick:
                workload.targets.append(Target(f"{text} ≤ {target / 60:g} min", whole <= target,
                                               f"{whole:.0f} s"))
        args = _first_run(quick)
        walls = {}
        for mode, env in (("cached", {}), ("empty", {"NUMBA_CACHE_DIR": str(folder / "cache")})):
            _, walls[mode] = _command(args, folder / f"first_{mode}", env)
        _, walls["cached"] = _command(args, folder / "first_cached2", {})
        extra = walls["empty"] - walls["cached"]
        for mode in ("cached", "empty"):
            workload.rows.append(Row(f"first run, {FIRST_RUN}: compile cache {mode}",
                                     "run", 1, walls[mode], walls[mode], walls[mode],
                                     float("nan"), baseline=mode == "cached"))
        workload.compare(f"first run, {FIRST_RUN}: compile cache empty",
                         [f"first run, {FIRST_RUN}: compile cache cached"])
        workload.targets.append(Target("first run (compile included) ≤ 15 s more than cached",
                                       extra <= 15.0, f"+{extra:.1f} s"))
    if quick:
        workload.notes.append("--quick: short pieces of each job; its times say nothing about "
                              "the targets")
    workload.notes.append(f"load average (1 min) at the end {os.getloadavg()[0]:.2f} on "
                          f"{os.cpu_count()} cores")
    return workload


def _simulated(summary) -> float:
    for key in ("simulated_time", "duration"):
        value = summary.get(key)
        if isinstance(value, (int, float)):
            return float(value)
    return 0.0


def _items(summary) -> int:
    """Runs of a Monte-Carlo, points of a certificate (summary.json)."""
    overall = summary.get("overall")
    value = summary.get("runs", overall.get("points") if isinstance(overall, dict) else None)
    return int(value) if isinstance(value, (int, float)) else 0
