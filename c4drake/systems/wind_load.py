"""A Drake system of the wind's drag on the end-effector, W = [F ; 0] about P in {B}
(`c4drake.model.wind`): F = ½ ρ C_d A |v_rel| v_rel with the air's velocity relative to the
end-effector v_rel = U(z) ê + u(t) − v, the mean speed at its height z (the profile), the gusts
u(t) of a seeded Kaimal series (`GustSeries`, computed once for the run) and its velocity v.

The centre of pressure is P (no moment: the cube's area is taken the same from every
direction). An unknown disturbance: the controllers do not read it."""

from __future__ import annotations

import copy

import numpy as np
from pydrake.autodiffutils import AutoDiffXd
from pydrake.systems.framework import LeafSystem_
from pydrake.systems.scalar_conversion import TemplateSystem

from c4drake.errors import InputError
from c4drake.model.rigid_body import NUM_EE_STATES, POSITION, VELOCITY
from c4drake.model.wind import GustSeries, WindConfig


def _speed(wind: WindConfig, z):
    """U(z) of `WindConfig.speed` for one height, a float or an AutoDiffXd."""
    value = z if isinstance(z, float) else z.value()
    if value <= wind.minimum_height:
        return float(wind.speed(wind.minimum_height))
    if wind.profile == "power":
        return wind.mean_speed * (z / wind.reference_height) ** wind.power_exponent
    if wind.profile == "log":
        z0 = wind.roughness_length
        log = np.log(value / z0) if isinstance(z, float) else (z / z0).log()
        return wind.mean_speed * log / np.log(wind.reference_height / z0)
    return float(wind.mean_speed)


@TemplateSystem.define("WindLoad_", T_list=(float, AutoDiffXd))
def WindLoad_(T):

    class Impl(LeafSystem_[T]):
        """The wind's wrench on the end-effector.

        @system
        name: WindLoad
        input_ports:
        - ee_state
        output_ports:
        - wind_wrench
        @endsystem

        `wind` a `WindConfig`; the gusts are the series of `duration` s (at least one
        `wind.gust_time_step`; periodic beyond) at `height` (m, which picks their U and length
        scales; default the wind's reference height). `wind_wrench` (6) = [F ; 0] (N, N·m) from
        the time and `ee_state`'s height and velocity (the gusts are constants for AutoDiffXd).
        """

        def _construct(self, wind, duration, height=None, converter=None):
            LeafSystem_[T].__init__(self, converter)
            if not isinstance(wind, WindConfig):
                raise InputError(f"wind = {wind!r}: must be a c4drake.model.wind.WindConfig")
            wind.validate()
            self._wind = copy.deepcopy(wind)
            self._duration = max(float(duration), float(wind.gust_time_step))
            self._height = height
            self._gusts = GustSeries(self._wind, self._duration, height)
            self._direction = self._wind.unit_direction
            self._scale = 0.5 * wind.air_density * wind.ee_drag_coefficient * wind.ee_area
            self._state_port = self.DeclareVectorInputPort("ee_state", NUM_EE_STATES)
            self.DeclareVectorOutputPort("wind_wrench", 6, self._calc,
                                         {self.time_ticket(),
                                          self._state_port.ticket()})

        def _construct_copy(self, other, converter=None):
            Impl._construct(self, other._wind, other._duration, other._height, converter)

        def _calc(self, context, output):
            x = self._state_port.Eval(context)
            t = context.get_time()
            gust = self._gusts.at(t if T is float else t.value())
            U = _speed(self._wind, x[POSITION][2])
            relative = U * self._direction + gust - x[VELOCITY]
            squared = relative.dot(relative)
            value = squared if T is float else squared.value()
            force = (self._scale * np.sqrt(squared) * relative if value > 0.0
                     else 0.0 * relative)
            output.SetFromVector(np.concatenate([force, np.zeros(3)]))

    return Impl


WindLoad = WindLoad_[None]
