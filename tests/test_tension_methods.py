"""The tension methods behind one interface: the registry, each method against its function, a
new method registered here used by the allocator system (float and AutoDiffXd), the scenario
schema and the statics report with nothing else changed."""

import numpy as np
import pytest
from pydrake.autodiffutils import AutoDiffXd, ExtractGradient, ExtractValue, InitializeAutoDiff

from c4drake.errors import InputError
from c4drake.model.allocation import DEFAULT_SATURATION, Allocator
from c4drake.model.geometry import C4Geometry
from c4drake.model.tensions import (METHODS, STATUS_NAMES, TensionMethod, TensionQP, TensionResult,
                                    get_method, homogeneous_solution, kkt_tensions, nnls_solution,
                                    particular_solution, register, specified_values_solution)
import c4drake.model.tensions as tensions
from c4drake.model.wrench import PAPER_MASS, required_wrench
from c4drake.paper.statics_report import circle_study
from c4drake.scenario import AllocatorConfig
from c4drake.systems.tension_allocator import TensionAllocator
from c4drake.validation import vector

PAPER_POSE = np.array([15.0, 0.0, 5.0])
W = required_wrench(PAPER_MASS)

#: Each registered method's options and its plain function (the QP: the class configured alike).
REFERENCES = {
    "qp": (dict(t_min=50.0, t_ref=80.0, weights=np.linspace(0.5, 2.0, 12)),
           lambda J, w: TensionQP(50.0, 10_000.0, t_ref=80.0,
                                  weights=np.linspace(0.5, 2.0, 12)).solve(J, w)),
    "particular": ({}, particular_solution),
    "homogeneous": (dict(null_vector=800.0), lambda J, w: homogeneous_solution(J, w, 800.0)),
    "nnls": ({}, nnls_solution),
    "specified_values": (dict(lower_tensions=[100.0, 120.0, 140.0, 160.0]),
                         lambda J, w: specified_values_solution(J, w, [100.0, 120.0, 140.0,
                                                                       160.0])),
    # The optimisation-based methods (tests/test_tension_methods_norms.py checks their optima).
    "min_max": ({}, lambda J, w: tensions.MinMaxTension().solve(J, w)),
    "max_margin": ({}, lambda J, w: tensions.MaxMargin().solve(J, w)),
    "p_norm": (dict(p=4), lambda J, w: tensions.PNorm(p=4).solve(J, w)),
    "analytic_centre": ({}, lambda J, w: tensions.AnalyticCentre().solve(J, w)),
    # The closed-form family (tests/test_tension_methods_closed_form.py checks them).
    "closed_form": ({}, lambda J, w: tensions.ClosedForm().solve(J, w)),
    "improved_closed_form": ({}, lambda J, w: tensions.ImprovedClosedForm().solve(J, w)),
    "dykstra": ({}, lambda J, w: tensions.Dykstra().solve(J, w)),
    # tests/test_tension_methods_puncture.py checks it against a bisection.
    "puncture": ({}, lambda J, w: tensions.Puncture().solve(J, w)),
}


@pytest.fixture
def paper_jacobian():
    return C4Geometry().jacobian(PAPER_POSE, np.eye(3))


def test_the_registry_lists_qp_then_the_papers_methods():
    assert tuple(METHODS)[:5] == ("qp", "particular", "homogeneous", "nnls", "specified_values")
    assert get_method("qp", t_min=0.0, t_max=10_000.0).solve(
        C4Geometry().jacobian(PAPER_POSE, np.eye(3)), W).status == "ok"


@pytest.mark.parametrize("name", list(REFERENCES))
def test_every_method_gives_its_functions_tensions(name, paper_jacobian):
    assert set(REFERENCES) == set(METHODS)
    options, function = REFERENCES[name]
    method = get_method(name, **options)
    assert method.name == name and isinstance(method, TensionMethod)
    result, reference = method.solve(paper_jacobian, W), function(paper_jacobian, W)
    np.testing.assert_allclose(result.tensions, reference.tensions, rtol=0.0, atol=1e-12)
    np.testing.assert_allclose(paper_jacobian @ result.tensions, W, atol=1e-6)


def test_status_is_judged_against_the_methods_bounds(paper_jacobian):
    """The paper's methods do not enforce bounds; their status says where they leave them."""
    assert get_method("particular").solve(paper_jacobian, W).status == "negative"  # figure 5
    nnls = get_method("nnls", t_max=100.0).solve(paper_jacobian, W)
    assert nnls.tensions.max() > 100.0 and nnls.status == "above_max"
    assert get_method("nnls", t_min=10.0).solve(paper_jacobian, W).status == "negative"
    assert get_method("nnls").solve(paper_jacobian, W).status == "ok"


def test_an_unbounded_t_max_still_flags_negative_tensions(paper_jacobian):
    """t_max = ∞ once made the status tolerance ∞ (1e-9 × t_max): every tension was "ok"."""
    assert get_method("particular", t_max=np.inf).solve(paper_jacobian, W).status == "negative"
    x = np.concatenate([PAPER_POSE, np.zeros(9)])
    allocator = TensionAllocator(C4Geometry(), "particular", t_max=np.inf)
    assert _allocate(allocator, x, W)[1] == "negative"


def test_unknown_method_is_one_line_naming_the_allowed():
    with pytest.raises(InputError) as error:
        get_method("pinv", t_min=0.0)
    message = str(error.value)
    assert message == "method = 'pinv': must be one of " + ", ".join(METHODS)
    assert "\n" not in message and message.startswith(
        "method = 'pinv': must be one of qp, particular, homogeneous, nnls, specified_values")


@pytest.mark.parametrize("name, options, field", [
    ("qp", dict(null_vector=500.0), "null_vector"),
    ("particular", dict(lower_tensions=1.0, weights=2.0), "lower_tensions = 1.0, weights"),
    ("homogeneous", dict(null_vector=500.0, tmax=5.0), "tmax"),
])
def test_an_option_the_method_does_not_take_is_one_line(name, options, field):
    with pytest.raises(InputError) as error:
        get_method(name, **options)
    message = str(error.value)
    assert "\n" not in message and message.startswith(field)
    assert f"not an option of method {name!r}" in message and "t_min, t_max, num_cables" in message


@pytest.mark.parametrize("name, options, field", [
    ("qp", dict(t_min=-1.0), "t_min"),
    ("particular", dict(t_min=10.0, t_max=5.0), "t_max"),
    ("nnls", dict(num_cables=4), "num_cables"),
    ("homogeneous", {}, "null_vector"),
    ("homogeneous", dict(null_vector=[1.0, 2.0]), "null_vector"),
    ("specified_values", {}, "lower_tensions"),
    ("specified_values", dict(lower_tensions=100.0, num_upper=5), "num_upper"),
    ("qp", dict(weights=0.0), "weights"),
    ("qp", dict(solver="gurobi"), "solver"),
])
def test_bad_option_values_name_the_field(name, options, field):
    with pytest.raises(InputError, match=f"^{field} = "):
        get_method(name, **options)


def test_registering_needs_a_tension_method_with_a_free_name():
    with pytest.raises(TypeError):
        register(object)
    with pytest.raises(ValueError, match="taken"):
        register(type("AnotherQP", (TensionMethod,), {"name": "qp"}))
    assert tensions.method_class("qp") is TensionQP


@pytest.fixture
def weighted_norm():
    """A new method, one class and its registration: min Σ q_k T_k² s.t. J T = w, the
    particular solution (eq. 6–7) in the metric Q, T = Q⁻¹Jᵀ (J Q⁻¹ Jᵀ)⁻¹ w; unbounded."""

    @register
    class WeightedNorm(TensionMethod):
        name = "weighted_norm"

        def __init__(self, t_min=0.0, t_max=10_000.0, num_cables=12, *, weights=1.0):
            super().__init__(t_min, t_max, num_cables)
            m = self.num_cables
            self.qinv = 1.0 / vector(weights, "weights", m, "1", minimum=1e-12)
            self._free, self._zeros = np.ones(m, bool), np.zeros(m)

        def solve(self, J, w, warm_start=None):
            T = self.differentiable_tensions(J, w, None)
            return self.judged(TensionResult(T, float(np.linalg.norm(J @ T - w)), "ok"))

        def differentiable_tensions(self, J, w, result):
            return kkt_tensions(J, w, self._free, self._zeros, self.qinv)

    yield WeightedNorm
    del tensions._REGISTRY[WeightedNorm.name]  # leave the registry as the package has it


def _weighted_norm_map(J, q):
    """dT/dw = Q⁻¹Jᵀ (J Q⁻¹ Jᵀ)⁻¹ (T = that times w), independently of `kkt_tensions`."""
    Qinv = np.diag(1.0 / q)
    return Qinv @ J.T @ np.linalg.inv(J @ Qinv @ J.T)


def test_a_registered_method_is_usable_by_name(weighted_norm, paper_jacobian):
    assert "weighted_norm" in METHODS and list(METHODS)[-1] == "weighted_norm"
    q = np.linspace(1.0, 3.0, 12)
    method = get_method("weighted_norm", t_min=0.0, t_max=10_000.0, weights=q)
    result = method.solve(paper_jacobian, W)
    np.testing.assert_allclose(result.tensions, _weighted_norm_map(paper_jacobian, q) @ W,
                               atol=1e-9)
    assert method.structure(paper_jacobian, result.tensions) is None
    assert not method.enforces_bounds and method.warm_start_from(result.tensions) is None
    AllocatorConfig(method="weighted_norm", weights=[2.0]).validate(12)   # the scenario schema
    with pytest.raises(InputError, match=r"^allocator\.weights = "):
        AllocatorConfig(method="weighted_norm", weights=[-2.0] * 12).validate(12)
    study = circle_study(step_deg=30.0)                                 # the statics report
    assert list(study.tensions) == list(METHODS)
    assert study.residual["weighted_norm"].max() < 1e-8


def _allocate(allocator, x, w):
    """The system's tensions and status for inputs x, w (float or AutoDiffXd)."""
    context = allocator.CreateDefaultContext()
    allocator.GetInputPort("ee_state").FixValue(context, x)
    allocator.GetInputPort("desired_wrench").FixValue(context, w)
    code = allocator.GetOutputPort("allocation_status").Eval(context)[0]
    return (allocator.GetOutputPort("cable_tensions").Eval(context),
            STATUS_NAMES[int(code.value() if isinstance(code, AutoDiffXd) else code)])


@pytest.mark.parametrize("by", ["name", "instance"])
def test_the_allocator_system_runs_a_registered_method(weighted_norm, paper_jacobian, by):
    """Float and AutoDiffXd through the system: its tensions and their derivative with respect
    to the desired wrench are the method's, with no branch of the allocator knowing it."""
    geometry, q = C4Geometry(), np.linspace(1.0, 3.0, 12)
    method = ("weighted_norm" if by == "name"
              else weighted_norm(t_min=0.0, t_max=10_000.0, weights=q))
    allocator = TensionAllocator(geometry, method, weights=q, null_vector=5.0)
    assert allocator.method == "weighted_norm"
    x = np.concatenate([PAPER_POSE, np.zeros(9)])
    T, status = _allocate(allocator, x, W)
    A = _weighted_norm_map(paper_jacobian, q)
    np.testing.assert_allclose(T, A @ W, atol=1e-9)
    assert (A @ W).min() < 0.0 and status == "negative"  # unbounded, like J⁺w (figure 5)
    T_ad, status = _allocate(allocator.ToScalarType[AutoDiffXd](),
                             np.array([AutoDiffXd(v) for v in x]), InitializeAutoDiff(W)[:, 0])
    np.testing.assert_allclose(ExtractValue(T_ad)[:, 0], A @ W, atol=1e-9)
    np.testing.assert_allclose(ExtractGradient(T_ad), A, atol=1e-12)
    assert status == "negative"


def test_an_instance_must_fit_the_geometry(weighted_norm):
    with pytest.raises(InputError, match="method = 'weighted_norm'"):
        TensionAllocator(C4Geometry(), weighted_norm(num_cables=8))


def test_saturation_has_one_default():
    """The scenario's and the system's defaults agree: "scale", which needs the mass."""
    assert AllocatorConfig().saturation == DEFAULT_SATURATION == "scale"
    with pytest.raises(InputError, match="^mass = None"):
        TensionAllocator(C4Geometry(), "qp")
    assert Allocator(get_method("particular")).saturation == "scale"  # no bounds: no mass needed
