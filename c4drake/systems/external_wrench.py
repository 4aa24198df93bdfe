"""A Drake source of the environment's wrench on the end-effector, W_R = [F_R ; M_R] about P in
{B} (paper eq. 3), from a trajectory config that has `external_wrench(t)` (a planned print: the
nozzle's reaction while extruding and the hose's weight, `c4drake.printing.time_scaling`)."""

from __future__ import annotations

import copy

from pydrake.autodiffutils import AutoDiffXd
from pydrake.systems.framework import LeafSystem_
from pydrake.systems.scalar_conversion import TemplateSystem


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
