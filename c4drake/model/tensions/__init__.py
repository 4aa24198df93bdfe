"""Tension distribution: the paper's methods (section 2.2), a bounded QP and methods from the
literature, behind one interface and registry.

Every method takes the structure matrix J (6 × m, eq. 4) and the wrench w that the cables must
supply (J T = w, the right-hand side of eq. 3, see `c4drake.model.wrench.required_wrench`).

Modules: `base` (`TensionMethod`, `register`, `get_method`, the bound checks), `kernels` (shared
solves), `paper` ("particular", "homogeneous", "nnls", "specified_values"), `qp` ("qp",
`TensionQP`) and `literature` ("min_max", "max_margin", "p_norm", "analytic_centre",
"closed_form", "improved_closed_form", "dykstra", "puncture"). A new method is one
`TensionMethod` subclass decorated with `register`: the allocator system, the scenario schema
and the statics report take it from the registry.
"""

# Imported in the registry's order: the QP, the paper's methods, the literature's.
from c4drake.model.tensions.base import (ActiveSetStructure, METHODS, NonSmoothAllocation,
                                         STATUS_CODES, STATUS_NAMES, TensionMethod, TensionResult,
                                         _REGISTRY, check_bounds, check_num_cables, get_method,
                                         limit_text, limits_text, method_class, method_options,
                                         register)
from c4drake.model.tensions.kernels import kkt_tensions, nnls_solution, solve_any
from c4drake.model.tensions.qp import TensionQP
from c4drake.model.tensions.paper import (HomogeneousSolution, NonNegativeLeastSquares,
                                          ParticularSolution, SpecifiedValues, UniformNullVector,
                                          homogeneous_solution, min_uniform_null_vector,
                                          null_space_projector, particular_solution, pseudoinverse,
                                          specified_values_solution)
from c4drake.model.tensions.literature import (AnalyticCentre, ClosedForm, Dykstra,
                                               ImprovedClosedForm, MaxMargin, MinMaxTension, PNorm,
                                               Puncture)

__all__ = ["ActiveSetStructure", "AnalyticCentre", "ClosedForm", "Dykstra", "HomogeneousSolution",
           "ImprovedClosedForm", "METHODS", "MaxMargin", "MinMaxTension", "NonNegativeLeastSquares",
           "NonSmoothAllocation", "PNorm", "ParticularSolution", "Puncture", "STATUS_CODES",
           "STATUS_NAMES", "SpecifiedValues", "TensionMethod", "TensionQP", "TensionResult",
           "UniformNullVector", "_REGISTRY", "check_bounds", "check_num_cables", "get_method",
           "homogeneous_solution", "kkt_tensions", "limit_text", "limits_text", "method_class",
           "method_options", "min_uniform_null_vector", "nnls_solution", "null_space_projector",
           "particular_solution", "pseudoinverse", "register", "solve_any",
           "specified_values_solution"]
