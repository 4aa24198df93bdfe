"""The sampled outputs of an external sensor, shared by `TotalStation`, `LaserTracker` and
`Imu`: a reading every `period` s, delivered `latency` s later through a delay line in the
discrete state, as three state outputs — `measurement`, `valid` (1 or 0) and `time_stamp`, the
instant the reading was taken (the delivery's time minus the latency, exactly).

The delay line holds the last d + 1 readings (`latency_split`: L = d Δt + r), newest first,
each [measurement, valid, time stamp]. A reading is taken at k Δt (an event of offset 0, and
at initialisation) and reading k − d delivered at k Δt + r (an event of offset r; the same event
for r = 0). A reading already taken (the initialisation's and the periodic event at the first
instant) is not taken again, so each sample enters the line once. Before the first delivery the
outputs hold an invalid, zero reading stamped 0."""

from __future__ import annotations

import numpy as np
from pydrake.autodiffutils import AutoDiffXd, ExtractValue
from pydrake.systems.framework import LeafSystem_

from c4drake.model.external_sensing import latency_split
from c4drake.model.rigid_body import NUM_EE_STATES


def as_scalars(T, values) -> np.ndarray:
    """`values` as an array of T (float, or AutoDiffXd with floats promoted)."""
    values = np.asarray(values).reshape(-1)
    if T is float:
        return np.asarray(ExtractValue(values) if values.dtype == object else values,
                          dtype=float).reshape(-1)
    return np.array([v if isinstance(v, AutoDiffXd) else AutoDiffXd(float(v)) for v in values])


def _value(x) -> float:
    return float(x.value()) if isinstance(x, AutoDiffXd) else float(x)


class DelayLine:
    """Declare on `system` (a `LeafSystem_[T]`) the delay line and the three outputs of a sensor
    whose reading has `size` values; `measure(context, index, memory)` returns (values, valid,
    new memory) of reading `index` (k of k Δt), `memory` the sensor's own discrete state (an
    initial vector, or None) before it."""

    def __init__(self, system, T, size, period, latency, measure, memory=None):
        self._T, self._size, self._period = T, int(size), float(period)
        self._delay, remainder = latency_split(period, latency)
        self._measure = measure
        row = self._size + 2
        self._buffer = system.DeclareDiscreteState(np.zeros((self._delay + 1) * row))
        self._last = system.DeclareDiscreteState(np.array([-1.0]))
        self._memory = (None if memory is None else
                        system.DeclareDiscreteState(np.asarray(memory, dtype=float)))
        self._outputs = (system.DeclareDiscreteState(np.zeros(self._size)),
                         system.DeclareDiscreteState(np.zeros(1)),
                         system.DeclareDiscreteState(np.zeros(1)))
        self._remainder = remainder
        system.DeclarePeriodicDiscreteUpdateEvent(self._period, 0.0, self._take)
        if remainder > 0.0:
            system.DeclarePeriodicDiscreteUpdateEvent(self._period, remainder, self._deliver)
        system.DeclareInitializationDiscreteUpdateEvent(self._take)
        for name, index in zip(("measurement", "valid", "time_stamp"), self._outputs):
            system.DeclareStateOutputPort(name, index)

    @property
    def delay(self) -> int:
        """d, the whole samples of the latency."""
        return self._delay

    def _rows(self, context_or_state, from_state=False) -> np.ndarray:
        group = (context_or_state.get_vector(self._buffer) if from_state
                 else context_or_state.get_discrete_state(self._buffer))
        return np.asarray(group.CopyToVector(), dtype=object if self._T is not float
                          else float).reshape(self._delay + 1, self._size + 2)

    def _take(self, context, discrete_state):
        k = round(context.get_time() / self._period)
        last = _value(context.get_discrete_state(self._last).CopyToVector()[0])
        if k > last:
            memory = (None if self._memory is None else
                      context.get_discrete_state(self._memory).CopyToVector())
            values, valid, memory = self._measure(context, k, memory)
            row = np.concatenate([as_scalars(self._T, values),
                                  as_scalars(self._T, [1.0 if valid else 0.0,
                                                       k * self._period])])
            rows = self._rows(context)
            rows = np.vstack([row[None, :], rows[:-1]])
            discrete_state.set_value(self._buffer, as_scalars(self._T, rows))
            discrete_state.set_value(self._last, as_scalars(self._T, [float(k)]))
            if self._memory is not None:
                discrete_state.set_value(self._memory, as_scalars(self._T, memory))
        if self._remainder == 0.0:
            self._deliver(context, discrete_state, updated=True)

    def _deliver(self, context, discrete_state, updated=False):
        rows = self._rows(discrete_state if updated else context, from_state=updated)
        oldest = rows[-1]
        for index, part in zip(self._outputs, (oldest[:self._size], oldest[self._size:-1],
                                               oldest[-1:])):
            discrete_state.set_value(index, as_scalars(self._T, part))


def spherical_instrument_system(T, doc: str):
    """The LeafSystem_[T] class of an instrument that measures [d, Hz, V] (m, rad, rad) of a
    target on the end-effector (`SphericalInstrument`: a total station or a laser tracker) from
    its `ee_state` input, every `period` s, delivered `latency` s later (`DelayLine`); `doc` is
    the class's docstring (its @system block)."""

    class Impl(LeafSystem_[T]):
        __doc__ = doc

        def _construct(self, instrument, period, latency=0.0, converter=None):
            LeafSystem_[T].__init__(self, converter)
            self._instrument, self._period, self._latency = instrument, period, latency
            self._input = self.DeclareVectorInputPort("ee_state", NUM_EE_STATES)
            self._line = DelayLine(self, T, 3, period, latency, self._measure)

        def _construct_copy(self, other, converter=None):
            Impl._construct(self, other._instrument, other._period, other._latency,
                            converter=converter)

        @property
        def instrument(self):
            """The `SphericalInstrument` this system reads with."""
            return self._instrument

        def _measure(self, context, index, memory):
            values, valid = self._instrument.reading(self._input.Eval(context), index)
            return values, valid, None

    return Impl
