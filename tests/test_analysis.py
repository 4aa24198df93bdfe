"""Closed-loop linearisation and gain analysis against analytic and finite-difference answers."""

import dataclasses
from pathlib import Path

import numpy as np
import pytest

from c4drake.control.control_law import ControllerGains
from c4drake.model.wrench import GRAVITY
from c4drake.scenario import load_scenario
from c4drake.studies import executors, gain_sweep as gs, linearization as an

DIAGRAMS = Path(__file__).resolve().parent.parent / "diagrams"
#: The paper's controller-study layers (section 3.2): scenario file → layer height z.
LAYERS = {"paper_circle": 3.0, "paper_circle_h15_z18": 18.0, "paper_circle_h30_z33": 33.0}


def scenario(name="paper_circle", **allocator):
    s = load_scenario(DIAGRAMS / f"{name}.yaml")
    return dataclasses.replace(s, allocator=dataclasses.replace(s.allocator, **allocator))


def layer_points(z, radius=15.0, n=6):
    th = np.linspace(0.0, 2 * np.pi, n, endpoint=False) + 0.3
    return np.vstack([[0.0, 0.0, z], np.column_stack([radius * np.cos(th), radius * np.sin(th),
                                                       np.full(n, z)])])


def assert_same_poles(actual, expected, atol):
    """Each expected pole matched to its own nearest actual pole within `atol` (a multiset)."""
    actual = list(np.asarray(actual, dtype=complex))
    assert len(actual) == len(expected)
    for pole in expected:
        k = int(np.argmin(np.abs(np.asarray(actual) - pole)))
        assert abs(actual[k] - pole) <= atol, (pole, actual)
        actual.pop(k)


def designed_poles(omega_n, zeta):
    """−ζω_n ± ω_n √(ζ² − 1) (eq. 25), twice per axis, six axes."""
    root = np.sqrt(complex(zeta**2 - 1.0))
    return np.sort_complex(np.repeat([omega_n * (-zeta + root), omega_n * (-zeta - root)], 6))


@pytest.mark.parametrize("name", sorted(LAYERS))
def test_rigid_continuous_poles_are_the_designed_ones(name):
    """7 points per layer × 3 layers = 21 points; ζ = 1 (double pole −ω_n) and ζ = 0.6, 1.5.

    A defective double pole is computed to only ≈ √ε ω_n, so ζ = 1 is also checked through
    its minimal polynomial: (A + ω_n I)² = 0 to 1e-9 of ω_n².
    """
    s = scenario(name)
    for k, p in enumerate(layer_points(LAYERS[name])):
        for omega_n, zeta in [(50.0, 1.0), (250.0, 1.0), (10.0, 0.6 if k % 2 else 1.5)]:
            A = an.linearize_closed_loop(s, p, ControllerGains.from_natural_frequency(
                omega_n, zeta)).A()
            assert_same_poles(np.linalg.eigvals(A), designed_poles(omega_n, zeta),
                              1e-6 * omega_n)
            if zeta == 1.0:
                S = A + omega_n * np.eye(12)
                assert np.abs(S @ S).max() <= 1e-9 * omega_n**2


def test_pieces_compose_to_the_whole_diagrams_linearisation():
    """OperatingPoint's A_p + B_u K C (each piece Linearize'd) = Linearize of the diagram."""
    for s, p in [(scenario(t_min=100.0), [15.0, 0.0, 3.0]),
                 (dataclasses.replace(scenario(t_min=100.0), plant=dataclasses.replace(
                     scenario().plant, model="elastic")), [5.0, -8.0, 10.0])]:
        whole = an.linearize_closed_loop(s, p)
        pieces = an.OperatingPoint(s, p).closed_loop()
        for name in ("A", "B", "C", "D"):
            a, b = getattr(whole, name)(), getattr(pieces, name)()
            np.testing.assert_allclose(b, a, rtol=0, atol=1e-9 * max(1.0, np.abs(a).max()))


def test_linearizer_reusing_one_diagram_equals_linearize_at_every_point():
    """ClosedLoopLinearizer (one diagram, set point moved, own AutoDiffXd seeding) against
    `linearize_closed_loop` (a new diagram and Drake's `Linearize` per point): active t_min
    bounds, a wrong controller mass (equilibrium off p_d), the points visited out of order and
    repeated; the elastic plant (dashpots fixed where it is built) is rebuilt per point."""
    base = scenario(t_min=100.0)
    wrong_mass = dataclasses.replace(base, controller=dataclasses.replace(
        base.controller, model=dataclasses.replace(base.controller.model,
                                                   mass=1.1 * base.plant.mass)))
    elastic = dataclasses.replace(base, plant=dataclasses.replace(base.plant, model="elastic"))
    points = [[15.0, 0.0, 3.0], [-4.0, 9.0, 8.0], [0.0, 0.0, 30.0], [15.0, 0.0, 3.0]]
    gains = ControllerGains.from_natural_frequency(20.0, 0.8)
    for s, reuses in ((base, True), (wrong_mass, True), (elastic, False)):
        linearizer = an.ClosedLoopLinearizer(s, gains)
        assert linearizer.reuses_diagram == reuses
        for p in points:
            fast, reference = linearizer.linearize(p), an.linearize_closed_loop(s, p, gains)
            for name in ("A", "B", "C", "D"):
                a, b = getattr(reference, name)(), getattr(fast, name)()
                np.testing.assert_allclose(b, a, rtol=0, atol=1e-9 * max(1.0, np.abs(a).max()))
            assert_same_poles(linearizer.poles(p), np.linalg.eigvals(reference.A()),
                              1e-6 * max(1.0, np.abs(reference.A()).max()))


def test_linearizer_of_a_sampled_loop_is_the_zero_order_hold_map():
    s = scenario()
    s = dataclasses.replace(s, controller=dataclasses.replace(s.controller, period=0.01))
    p = [5.0, 5.0, 4.0]
    linearizer = an.ClosedLoopLinearizer(s)
    fast, reference = linearizer.linearize(p), an.linearize_closed_loop(s, p)
    assert not linearizer.reuses_diagram
    assert fast.time_period() == reference.time_period() == 0.01
    np.testing.assert_allclose(fast.A(), reference.A(), rtol=0, atol=1e-12)


def finite_difference_A(regulator, context, h):
    """Central differences of ẋ = f(x) of the float diagram, column by column."""
    diagram = regulator.diagram
    x0 = context.get_continuous_state_vector().CopyToVector()
    probe = context.Clone()
    columns = []
    for i in range(len(x0)):
        f = []
        for sign in (1.0, -1.0):
            x = x0.copy()
            x[i] += sign * h[i]
            probe.SetContinuousState(x)
            f.append(diagram.EvalTimeDerivatives(probe).CopyToVector())
        columns.append((f[0] - f[1]) / (2.0 * h[i]))
    return np.column_stack(columns)


@pytest.mark.parametrize("t_ref, position, model, active", [
    (None, [15.0, 0.0, 3.0], "rigid", True),     # T_ref = t_min: lower bounds active
    ([500.0], [8.0, -6.0, 3.0], "rigid", False),  # T_ref = 500 N: no bound active
    (None, [12.0, 9.0, 3.0], "elastic", True),
    ([500.0], [0.0, 0.0, 10.0], "elastic", False),
])
def test_linearised_A_matches_finite_differences(t_ref, position, model, active):
    """The QP (t_min = 100 N) differentiated on its active set, with and without active bounds."""
    s = scenario(t_min=100.0, t_ref=t_ref)
    s = dataclasses.replace(s, plant=dataclasses.replace(s.plant, model=model))
    gains = ControllerGains.from_natural_frequency(50.0, 1.0)
    point = an.OperatingPoint(s, position, gains)
    assert bool(np.any(point.active_set != 0)) is active
    assert point.u.min() > 0.0  # every cable taut, so the loop is smooth there
    A = an.linearize_closed_loop(s, position, gains).A()
    regulator = point.regulator
    x0 = point.context.get_continuous_state_vector().CopyToVector()
    h = 1e-6 * np.maximum(1.0, np.abs(x0))
    A_fd = finite_difference_A(regulator, point.context, h)
    assert np.abs(A - A_fd).max() <= 1e-5 * np.abs(A).max()


def zoh_pd_double_integrator(omega_n, zeta, dt):
    """Analytic ZOH: x = [e, ė], ë = −u, u = k_p e + k_v ė held; Φ − Γ K."""
    Phi = np.array([[1.0, dt], [0.0, 1.0]])
    Gamma = np.array([[0.5 * dt**2], [dt]])
    K = np.array([[omega_n**2, 2.0 * zeta * omega_n]])
    return np.linalg.eigvals(Phi - Gamma @ K)


@pytest.mark.parametrize("omega_n, zeta, dt", [(50.0, 1.0, 1e-3), (250.0, 1.0, 1e-3),
                                               (50.0, 0.7, 1e-2), (80.0, 1.0, 1e-2)])
def test_sampled_poles_are_the_zero_order_hold_discretisation(omega_n, zeta, dt):
    """The analytic ZOH map of the PD-controlled double integrator, q̈ = M⁻¹ v held over Δt.

    What is held is the tension vector, so within a period the cables' wrench turns with the
    pose by their geometric stiffness K_g (`stiffness_matrix`, independent): q̈ = −M⁻¹K_g q +
    M⁻¹ v_k with v_k = −M (K_p q_k + K_v q̇_k) + K_g q_k, discretised with scipy's expm. It
    matches to 1e-9; and K_g's share is small, so the poles are within 3e-3 of the plain
    double integrator's (Φ − Γ K per axis).
    """
    from scipy.linalg import expm
    from test_elastic_cable_plant import mass_matrix, stiffness_matrix

    s = scenario(t_min=100.0)
    p = np.array([10.0, 10.0, 3.0])
    gains = ControllerGains.from_natural_frequency(omega_n, zeta)
    system = an.linearize_closed_loop(s, p, gains, period=dt)
    assert system.time_period() == dt
    A = system.A()

    tensions = an.OperatingPoint(s, p, gains).u / s.plant.reel_radius
    K_g = stiffness_matrix(s.geometry, p, tensions)
    M = mass_matrix(s.plant.mass, s.plant.inertia_moments(1.0))
    Minv = np.linalg.inv(M)
    F = np.zeros((18, 18))
    F[0:6, 6:12] = np.eye(6)
    F[6:12, 0:6] = -Minv @ K_g
    F[6:12, 12:18] = Minv
    E = expm(F * dt)
    Phi, Gamma = E[:12, :12], E[:12, 12:]
    K = np.hstack([M * omega_n**2, M * 2.0 * zeta * omega_n])
    expected = Phi + Gamma @ (-K + np.hstack([K_g, np.zeros((6, 6))]))
    np.testing.assert_allclose(A, expected, rtol=0, atol=1e-9)

    z = zoh_pd_double_integrator(omega_n, zeta, dt)
    assert_same_poles(np.linalg.eigvals(A), np.repeat(z, 6), 3e-3)


def test_sampled_stability_limit_is_omega_n_dt_1_for_critical_damping():
    """Jury's test on z² − (2 − a²/2 − 2ζa) z + (1 − 2ζa + a²/2), a = ω_n Δt, gives
    a < min(1/ζ, 4ζ); for ζ = 1, ω_n Δt < 1 (to 1e-3: the held tensions' geometric stiffness)."""
    point = an.OperatingPoint(scenario(t_min=100.0), [0.0, 8.0, 3.0])
    for dt, zeta in [(1e-3, 1.0), (1e-2, 1.0), (1e-2, 0.4)]:
        limit = gs.largest_stable_omega_n(point, zeta, dt, (10.0, 20.0), rtol=1e-6)
        assert limit == pytest.approx(min(1.0 / zeta, 4.0 * zeta) / dt, rel=1e-3)


def test_continuous_rigid_exact_loop_is_stable_for_every_gain():
    point = an.OperatingPoint(scenario(), [0.0, 0.0, 3.0])
    assert gs.largest_stable_omega_n(point, 1.0, 0.0, (10.0, 100.0), omega_max=1e4) == np.inf


def test_model_error_moves_equilibrium_and_poles():
    """Controller mass m_c = 1.1 m: the error e_z = p_d − p settles at g (m/m_c − 1)/k_p,
    the translation poles are the roots of s² + (m_c/m)(k_v s + k_p)."""
    s = scenario(t_min=100.0)
    m, ratio = s.plant.mass, 1.1
    s = dataclasses.replace(s, controller=dataclasses.replace(
        s.controller, model=dataclasses.replace(s.controller.model, mass=ratio * m)))
    omega_n, p = 20.0, np.array([5.0, 0.0, 3.0])
    gains = ControllerGains.from_natural_frequency(omega_n, 1.0)
    point = an.OperatingPoint(s, p, gains)
    z_error = GRAVITY * (1.0 / ratio - 1.0) / omega_n**2
    np.testing.assert_allclose(point.x_ee[:3], p - [0.0, 0.0, z_error], atol=1e-9)
    poles = np.sort_complex(np.linalg.eigvals(point.closed_loop(gains).A()))
    translation = np.roots([1.0, ratio * 2.0 * omega_n, ratio * omega_n**2])
    rotation = np.roots([1.0, 2.0 * omega_n, omega_n**2])   # the inertia is still exact
    assert np.all([np.min(np.abs(poles - r)) < 1e-5 for r in translation])
    assert np.sum(np.abs(poles - rotation[0]) < 1e-3) >= 6


def test_lqr_reproduces_computed_torque_on_the_rigid_model():
    for zeta in (1.0, 0.8):
        c = an.lqr_comparison(scenario(t_min=100.0), [7.0, -3.0, 3.0], 50.0, zeta)
        np.testing.assert_allclose(c.K_lqr, c.K_ct, rtol=1e-6, atol=1e-6 * np.abs(c.K_ct).max())
        assert_same_poles(c.poles_lqr, designed_poles(50.0, zeta), 1e-5 * 50)


def test_disturbance_frequency_response_of_the_rigid_loop():
    """F_R → e: H(jω) = −1 / (m (ω_n² − ω² + 2ζω_n jω)) on each axis, no coupling."""
    s = scenario()
    omega_n, zeta = 50.0, 1.0
    system = an.linearize_closed_loop(s, [3.0, 4.0, 3.0],
                                      ControllerGains.from_natural_frequency(omega_n, zeta))
    w = np.logspace(-1, 4, 30)
    H = an.frequency_response(system, w)
    expected = -1.0 / (s.plant.mass * (omega_n**2 - w**2 + 2j * zeta * omega_n * w))
    for i in range(3):
        np.testing.assert_allclose(H[:, i, i], expected, rtol=1e-8)
    off = H.copy()
    off[:, range(3), range(3)] = 0.0
    assert np.abs(off).max() <= 1e-9 * np.abs(expected).max()


def test_elastic_default_cable_loses_stability_at_low_gain():
    """The verdict's mechanism, checked at one point: the paper's τ = r T_d through reel inertia
    and cable compliance is stable only far below ω_n = 50 rad/s."""
    s = scenario(t_min=100.0)
    s = dataclasses.replace(s, plant=dataclasses.replace(s.plant, model="elastic"))
    point = an.OperatingPoint(s, [15.0, 0.0, 3.0])
    limit = gs.largest_stable_omega_n(point, 1.0, 0.0, (1.0, 2.0, 5.0))
    assert 1.0 < limit < 10.0


def test_sweep_is_identical_on_a_process_pool_and_on_dask():
    distributed = pytest.importorskip("dask.distributed")
    s = scenario(t_min=100.0)
    positions = [[15.0, 0.0, 3.0], [0.0, 0.0, 3.0]]
    args = (s, positions, [20.0, 300.0], [1.0])
    pool = gs.gain_sweep(*args, period=0.005)
    with distributed.LocalCluster(n_workers=1, threads_per_worker=2, processes=False,
                                  dashboard_address=None) as cluster, \
            distributed.Client(cluster) as client:
        dask = gs.gain_sweep(*args, executor=client.get_executor(), period=0.005)
    for name in ("poles", "margin", "stable", "min_damping_ratio", "largest_stable_omega_n"):
        np.testing.assert_array_equal(getattr(dask, name), getattr(pool, name))
    np.testing.assert_allclose(pool.largest_stable_omega_n, 1.0 / 0.005, rtol=1e-3)
    assert pool.stable[:, 0, 0].all() and not pool.stable[:, 1, 0].any()


SWEEP_451 = """
import numpy as np
from c4drake.studies import executors, gain_sweep as gs, linearization as an
from c4drake.scenario import load_scenario
executors.TASKS_PER_WORKER = 100
s = load_scenario({path!r})
positions = gs.workspace_grid((0.0, 0.0, 3.0), 15.0, num_radii=4, num_angles=150)
executor = executors.default_executor(2)
sweep = gs.gain_sweep(s, positions, [50.0], [1.0], executor=executor)
executor.shutdown()
print(len(positions), int(sweep.stable.sum()), getattr(executor, "pools_started", -1))
"""


def test_gain_sweep_of_451_points_on_two_recycled_workers_completes():
    """Issue 13: Python 3.11's ProcessPoolExecutor(max_tasks_per_child=…) deadlocked once it
    replaced spawned workers. 451 tasks on two workers recycled every 100 tasks each (about 225
    tasks per worker: more than two recycling periods, three pools) must finish; run in a child
    process group killed after 300 s, so that a regression fails instead of hanging the suite."""
    import os
    import signal
    import subprocess
    import sys

    code = SWEEP_451.format(path=str(DIAGRAMS / "paper_circle.yaml"))
    child = subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.PIPE,
                             stderr=subprocess.PIPE, text=True, start_new_session=True)
    try:
        out, err = child.communicate(timeout=300)
    except subprocess.TimeoutExpired:
        os.killpg(child.pid, signal.SIGKILL)
        child.communicate()
        pytest.fail("gain_sweep of 451 points on two recycled workers hung (killed after 300 s)")
    assert child.returncode == 0, err
    points, stable, pools = map(int, out.split())
    assert points == 451 and stable == 451  # the rigid exact loop: every point stable
    assert pools == 3  # a fresh pool per 2 × 100 tasks


#: Points of the paper's layer on the frame diagonal (issue 13) where the QP's optimum is
#: degenerate: five cables carry the load and span only five wrench directions, seven at t_min.
DIAGONAL = [(23.0, 23.0, 3.0), (23.9, 23.9, 3.0), (24.0, 24.0, 3.0)]


def hold_from(s, point, offset, duration=5.0):
    """`simulate` holding `point` (a waypoint path at rest there) from `point` + `offset`."""
    from c4drake.run.simulation import simulate
    from c4drake.model.trajectories import WaypointTrajectory

    path = WaypointTrajectory(times=[0.0, duration], positions=[list(point), list(point)])
    return simulate(dataclasses.replace(s, trajectory=path, duration=duration,
                                        initial_position=(np.add(point, offset)).tolist()))


@pytest.mark.parametrize("point", DIAGONAL)
def test_degenerate_active_set_gives_the_designed_poles_as_the_simulation_shows(point):
    """Issue 13: differentiated on the 5-cable active set the loop looked unstable (+16.3, +30.3,
    ±2.45j). The allocation is non-smooth there (two smooth pieces meet), but J T = w on each, so
    the rigid loop's linearisations on both pieces agree and are the designed ones, ζ = 1 and
    ω_n = 50 rad/s: (A + ω_n I)² = 0 to 1e-9 ω_n². The nonlinear simulation agrees: from a 1 cm
    offset the error is 0 (to 1e-9 m) after 5 s; from 1 mm (no saturation) it follows the
    designed response |e(t)| = |e_0| (1 + ω_n t) e^{−ω_n t} to 2 %."""
    s = scenario()
    omega_n = s.controller.omega_n
    for system in (an.linearize_closed_loop(s, point), an.ClosedLoopLinearizer(s).linearize(point),
                   an.OperatingPoint(s, point).closed_loop()):
        assert an.is_stable(an.stability_margin(np.linalg.eigvals(system.A()), False), False)
        S = system.A() + omega_n * np.eye(12)
        assert np.abs(S @ S).max() <= 1e-9 * omega_n**2

    far = hold_from(s, point, [0.01, -0.006, 0.004])
    assert np.abs(far.position_error()[-1]).max() <= 1e-9
    offset = np.array([0.001, -0.0006, 0.0004])
    near = hold_from(s, point, offset, duration=0.2)
    assert near.status_counts()["ok"] == len(near.t)
    k = np.searchsorted(near.t, [0.02, 0.05, 0.1])
    designed = np.linalg.norm(offset) * (1 + omega_n * near.t[k]) * np.exp(-omega_n * near.t[k])
    np.testing.assert_allclose(np.linalg.norm(near.position_error()[k], axis=1), designed,
                               rtol=0.02)
    structure = an.point_structure(s, point)
    assert not structure.smooth and structure.rank == 5 and len(structure.pieces) == 2
    assert np.count_nonzero(structure.side == 1) == 7


def test_degenerate_point_of_the_elastic_loop_is_reported_non_smooth():
    """With elastic cables the tensions drive the dynamics: the loop's linearisations on the two
    pieces at (23, 23, 3) (t_min = 50 N) differ, and no poles are claimed."""
    from c4drake.model.tensions import NonSmoothAllocation

    s = scenario(t_min=50.0)
    s = dataclasses.replace(s, plant=dataclasses.replace(s.plant, model="elastic"))
    with pytest.raises(NonSmoothAllocation, match="linearisations on these pieces differ"):
        an.linearize_closed_loop(s, DIAGONAL[0])
    point = an.OperatingPoint(s, DIAGONAL[0])
    loops = point.closed_loops()
    assert len(loops) == 2 and np.abs(loops[0].A() - loops[1].A()).max() > 1.0
    with pytest.raises(NonSmoothAllocation):
        point.closed_loop()


def test_clean_poles_drops_imaginary_noise_only():
    poles = an.clean_poles([-50 + 2.4e-3j, -50 - 2.4e-3j, -3 + 4j, -1e-3 + 1e-6j, 2.0])
    np.testing.assert_array_equal(poles, [-50, -50, -3 + 4j, -1e-3 + 1e-6j, 2.0])


def run_cli(*args):
    import subprocess
    import sys

    return subprocess.run([sys.executable, "-m", "c4drake.cli", *args], capture_output=True,
                          text=True, timeout=300)


def test_linearize_cli_verdicts():
    """Issue 13: the designed poles at (23, 23, 3) with no ±1e-7j noise, never 'NOT stable';
    points simulate refuses as a start (below the lower pulleys, outside the frame) are refused
    in one line with status 2; a point the tension limits cannot hold gets a saturated verdict,
    not a traceback."""
    path = str(DIAGRAMS / "paper_circle.yaml")
    r = run_cli("linearize", path, "--at", "23", "23", "3")
    assert r.returncode == 0, r.stderr
    assert "NOT stable" not in r.stdout and "largest real part: -" in r.stdout
    table = r.stdout.split("damping ratio")[1].split("largest real part")[0]
    assert "non-smooth here" in r.stdout and len(table.strip().splitlines()) == 12
    assert "e-0" not in table and table.count("+0j") == 12
    for at in (["15", "0", "-1"], ["100", "0", "3"]):
        r = run_cli("linearize", path, "--at", *at)
        assert r.returncode == 2 and "Traceback" not in r.stderr
        assert r.stderr.count("\n") == 1 and f"--at {' '.join(at)}: the end-effector centre must lie inside" in r.stderr
    r = run_cli("linearize", path, "--at", "0", "0", "3", "--set", "{allocator: {t_max: 100}}")
    assert r.returncode == 0 and "Traceback" not in r.stderr
    assert "verdict: saturated, no linearisation" in r.stdout
    r = run_cli("linearize", path, "--at", "23", "23", "3", "--set", "{plant: {model: elastic}}")
    assert r.returncode == 0 and "Traceback" not in r.stderr, r.stderr   # a free slack reel
    assert "verdict: non-smooth, no poles" in r.stdout


def test_gains_cli_names_the_margin_and_skips_an_empty_limit_plot(tmp_path):
    """Issue 13: the margin column is max Re s for continuous and max |z| for sampled control,
    named apart (printed and in sweep.csv); with every limit infinite (rigid, continuous) the
    empty largest_stable_omega_n.png is not written, and the run says why."""
    path = str(DIAGRAMS / "paper_circle.yaml")
    common = ["--grid", "1", "1", "--omega-n", "50", "--workers", "1"]
    r = run_cli("gains", path, *common, "--out", str(tmp_path / "c"))
    assert r.returncode == 0, r.stderr
    assert "worst margin" not in r.stdout and "worst largest real part max Re s" in r.stdout
    assert "largest_stable_omega_n.png not written: every point is stable up to" in r.stdout
    assert not (tmp_path / "c" / "largest_stable_omega_n.png").exists()
    header = (tmp_path / "c" / "sweep.csv").read_text().splitlines()[0].split(",")
    assert "max_real_part" in header and "margin" not in header
    r = run_cli("gains", path, *common, "--period", "0.01", "--out", str(tmp_path / "d"))
    assert r.returncode == 0, r.stderr
    assert "worst spectral radius max |z|" in r.stdout
    assert (tmp_path / "d" / "largest_stable_omega_n.png").exists()
    header = (tmp_path / "d" / "sweep.csv").read_text().splitlines()[0].split(",")
    assert "spectral_radius" in header


def test_a_point_the_allocation_cannot_hold_is_a_failed_point_and_the_others_are_swept(
        tmp_path, capsys):
    """Issue 26, with t_min = 100 N and t_max = 300 N: the centre of the z = 3 m layer is held
    (tension margin 68 N), the circle's points 15 m out are not (−9 N). On a process pool the
    sweep records those two with their cause (`SaturatedPoint`) and sweeps the centre (the
    rigid exact loop: the designed poles); the command writes, counts and prints them."""
    import csv
    import json

    from c4drake.cli import main

    s = scenario(t_min=100.0, t_max=300.0)
    positions = [[0.0, 0.0, 3.0], [15.0, 0.0, 3.0], [0.0, 15.0, 3.0]]
    pool = executors.RecyclingProcessPool(1)
    try:
        sweep = gs.gain_sweep(s, positions, [10.0, 50.0], [1.0], executor=pool)
    finally:
        pool.shutdown()
    assert sweep.failed.tolist() == [False, True, True]
    assert sweep.failures[1].startswith("SaturatedPoint: the allocation is saturated at p_d = "
                                        "[15.0, 0.0, 3.0] m")
    assert sweep.failure_counts() == {"SaturatedPoint": 2}
    assert np.isnan(sweep.margin[1:]).all() and not sweep.stable[1:].any()
    assert sweep.stable[0].all()
    for i, omega_n in enumerate(sweep.omega_n):
        assert_same_poles(sweep.poles[0, i, 0], designed_poles(omega_n, 1.0), 1e-6 * omega_n)

    out = tmp_path / "gains"
    assert main(["gains", str(DIAGRAMS / "paper_circle.yaml"), "--grid", "2", "2", "--omega-n",
                 "10", "--workers", "1", "--no-plots", "--set",
                 "{allocator: {t_min: 100, t_max: 300}}", "--out", str(out)]) == 0
    printed = capsys.readouterr().out
    summary = json.loads((out / "summary.json").read_text())
    assert summary["failed_points"] == 2 and summary["failure_causes"] == {"SaturatedPoint": 2}
    assert summary["stable_fraction"] == [[1.0]]                 # of the one point swept
    rows = list(csv.DictReader((out / "sweep.csv").open()))
    assert [row["failure"].split(":")[0] for row in rows] == ["", "SaturatedPoint",
                                                              "SaturatedPoint"]
    assert "2 points failed (SaturatedPoint 2)" in printed
    assert "3 points: 1 stable, 0 unstable, 2 saturated (not linearised)" in printed
