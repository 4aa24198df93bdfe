"""Benchmarks of c4drake against peers measured in the same run (`c4drake bench`).

Each workload is a function `w<k>_<name>(quick) -> Workload`; `run` calls them in turn and
`format_report` prints the table. Times are wall-clock (`time.perf_counter`) per item — one QP,
one pose, one linearisation point, one simulated second — as median and 95th percentile; each
c4drake row carries its ratio (c4drake median ÷ baseline median, < 1 means c4drake is faster)
to every baseline of its workload. Peak memory is the peak resident set size (Linux VmHWM,
reset through /proc/self/clear_refs before each variant, so each variant's own peak), or of
the child process for W5.

W6 times every registered tension method (`c4drake.model.tensions.METHODS`) along the circle against
quadprog solving the bounded QP on the same poses. W7 times the twelve cables' elastic catenary
against scipy's fsolve per cable, and the sagging equilibrium against the massless QP it replaces.

Peers: `quadprog` (Goldfarb–Idnani) and `scipy` (solve_ivp, linprog/HiGHS) come with the
`bench` extra; a variant whose peer is missing is reported as skipped, never as zero.

One run's results, and what limits each workload against its target: `c4drake/BENCHMARK.md`.
"""

from __future__ import annotations

import concurrent.futures
import dataclasses
import json
import math
import multiprocessing
import os
import subprocess
import sys
import time
import warnings

import numpy as np

from c4drake.bench.harness import (SCENARIOS, WORKLOADS, Row, Target, Workload, _as_dict, _CpuClock,
                                   _have, _measure, _missing, _pool_ceiling, _reset_peak_memory,
                                   _row, _SEED, machine_info, peak_memory_mb)
from c4drake.bench.speed import w10_kernels, w11_jobs
from c4drake.bench.peers import (QuadprogAllocation, _highs_margin, _irvine_residual,
                                 _osqp_built_once, _program_per_call, _scipy_forward_kinematics,
                                 _scipy_lap)
from c4drake.build import build_closed_loop
from c4drake.design import design_controller
from c4drake.errors import InputError
from c4drake.model.catenary import initial_guess
from c4drake.model.feasibility import DEFAULT_MARGIN_CAP, FeasibilityLP
from c4drake.model.geometry import C4Geometry
from c4drake.model.kinematics import forward_kinematics
from c4drake.model.ropes import ROPES
from c4drake.model.sagging import sagging_equilibrium
from c4drake.model.tensions import TensionQP, min_uniform_null_vector
from c4drake.model.wrench import PAPER_MASS, required_wrench
from c4drake.paper.statics_report import circle_poses, method_variants
from c4drake.printing.gcode import read_gcode
from c4drake.printing.planning import plan_print
from c4drake.run.print_simulation import segment_scenario, simulate_print
from c4drake.scenario import load_scenario
from c4drake.run.simulation import simulate
from c4drake.studies.linearization import ClosedLoopLinearizer, closed_loop_poles
from c4drake.studies.workspace import tension_margins


def _random_rotation(rng, max_angle=0.3):
    """Rotation by at most `max_angle` rad about a random axis (Rodrigues' formula)."""
    axis = rng.normal(size=3)
    axis /= np.linalg.norm(axis)
    K = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
    angle = rng.uniform(-max_angle, max_angle)
    return np.eye(3) + np.sin(angle) * K + (1 - np.cos(angle)) * K @ K


def allocation_sets(quick=False, t_max=10_000.0):
    """The W1 QP sequences: [(name, t_min, Js, ws, warm start)].

    The paper's circle (tension study, section 2.2: centre (0, 0, 5), R = 15 m, lower pulleys at
    h = 3 m, the 1000 N end-effector) in 0.1° steps with t_min = 0 and t_min = 100 N, solved in
    order with the previous active set (as the allocator does); and random poses (rotation up
    to 0.3 rad) with wrenches w = J T_rand, T_rand uniform in [0, 3000] N — feasible by
    construction, no correlation between items, solved cold.
    """

    geometry = C4Geometry()
    theta = np.deg2rad(np.arange(0.0, 360.0, 3.0 if quick else 0.1))
    circle = np.column_stack([15 * np.cos(theta), 15 * np.sin(theta), np.full_like(theta, 5.0)])
    Js = list(geometry.jacobians(circle))
    w = required_wrench(PAPER_MASS)
    rng = np.random.default_rng(_SEED)
    random_J, random_w = [], []
    for _ in range(100 if quick else 2000):
        p = np.array([rng.uniform(-20, 20), rng.uniform(-20, 20), rng.uniform(4.0, 45.0)])
        J = geometry.jacobian(p, _random_rotation(rng))
        random_J.append(J)
        random_w.append(J @ rng.uniform(0.0, 3000.0, geometry.num_cables))
    return [("circle, t_min = 0", 0.0, Js, [w] * len(Js), True),
            ("circle, t_min = 100 N", 100.0, Js, [w] * len(Js), True),
            ("random wrenches and poses", 0.0, random_J, random_w, False)]


W1_BASELINES = ("quadprog", "MathematicalProgram + Solve() per call", "OSQP, program built once")


def w1_allocation(quick=False) -> Workload:
    """W1: the same QP sequences solved by c4drake's TensionQP and by three peers."""

    t_max = 10_000.0
    workload = Workload("W1", "allocation (one QP per item)")
    have_quadprog = _have("quadprog")
    for name, t_min, Js, ws, warm in allocation_sets(quick, t_max):
        qp = TensionQP(t_min, t_max)
        previous = [None]

        def allocate(k, qp=qp, warm=warm, previous=previous, Js=Js, ws=ws):
            result = qp.solve(Js[k], ws[k], previous[0] if warm else None)
            previous[0] = result.active_set
            return result.tensions

        items = range(len(Js))
        ours = f"{name}: c4drake TensionQP ({'warm' if warm else 'cold'})"
        T = np.array(_measure(workload, ours, "QP", allocate, items, warmup=0))
        peers = [("quadprog", QuadprogAllocation(t_min, t_max) if have_quadprog else None),
                 ("MathematicalProgram + Solve() per call", _program_per_call(t_min, t_max)),
                 ("OSQP, program built once", _osqp_built_once(t_min, t_max))]
        for peer, solve in peers:
            variant = f"{name}: {peer}"
            if solve is None:
                _missing(workload, variant, "quadprog")
                continue
            T_peer = np.array(_measure(workload, variant, "QP",
                                       lambda k, solve=solve: solve(Js[k], ws[k]), items,
                                       baseline=True, warmup=0))
            diff = float(np.nanmax(np.abs(T - T_peer))) if np.all(np.isfinite(T_peer)) \
                else math.inf
            workload.row(variant).notes = f"max |T − T_c4drake| {diff:.2g} N"
            workload.checks[variant] = {"max_tension_difference": diff,
                                        "tolerance": 1e-6 * t_max}
        residual = max(float(np.linalg.norm(J @ t - w)) for J, t, w in zip(Js, T, ws))
        workload.row(ours).notes = f"max ‖J T − w‖ {residual:.2g} N"
        workload.compare(ours, [f"{name}: {p}" for p in W1_BASELINES])
        mine = workload.row(ours)
        for peer, bound, text in (("quadprog", 1.0, "≤ 1.0 × quadprog"),
                                  ("MathematicalProgram + Solve() per call", 0.1,
                                   "≥ 10× faster than a program per call")):
            ratio = mine.ratios.get(f"{name}: {peer}")
            if ratio is not None:
                workload.targets.append(Target(f"{name}: {text}", ratio <= bound,
                                               f"ratio {ratio:.2f}"))
        check = workload.checks.get(f"{name}: quadprog")
        if check is not None:
            workload.targets.append(Target(
                f"{name}: tensions = quadprog's within 1e-6 · t_max",
                check["max_tension_difference"] <= check["tolerance"],
                f"max difference {check['max_tension_difference']:.2g} N"))
    return workload


def _circle_scenario(period, duration):
    import copy


    scenario = load_scenario(SCENARIOS / "paper_circle.yaml")
    controller = copy.copy(scenario.controller)
    controller.period = period
    scenario = dataclasses.replace(scenario, controller=controller, duration=duration)
    scenario.validate()
    return scenario


def _drake_lap(scenario, chunk=1.0):
    """Simulate the closed-loop Diagram (as `c4drake.run.simulation.simulate` does), timing each
    `chunk` of simulated time. Returns (per-chunk seconds, total, steps, derivative
    evaluations, final state)."""
    from pydrake.systems.analysis import ApplySimulatorConfig, Simulator


    loop = build_closed_loop(scenario, schedule=design_controller(scenario))
    simulator = Simulator(loop.diagram)
    ApplySimulatorConfig(scenario.simulator, simulator)
    context = simulator.get_mutable_context()
    plant_context = loop.plant.GetMyMutableContextFromRoot(context)
    loop.plant.SetState(plant_context, scenario.start_position())
    t0 = scenario.simulator.start_time
    ends = t0 + np.arange(chunk, scenario.simulation_duration() + 1e-9, chunk)
    times = np.empty(len(ends))
    start = time.perf_counter()
    simulator.Initialize()
    for k, end in enumerate(ends):
        t_start = time.perf_counter()
        simulator.AdvanceTo(end)
        times[k] = time.perf_counter() - t_start
    total = time.perf_counter() - start
    x = plant_context.get_continuous_state_vector().CopyToVector()
    return (times, total, simulator.get_num_steps_taken(),
            simulator.get_integrator().get_num_derivative_evaluations(), x)


def w2_simulation(quick=False) -> Workload:
    """W2: one lap of diagrams/paper_circle.yaml, continuous and sampled at 1 kHz."""
    duration = 1.0 if quick else 60.0
    workload = Workload("W2", f"simulation ({duration:g} s of paper_circle.yaml, item = one "
                              "simulated second)")
    have_scipy = _have("scipy")
    for label, period, target in (("continuous", 0.0, 100.0), ("sampled 1 kHz", 0.001, 20.0)):
        scenario = _circle_scenario(period, duration)
        ours = f"{label}: c4drake Diagram + Simulator"
        _reset_peak_memory()
        times, total, steps, evaluations, x_drake = _drake_lap(scenario)
        p_end = scenario.trajectory.evaluate(scenario.simulation_duration())[0]
        error = float(np.linalg.norm(x_drake[:3] - p_end))
        workload.rows.append(_row(ours, "sim s", times, total,
                                  notes=f"RTF {duration / total:.3g}, {steps} steps, "
                                        f"{evaluations} derivative evaluations, end tracking "
                                        f"error {error:.2g} m"))
        peer = f"{label}: scipy solve_ivp (RK23)"
        if have_scipy:
            _reset_peak_memory()
            times, total_s, steps, evaluations, x_scipy = _scipy_lap(scenario)
            gap = float(np.linalg.norm(x_scipy[:3] - x_drake[:3]))
            error_s = float(np.linalg.norm(x_scipy[:3] - p_end))
            workload.rows.append(_row(peer, "sim s", times, total_s, baseline=True,
                                      notes=f"RTF {duration / total_s:.3g}, {steps} steps, "
                                            f"{evaluations} evaluations, end tracking error "
                                            f"{error_s:.2g} m ({gap:.2g} m from Drake's)"))
            workload.checks[peer] = {"final_position_gap_m": gap,
                                     "end_tracking_error_m": error_s}
            peers = [peer]
            if period == 0.0:  # and at the tolerance that matches Drake's end error
                matched = f"{label}: scipy solve_ivp (RK23), tolerance ÷ 10"
                times, total_m, steps, evaluations, x_matched = _scipy_lap(scenario,
                                                                           tolerance_scale=0.1)
                error_m = float(np.linalg.norm(x_matched[:3] - p_end))
                workload.rows.append(_row(matched, "sim s", times, total_m, baseline=True,
                                          notes=f"RTF {duration / total_m:.3g}, {steps} steps, "
                                                f"{evaluations} evaluations, end tracking "
                                                f"error {error_m:.2g} m"))
                workload.checks[matched] = {"end_tracking_error_m": error_m}
                peers.append(matched)
            workload.compare(ours, peers)
        else:
            _missing(workload, peer, "scipy")
        rtf = duration / total
        workload.checks[ours] = {"realtime_factor": rtf, "final_state": x_drake.tolist(),
                                 "end_tracking_error_m": error}
        workload.targets.append(Target(f"{label}: ≥ {target:g}× real time", rtf >= target,
                                       f"{rtf:.3g}× ({rtf / target:.2g} of the target)"))
        ratio = workload.row(ours).ratios.get(peer)
        if ratio is not None:
            workload.targets.append(Target(f"{label}: faster than scipy", ratio < 1.0,
                                           f"ratio {ratio:.2f}"))
    workload.notes.append("scipy side: the same controller, allocator (TensionAllocator."
                          "allocate, QP warm-started) and rigid plant per evaluation, "
                          "rtol = atol = simulator.accuracy, max_step = simulator.max_step_size; "
                          "Drake's error control bounds the absolute max-norm of the step's "
                          "error estimate, scipy's its RMS relative to atol + rtol |x| (looser at "
                          "|p| = 15 m): compare the end tracking errors (exact solution: 0); "
                          "'tolerance ÷ 10' is scipy at about Drake's end error")
    return workload


_LINEARIZER = None


def _poles_init(path):
    """Per process: the scenario's `ClosedLoopLinearizer` (its diagram built once)."""
    global _LINEARIZER
    _LINEARIZER = ClosedLoopLinearizer(load_scenario(path))


def _poles_at(position):
    return _LINEARIZER.poles(position)


def _worker_ready(_):
    """A pool worker's pid, after a pause long enough that each idle worker takes one task."""
    time.sleep(0.05)
    return os.getpid()


def _poles_rebuilt(scenario):
    """`closed_loop_poles`: the diagram built and converted to AutoDiffXd for every point."""
    return lambda position: closed_loop_poles(scenario, position)


def linearisation_points(quick=False):
    """Workspace points around the paper's controller circle (z = 3 m, R ≤ 18 m), seeded."""
    rng = np.random.default_rng(_SEED)
    n = 20 if quick else 1000
    r, a = 18.0 * np.sqrt(rng.uniform(0, 1, n)), rng.uniform(0, 2 * np.pi, n)
    return np.column_stack([r * np.cos(a), r * np.sin(a), rng.uniform(2.0, 10.0, n)])


def w3_linearisation(quick=False) -> Workload:
    """W3: closed-loop poles at workspace points with `c4drake.studies.linearization.ClosedLoopLinearizer`,
    on one process and on a process pool over all cores; baseline `closed_loop_poles`, which
    builds the diagram for every point."""
    workload = Workload("W3", "linearisation (closed-loop poles, item = one point)")
    path = str(SCENARIOS / "paper_circle.yaml")
    points = linearisation_points(quick)
    _poles_init(path)
    single = _measure(workload, "ClosedLoopLinearizer, one process", "point", _poles_at, points,
                      warmup=2)
    _reset_peak_memory()
    few = points[:max(10, len(points) // 10)]
    rebuilt = _measure(workload, "closed_loop_poles (diagram per point), one process", "point",
                       _poles_rebuilt(_LINEARIZER.scenario), few, baseline=True, warmup=2)
    workload.row("closed_loop_poles (diagram per point), one process").notes = (
        f"first {len(few)} points only")
    workload.compare("ClosedLoopLinearizer, one process",
                     ["closed_loop_poles (diagram per point), one process"])
    same = max(float(np.max(np.abs(np.sort_complex(a) - np.sort_complex(b))))
               for a, b in zip(single, rebuilt))
    workload.checks["linearizer_vs_closed_loop_poles_max_pole_difference"] = same
    cores = os.cpu_count() or 1
    _reset_peak_memory()
    with concurrent.futures.ProcessPoolExecutor(
            cores, mp_context=multiprocessing.get_context("spawn"), initializer=_poles_init,
            initargs=(path,)) as pool:  # spawned: no copy-on-write faults on a forked heap
        while len(set(pool.map(_worker_ready, range(cores)))) < cores:
            pass  # until every worker has run its initializer
        start = time.perf_counter()
        pooled = list(pool.map(_poles_at, points, chunksize=-(-len(points) // (2 * cores))))
        total = time.perf_counter() - start
        ceiling = _pool_ceiling(pool, cores)
    per = total / len(points)
    workload.rows.append(Row(f"ClosedLoopLinearizer, process pool, {cores} workers", "point",
                             len(points), per, per, total, peak_memory_mb(),
                             notes="median, p95: wall ÷ points; peak MB: the parent's"))
    diff = max(float(np.max(np.abs(np.sort_complex(a) - np.sort_complex(b))))
               for a, b in zip(single, pooled))
    workload.checks["pool_vs_single_max_pole_difference"] = diff
    one, many = workload.rows[0].per_second, workload.rows[-1].per_second
    workload.targets.append(Target("≥ 200 points/s on one process", one >= 200,
                                   f"{one:.0f} points/s"))
    workload.checks["pure_python_pool_speedup"] = ceiling
    workload.targets.append(Target(f"pool ≥ 1.7× one process ({cores} cores)",
                                   many >= 1.7 * one, f"{many / one:.2f}× (a pure-Python loop on "
                                   f"the same pool, this machine's ceiling: {ceiling:.2f}×)"))
    return workload


def workspace_poses(geometry, quick=False):
    """Random centre positions anywhere in the frame (feasible and infeasible ones), seeded."""
    rng = np.random.default_rng(_SEED)
    n = 200 if quick else 10_000
    half = 0.5 * geometry.frame_side - geometry.ee_side
    lo, hi = 0.5 * geometry.ee_side, geometry.frame_height - 0.5 * geometry.ee_side
    return np.column_stack([rng.uniform(-half, half, n), rng.uniform(-half, half, n),
                            rng.uniform(lo, hi, n)])


def w4_workspace(quick=False) -> Workload:
    """W4: wrench feasibility of random poses, `FeasibilityLP` (Drake, Clp) against HiGHS.

    The lower pulleys are at h = 40 m, the paper's height-limit case (section 2.2.1), so that
    the set holds infeasible poses too (about 12 %; with h = 3 m nearly every pose is feasible).
    """

    geometry = C4Geometry().with_lower_pulley_heights(40.0)
    t_min, t_max = 0.0, 10_000.0
    poses = workspace_poses(geometry, quick)
    workload = Workload("W4", f"workspace ({len(poses)} poses, h = 40 m, item = one pose)")
    w = required_wrench(PAPER_MASS)
    _reset_peak_memory()
    start = time.perf_counter()
    batch = tension_margins(geometry, poses, w, t_min, t_max)
    batch_total = time.perf_counter() - start
    lp = FeasibilityLP(geometry.num_cables, t_min, t_max)
    Js = geometry.jacobians(poses)
    ours = "c4drake FeasibilityLP (Clp), J batched"
    margins = np.array(_measure(workload, ours, "pose", lambda k: lp.solve(Js[k], w).margin,
                                range(len(poses))))
    workload.row(ours).notes = (f"tension_margins() on the whole set: "
                                f"{len(poses) / batch_total:.0f} poses/s")
    workload.checks["feasible_fraction"] = float(np.mean(margins >= 0))
    workload.checks["batch_equals_loop"] = bool(np.array_equal(batch >= 0, margins >= 0))
    peer = "scipy linprog (HiGHS)"
    if _have("scipy"):
        highs = _highs_margin(t_min, t_max, DEFAULT_MARGIN_CAP)
        theirs = np.array(_measure(workload, peer, "pose", lambda k: highs(Js[k], w),
                                   range(len(poses)), baseline=True))
        clear = np.abs(theirs) > 1e-6 * t_max
        disagree = int(np.sum((margins >= 0) != (theirs >= 0)))
        disagree_clear = int(np.sum(((margins >= 0) != (theirs >= 0)) & clear))
        diff = float(np.max(np.abs(margins - theirs)))
        workload.row(peer).notes = (f"verdicts differ on {disagree} poses "
                                    f"({disagree_clear} with |s*| > 1e-6 t_max); max |Δs*| "
                                    f"{diff:.2g} N")
        workload.checks[peer] = {"verdict_disagreements": disagree,
                                 "verdict_disagreements_clear": disagree_clear,
                                 "max_margin_difference": diff}
        workload.compare(ours, [peer])
    else:
        _missing(workload, peer, "scipy")
    rate = workload.row(ours).per_second
    workload.targets.append(Target("≥ 2000 poses/s", rate >= 2000, f"{rate:.0f} poses/s"))
    ratio = workload.row(ours).ratios.get(peer)
    if ratio is not None:
        workload.targets.append(Target("faster than HiGHS", ratio < 1.0, f"ratio {ratio:.2f}"))
    return workload


def wall_build(duration_target=3600.0, duration=None):
    """diagrams/contour_crafting_wall.yaml with as many layers as make ~`duration_target`
    seconds of printing (or cut to `duration`)."""
    import copy


    scenario = load_scenario(SCENARIOS / "contour_crafting_wall.yaml")
    trajectory = copy.copy(scenario.trajectory)
    one = trajectory.duration()
    trajectory.num_layers += 1
    per_layer = trajectory.duration() - one
    trajectory.num_layers = max(1, round(trajectory.num_layers - 1
                                         + (duration_target - one) / per_layer))
    trajectory.validate()
    scenario = dataclasses.replace(scenario, trajectory=trajectory, duration=duration)
    scenario.validate()
    return scenario


def _w5_child(duration_target, duration):
    """Run in a fresh interpreter: simulate the wall build, print a JSON line with its own
    peak RSS (VmHWM, which includes importing pydrake; getrusage's maxrss would also count the
    parent's resident set inherited through fork and exec)."""

    scenario = wall_build(duration_target, duration)
    result = simulate(scenario)
    print(json.dumps({
        "simulated_s": float(result.t[-1]), "wall_s": result.wall_time,
        "num_layers": scenario.trajectory.num_layers, "log_samples": len(result.t),
        "log_period": scenario.log_period, "steps": result.num_steps,
        "peak_rss_mb": peak_memory_mb()}))


def w5_memory(quick=False) -> Workload:
    """W5: peak memory of a one-hour contour-crafting build, in a child process."""
    duration = 10.0 if quick else None
    workload = Workload("W5", "memory (one-hour contour-crafting build, child process)")
    code = ("import sys; from c4drake.bench.workloads import _w5_child; "
            "_w5_child(3600.0, None if sys.argv[1] == 'None' else float(sys.argv[1]))")
    start = time.perf_counter()
    done = subprocess.run([sys.executable, "-c", code, str(duration)], capture_output=True,
                          text=True, check=False)
    total = time.perf_counter() - start
    if done.returncode != 0:
        raise RuntimeError(f"W5 child failed ({done.returncode}):\n{done.stderr[-2000:]}")
    info = json.loads(done.stdout.strip().splitlines()[-1])
    workload.checks.update(info)
    workload.rows.append(Row(f"{info['num_layers']} layers, {info['simulated_s']:.0f} s "
                             f"simulated", "build", 1, info["wall_s"], info["wall_s"], total,
                             info["peak_rss_mb"],
                             notes=f"RTF {info['simulated_s'] / info['wall_s']:.3g}, "
                                   f"{info['log_samples']} log samples "
                                   f"(log_period {info['log_period']:g} s)"))
    workload.targets.append(Target("peak memory < 500 MB", info["peak_rss_mb"] < 500.0,
                                   f"{info['peak_rss_mb']:.0f} MB"))
    if quick:
        workload.notes.append(f"--quick: {duration:g} s of the build, not the hour")
    return workload


def w6_tension_methods(quick=False) -> Workload:
    """W6: every registered tension method (`c4drake.paper.statics_report.method_variants`:
    p_norm as p = 1, 2, 4) along the paper's circle (centre (0, 0, 5), R = 15 m, lower pulleys
    at 3 m, the 1000 N end-effector; 1° steps, --quick 10°) with t_min = 10 N, t_max = 10 kN,
    solved in order with the previous answer's warm start (as the allocator does), against
    quadprog solving the bounded QP min Σ (T − t_min)² s.t. J T = w, t_min ≤ T ≤ t_max (the
    "qp" method's) on the same poses in the same run."""

    t_min, t_max = 10.0, 10_000.0
    geometry = C4Geometry()
    _, P = circle_poses(step_deg=10.0 if quick else 1.0)
    Js = list(geometry.jacobians(P))
    w = required_wrench(PAPER_MASS)
    workload = Workload("W6", f"tension methods along the circle ({len(Js)} poses, "
                              f"[{t_min:g}, {t_max:g}] N, item = one solve)")
    uniform = min_uniform_null_vector(geometry, P, w, t_min=t_min, t_max=t_max)
    peer = "quadprog, bounded QP"
    T_peer = None
    if _have("quadprog"):
        solve = QuadprogAllocation(t_min, t_max)
        T_peer = np.array(_measure(workload, peer, "solve", lambda k: solve(Js[k], w),
                                   range(len(Js)), baseline=True))
    else:
        _missing(workload, peer, "quadprog")
    tol = 1e-9 * t_max
    for label, method in method_variants(t_min, t_max, geometry.num_cables,
                                         uniform.c_min if uniform.exists else None):
        previous = [None]

        def allocate(k, method=method, previous=previous):
            result = method.solve(Js[k], w, previous[0])
            previous[0] = result.active_set
            return result

        results = _measure(workload, label, "solve", allocate, range(len(Js)), warmup=0)
        T = np.array([r.tensions for r in results])
        residual = max(r.residual for r in results)
        inside = int(np.sum(np.all((T >= t_min - tol) & (T <= t_max + tol), axis=1)))
        workload.row(label).notes = (f"within the bounds at {inside}/{len(Js)}; max ‖J T − w‖ "
                                     f"{residual:.2g} N")
        workload.checks[label] = {"within_bounds": inside, "max_residual": residual}
        if T_peer is not None:
            workload.compare(label, [peer])
            if label == "qp":
                diff = float(np.max(np.abs(T - T_peer)))
                workload.checks["qp vs quadprog"] = {"max_tension_difference": diff,
                                                     "tolerance": 1e-6 * t_max}
                workload.targets.append(Target("qp tensions = quadprog's within 1e-6 · t_max",
                                               diff <= 1e-6 * t_max,
                                               f"max difference {diff:.2g} N"))
    return workload


def w7_sag(quick=False) -> Workload:
    """W7: the elastic catenary of the twelve cables and the sagging equilibrium, along the
    paper's circle (8 mm steel rope), each warm-started from the previous point."""

    geometry = C4Geometry()
    rope = ROPES["steel_6x19_iwrc_8mm"].catenary()
    n = 24 if quick else 360
    theta = np.radians(np.arange(n))  # 1° steps: each point warm-starts the next
    poses = np.stack([15 * np.cos(theta), 15 * np.sin(theta), np.full(n, 5.0)], axis=1)
    w = required_wrench(PAPER_MASS)
    workload = Workload("W7", f"sagging cables ({n} poses 1° apart on the paper's circle, "
                              "8 mm steel)")
    pulleys = geometry.anchor_points()
    starts = [geometry.attachment_points(p) for p in poses]
    lengths = [1.002 * geometry.cable_lengths(p) for p in poses]
    last = [None]

    def catenary(k):
        s = rope.solve(starts[k], pulleys, lengths[k], last[0])
        last[0] = s
        return s.force_on_start

    ours = "c4drake ElasticCatenary.solve, 12 cables (warm: previous solution)"
    F = np.array(_measure(workload, ours, "12 cables", catenary, range(n)))
    if _have("scipy"):
        from scipy.optimize import fsolve
        previous = [None]

        def per_cable(k):
            d = pulleys - starts[k]
            l, h = np.hypot(d[:, 0], d[:, 1]), d[:, 2]
            out = np.empty((12, 3))
            guesses = previous[0] if previous[0] is not None else list(zip(*initial_guess(
                l, h, lengths[k], rope.weight_per_length, rope.compliance)))
            found = []
            for j in range(12):
                with warnings.catch_warnings():  # "not making good progress" once converged
                    warnings.simplefilter("ignore", RuntimeWarning)
                    H, V = fsolve(_irvine_residual, guesses[j], args=(
                        l[j], h[j], lengths[k][j], rope.weight_per_length,
                        rope.axial_stiffness), xtol=1e-12)
                found.append((H, V))
                out[j] = np.array([H * d[j, 0] / l[j], H * d[j, 1] / l[j], V])
            previous[0] = found
            return out

        peer = "scipy fsolve per cable, 12 cables (warm)"
        theirs = np.array(_measure(workload, peer, "12 cables", per_cable, range(n),
                                   baseline=True))
        diff = float(np.max(np.abs(F - theirs)))
        workload.row(peer).notes = f"max |F − F_c4drake| {diff:.2g} N"
        workload.checks[peer] = {"max_force_difference": diff, "tolerance": 1e-6}
        workload.compare(ours, [peer])
    else:
        _missing(workload, "scipy fsolve per cable", "scipy")
    median = workload.row(ours).median
    workload.targets.append(Target("12-cable catenary < 50 µs warm", median < 50e-6,
                                   f"{median * 1e6:.0f} µs"))
    previous = [None]

    def equilibrium(k):
        e = sagging_equilibrium(geometry, poses[k], rope, w, warm_start=previous[0])
        previous[0] = e
        return e.ok, float(np.abs(e.residual).max())

    mine = "c4drake sagging_equilibrium (warm)"
    results = _measure(workload, mine, "pose", equilibrium, range(n))
    workload.row(mine).notes = (f"{sum(ok for ok, _ in results)}/{n} ok, max residual "
                                f"{max(r for _, r in results):.2g} N")
    _measure(workload, "c4drake sagging_equilibrium (cold)", "pose",
             lambda k: sagging_equilibrium(geometry, poses[k], rope, w).ok,
             range(0, n, max(1, n // 24)))
    qp = TensionQP()
    Js = geometry.jacobians(poses)
    massless = "massless TensionQP, same poses (the model it replaces)"
    _measure(workload, massless, "pose", lambda k: qp.solve(Js[k], w).tensions, range(n),
             baseline=True)
    workload.compare(mine, [massless])
    workload.compare("c4drake sagging_equilibrium (cold)", [massless])
    median = workload.row(mine).median
    workload.targets.append(Target("sagging_equilibrium < 2 ms (warm)", median < 2e-3,
                                   f"{median * 1e3:.2f} ms"))
    return workload


def tracking_poses(quick=False, rate=1000.0):
    """The paper's circle (radius 15 m at z = 3 m, 60 s a lap, full speed 1.57 m/s) sampled at
    `rate` Hz, with a small wobble of the orientation (≤ 0.01 rad): [(p, R)]."""
    from pydrake.math import RollPitchYaw

    n = 200 if quick else 5_000
    t = np.arange(n) / rate
    angle = 2.0 * np.pi * t / 60.0
    positions = np.column_stack([15.0 * np.cos(angle), 15.0 * np.sin(angle), np.full(n, 3.0)])
    rpy = 0.01 * np.column_stack([np.sin(2.0 * t), np.cos(3.0 * t), np.sin(5.0 * t)])
    return [(p, RollPitchYaw(a).ToRotationMatrix().matrix()) for p, a in zip(positions, rpy)]


def w8_forward_kinematics(quick=False) -> Workload:
    """W8: one warm-started forward-kinematics solve (12 cables, 6-DoF) per item, tracking the
    paper's circle at 1 kHz from the previous sample's pose, against scipy's `least_squares`."""

    geometry = C4Geometry()
    poses = tracking_poses(quick)
    lengths = [geometry.cable_lengths(p, R) for p, R in poses]
    workload = Workload("W8", f"forward kinematics ({len(poses)} poses at 1 kHz on the circle, "
                              "item = one solve)")
    ours = "c4drake forward_kinematics, warm"
    previous = [forward_kinematics(geometry, lengths[0], guess=poses[0][0])]

    def solve(k):
        previous[0] = forward_kinematics(geometry, lengths[k], guess=previous[0])
        return previous[0]

    results = _measure(workload, ours, "solve", solve, range(1, len(poses)), warmup=0)
    error = max(float(np.linalg.norm(r.position - poses[k + 1][0]))
                for k, r in enumerate(results))
    workload.row(ours).notes = (f"max position error {error:.2g} m, "
                                f"{max(r.iterations for r in results)} iterations at most")
    workload.checks["max_position_error"] = error
    workload.checks["all_ok"] = all(r.status == "ok" for r in results)
    peer = "scipy least_squares (LM), warm"
    if _have("scipy"):
        from pydrake.math import RollPitchYaw, RotationMatrix

        scipy_solve = _scipy_forward_kinematics(geometry)
        x = [np.r_[poses[0][0], RollPitchYaw(RotationMatrix(poses[0][1])).vector()]]

        def theirs(k):
            x[0] = scipy_solve(lengths[k], x[0])
            return x[0]

        answers = _measure(workload, peer, "solve", theirs, range(1, len(poses)),
                           baseline=True, warmup=0)
        difference = max(float(np.linalg.norm(a[:3] - r.position))
                         for a, r in zip(answers, results))
        workload.row(peer).notes = f"max |P − P_c4drake| {difference:.2g} m"
        workload.checks[peer] = {"max_position_difference": difference}
        workload.compare(ours, [peer])
    else:
        _missing(workload, peer, "scipy")
    median = workload.row(ours).median
    workload.targets.append(Target("≤ 50 µs warm", median <= 50e-6,
                                   f"median {median * 1e6:.1f} µs"))
    ratio = workload.row(ours).ratios.get(peer)
    if ratio is not None:
        workload.targets.append(Target("≥ 10× faster than scipy least_squares", ratio <= 0.1,
                                       f"ratio {ratio:.3f}"))
    return workload


def _print_row(workload, key, variant, scenario_file, segment, quick_duration, quick):
    """Simulate the house print of `scenario_file` (all of it, or the first layer with
    `segment` 0; --quick: `quick_duration` s of the first layer) as a row of `workload`; the
    result."""

    scenario = load_scenario(SCENARIOS / scenario_file, check_motion=False)
    start = time.perf_counter()
    plan = plan_print(read_gcode(SCENARIOS / "house.gcode"), scenario.geometry,
                      scenario.plant.mass, scenario.plant.cg_offset, scenario.allocator.t_min,
                      scenario.allocator.t_max, scenario.printing)
    planning = time.perf_counter() - start
    _reset_peak_memory()
    if quick or segment is not None:
        piece = segment_scenario(scenario, plan, 0)
        clock = _CpuClock()
        result = simulate(dataclasses.replace(piece, duration=quick_duration) if quick
                          else piece, monitor=clock)
        cpu = clock.last - clock.first
    else:
        cpu = time.process_time()
        result = simulate_print(scenario, plan)
        cpu = time.process_time() - cpu
    simulated = float(result.t[-1])
    per_second = result.wall_time / simulated
    rtf = simulated / result.wall_time
    workload.rows.append(Row(variant, "sim s", int(round(simulated)), per_second, per_second,
                             result.wall_time, peak_memory_mb(),
                             notes=f"RTF {rtf:.3g}, {simulated:.0f} s simulated, "
                                   f"{result.num_steps} steps, planning {planning:.2f} s"))
    workload.checks[key] = {"realtime_factor": rtf, "simulated_s": simulated,
                            "planning_s": planning, "partial": result.partial,
                            "cpu_per_simulated_s": cpu / simulated}
    return result


def _baseline_lap(duration):
    """W2's sampled loop (`simulate` of the circle at 1 kHz): (wall, CPU) s per simulated s."""

    clock = _CpuClock()
    result = simulate(_circle_scenario(0.001, duration), monitor=clock)
    simulated = float(result.t[-1])
    return result.wall_time / simulated, (clock.last - clock.first) / simulated


def w9_print(quick=False) -> Workload:
    """W9: `c4drake print diagrams/house.gcode` in the closed loop at 1 kHz control: the rigid
    plant under computed torque (diagrams/house_print.yaml, the whole house) and the realistic
    plant, elastic cables on winches under the scheduled LQR (diagrams/house_print_realistic.yaml,
    its first layer, the LQR's design not timed), against W2's sampled loop (the paper's circle
    at 1 kHz, 60 s) timed in the same run; item = one simulated second. --quick: 10 s and 2 s of
    the first layer, 2 s of the circle."""
    import os

    workload = Workload("W9", "print (diagrams/house.gcode, 1 kHz control, item = one "
                              "simulated second)")
    baseline = "baseline: W2's sampled loop (paper_circle.yaml at 1 kHz)"
    duration = 2.0 if quick else 60.0
    _reset_peak_memory()
    laps = [_baseline_lap(duration)]
    rigid = "rigid plant, computed torque: Diagram + Simulator per layer"
    realistic = "elastic plant, scheduled LQR: first layer"
    _print_row(workload, "rigid", rigid, "house_print.yaml", None, 10.0, quick)
    _print_row(workload, "realistic", realistic, "house_print_realistic.yaml", 0, 2.0, quick)
    laps.append(_baseline_lap(duration))
    wall, cpu = np.mean(laps, axis=0)
    workload.rows.insert(0, Row(baseline, "sim s", int(round(2 * duration)), wall,
                                max(lap[0] for lap in laps), wall * 2 * duration,
                                peak_memory_mb(), baseline=True,
                                notes=f"RTF {1.0 / wall:.3g}, timed before and after the "
                                      "prints (mean)"))
    workload.checks["baseline"] = {"cpu_per_simulated_s": cpu,
                                   "wall_per_simulated_s": [lap[0] for lap in laps]}
    for variant, key in ((rigid, "rigid"), (realistic, "realistic")):
        workload.compare(variant, [baseline])
        workload.checks[key]["cpu_ratio"] = workload.checks[key]["cpu_per_simulated_s"] / cpu
    workload.notes.append("CPU time per simulated second (less sensitive to the machine's "
                          f"load): baseline {1e3 * cpu:.0f} ms, rigid print "
                          f"{workload.checks['rigid']['cpu_ratio']:.2f}×, elastic print "
                          f"{workload.checks['realistic']['cpu_ratio']:.2f}× the baseline's")
    for key, text, target in (("rigid", "rigid plant at 1 kHz: ≥ 10× real time", 10.0),
                              ("realistic", "realistic plant at 1 kHz: ≥ 2× real time", 2.0)):
        rtf = workload.checks[key]["realtime_factor"]
        workload.targets.append(Target(text, rtf >= target, f"{rtf:.3g}×"))
    workload.notes.append("ratios: wall time per simulated second ÷ the baseline's, same run; "
                          "load average (1 min) at the end "
                          f"{os.getloadavg()[0]:.2f} on {os.cpu_count()} cores")
    if quick:
        workload.notes.append("--quick: 10 s (rigid) and 2 s (elastic) of the first layer, "
                              "not the house")
    return workload


FUNCTIONS = {"W1": w1_allocation, "W2": w2_simulation, "W3": w3_linearisation,
             "W4": w4_workspace, "W5": w5_memory, "W6": w6_tension_methods, "W7": w7_sag,
             "W8": w8_forward_kinematics, "W9": w9_print, "W10": w10_kernels, "W11": w11_jobs}


def run(quick=False, workloads=WORKLOADS, progress=None) -> dict:
    """Run the chosen workloads; returns the report (machine, workloads) as plain data."""
    unknown = [w for w in workloads if w not in FUNCTIONS]
    if unknown:
        raise InputError(f"workloads = {unknown}: must be among {', '.join(WORKLOADS)}")
    results = []
    for key in workloads:
        if progress is not None:
            progress(f"{key} …")
        start = time.perf_counter()
        workload = FUNCTIONS[key](quick)
        if progress is not None:
            progress(f"{key} done in {time.perf_counter() - start:.1f} s")
        results.append(workload)
    return {"quick": bool(quick), "machine": machine_info(),
            "workloads": [_as_dict(w) for w in results]}
