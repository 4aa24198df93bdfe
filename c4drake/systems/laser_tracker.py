"""LaserTracker: a laser tracker following a reflector on the end-effector."""

from __future__ import annotations

from pydrake.autodiffutils import AutoDiffXd
from pydrake.systems.framework import LeafSystem_
from pydrake.systems.scalar_conversion import TemplateSystem

from c4drake.model.external_sensing import SphericalInstrument
from c4drake.model.rigid_body import NUM_EE_STATES
from c4drake.systems._sampled import DelayLine


@TemplateSystem.define("LaserTracker_", T_list=(float, AutoDiffXd))
def LaserTracker_(T):

    class Impl(LeafSystem_[T]):
        """The distance, horizontal direction and zenith angle [d, Hz, V] (m, rad, rad) of a
        reflector (an SMR) on the end-effector, read by the `SphericalInstrument` `instrument`
        (its absolute distance meter's noise, its transverse noise across the beam) every
        `period` s and delivered `latency` s later (`DelayLine`): `valid` is 0 where the beam is
        blocked (the tracker then loses the reflector for that reading) or the reading dropped,
        `time_stamp` the instant it was taken.

        @system
        name: LaserTracker
        input_ports:
        - ee_state
        output_ports:
        - measurement
        - valid
        - time_stamp
        @endsystem
        """

        def _construct(self, instrument: SphericalInstrument, period, latency=0.0,
                       converter=None):
            LeafSystem_[T].__init__(self, converter)
            self._instrument, self._period, self._latency = instrument, period, latency
            self._input = self.DeclareVectorInputPort("ee_state", NUM_EE_STATES)
            self._line = DelayLine(self, T, 3, period, latency, self._measure)

        def _construct_copy(self, other, converter=None):
            Impl._construct(self, other._instrument, other._period, other._latency,
                            converter=converter)

        @property
        def instrument(self) -> SphericalInstrument:
            return self._instrument

        def _measure(self, context, index, memory):
            values, valid = self._instrument.reading(self._input.Eval(context), index)
            return values, valid, None

    return Impl


LaserTracker = LaserTracker_[None]
