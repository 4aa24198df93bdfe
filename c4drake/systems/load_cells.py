"""LoadCells: the load cells at the pulleys, reading the cable tensions with bias and noise."""

from __future__ import annotations

import numpy as np
from pydrake.autodiffutils import AutoDiffXd
from pydrake.systems.framework import LeafSystem_
from pydrake.systems.scalar_conversion import TemplateSystem

from c4drake.model.sensing import sample_noise
from c4drake.validation import finite_number, vector


@TemplateSystem.define("LoadCells_", T_list=(float, AutoDiffXd))
def LoadCells_(T):

    class Impl(LeafSystem_[T]):
        """m load cells read every `period` s (> 0) and held: T̃_k = T_k + b_k + n_k, the bias
        `bias` b (N, 1 or m values) and a Gaussian noise n of standard deviation `noise` (N)
        drawn per reading (`sample_noise`, seeded `seed`).

        @system
        name: LoadCells
        input_ports:
        - tensions
        output_ports:
        - measured_tensions
        @endsystem

        The input is what the cells sense: the plant's applied tensions, or — with the scenario's
        faults — `CableFaults`' `measured_tensions`, which carry a drifting cell's drift.
        """

        def _construct(self, num_cables, period, noise=0.0, bias=0.0, seed=0, converter=None):
            LeafSystem_[T].__init__(self, converter)
            self._m = int(num_cables)
            self._period = finite_number(period, "sensors.load_cells.period", "s", 0.0,
                                         strict=True)
            self._noise = finite_number(noise, "sensors.load_cells.noise", "N", 0.0)
            self._bias = vector(bias, "sensors.load_cells.bias", self._m, "N")
            self._seed = int(seed)
            self._input = self.DeclareVectorInputPort("tensions", self._m)
            self._state = self.DeclareDiscreteState(np.zeros(self._m))
            self.DeclarePeriodicDiscreteUpdateEvent(self._period, 0.0, self._update)
            self.DeclareInitializationDiscreteUpdateEvent(self._update)
            self.DeclareStateOutputPort("measured_tensions", self._state)

        def _construct_copy(self, other, converter=None):
            Impl._construct(self, other._m, other._period, other._noise, other._bias,
                            other._seed, converter=converter)

        def _update(self, context, discrete_state):
            k = round(context.get_time() / self._period)
            reading = (self._input.Eval(context) + self._bias
                       + sample_noise(self._seed, k, self._noise, self._m))
            discrete_state.set_value(self._state, reading)

    return Impl


LoadCells = LoadCells_[None]
