"""A Drake source of the environment's wrench on the end-effector, W_R = [F_R ; M_R] about P in
{B} (paper eq. 3), from a trajectory config that has `external_wrench(t)` (a planned print: the
nozzle's reaction while extruding and the hose's weight, `c4drake.printing.time_scaling`):
`make_external_wrench_source`."""

from __future__ import annotations

import copy

from pydrake.autodiffutils import AutoDiffXd
from pydrake.systems.framework import LeafSystem_, System
from pydrake.systems.primitives import TrajectorySource
from pydrake.systems.scalar_conversion import TemplateSystem

from c4drake.model.jit import ENABLED as JIT_ENABLED


@TemplateSystem.define("ExternalWrenchSource_", T_list=(float, AutoDiffXd))
def ExternalWrenchSource_(T):

    class Impl(LeafSystem_[T]):
        """Output `external_wrench` (6) = `config.external_wrench(t)`; it depends on time only
        (constants for AutoDiffXd)."""

        def _construct(self, config, converter=None):
            LeafSystem_[T].__init__(self, converter)
            self._config = copy.deepcopy(config)
            self.DeclareVectorOutputPort("external_wrench", 6, self._calc,
                                         {self.time_ticket()})

        def _construct_copy(self, other, converter=None):
            Impl._construct(self, other._config, converter)

        def _calc(self, context, output):
            t = context.get_time()
            output.SetFromVector(self._config.external_wrench(t if T is float else t.value()))

    return Impl


ExternalWrenchSource = ExternalWrenchSource_[None]


def make_external_wrench_source(config) -> System:
    """The source of `config.external_wrench(t)`: with the compiled paths on
    (`c4drake.model.jit`) and a config that has it as a piecewise polynomial
    (`external_wrench_polynomial`, a planned print), Drake's `TrajectorySource` on that, which
    the integrator's stages evaluate in C++; else `ExternalWrenchSource`, the reference. Either
    way its output port 0 carries W_R (6)."""
    polynomial = getattr(config, "external_wrench_polynomial", None)
    if JIT_ENABLED and polynomial is not None:
        return TrajectorySource(polynomial())
    return ExternalWrenchSource(config)
