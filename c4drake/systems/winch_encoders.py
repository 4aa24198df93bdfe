"""WinchEncoders: the twelve winch encoders, read as cable lengths (`c4drake.model.sensing`)."""

from __future__ import annotations

import numpy as np
from pydrake.autodiffutils import AutoDiffXd
from pydrake.systems.framework import LeafSystem_
from pydrake.systems.scalar_conversion import TemplateSystem

from c4drake.errors import InputError
from c4drake.model.sensing import (drum_readings, encoder_counts, encoder_resolution,
                                   quantized_lengths, sample_noise)
from c4drake.validation import finite_number, vector


@TemplateSystem.define("WinchEncoders_", T_list=(float, AutoDiffXd))
def WinchEncoders_(T):

    class Impl(LeafSystem_[T]):
        """Encoders of `counts_per_turn` counts on reels of radius `reel_radius`, zeroed at the
        home lengths `home_lengths` (m): what the winches tell of their cable lengths.

        @system
        name: WinchEncoders
        input_ports:
        - cable_lengths
        output_ports:
        - measured_lengths
        - winch_angles
        @endsystem

        `measured_lengths` = ℓ_h + Δ round((ℓ + n − ℓ_h) / Δ), Δ = 2π r / N (`quantized_lengths`),
        with n a length noise of standard deviation `noise` (m: reel and cable errors beyond the
        counts); `winch_angles` = 2π count / N = (ℓ̃ − ℓ_h) / r (rad). `period` > 0: read
        every `period` s and held (the discrete state holds the lengths read and is the
        `measured_lengths` output), the noise drawn per reading (`sample_noise`,
        seeded `seed`); `period` = 0: read continuously (no noise), as the linearisation takes
        it.

        On a true robot that differs from the model (`plant.deviations`): drums of radii s_k r
        (`drum_scales`), homed where the true lengths are `true_home` ℓ_0 (count zero there) and
        reading `offsets` o_k too long, `drum_readings`: ℓ̃ = ℓ_h + o + Δ round((ℓ + n − ℓ_0) /
        (s Δ)); the angles are then Δ count / r. None: s = 1, o = 0, ℓ_0 = ℓ_h.
        """

        def _construct(self, home_lengths, reel_radius, counts_per_turn, period=0.0, noise=0.0,
                       seed=0, drum_scales=None, offsets=None, true_home=None, converter=None):
            LeafSystem_[T].__init__(self, converter)
            self._home = np.array(home_lengths, dtype=float).reshape(-1)
            m = self._home.size
            self._reel_radius, self._counts_per_turn = float(reel_radius), float(counts_per_turn)
            self._resolution = encoder_resolution(reel_radius, counts_per_turn)
            self._period = finite_number(period, "sensors.encoders.period", "s", 0.0)
            self._noise = finite_number(noise, "sensors.encoders.noise", "m", 0.0)
            self._seed = int(seed)
            if self._noise > 0.0 and self._period == 0.0:
                raise InputError(f"sensors.encoders.noise = {noise!r}: needs sampled encoders "
                                 "(sensors.encoders.period > 0)")
            self._deviated = not (drum_scales is None and offsets is None and true_home is None)
            self._scales = (np.ones(m) if drum_scales is None else
                            vector(drum_scales, "plant.deviations.drum_radius_scales", m, "1"))
            self._offsets = (np.zeros(m) if offsets is None else
                             vector(offsets, "plant.deviations.encoder_offsets", m, "m"))
            self._true_home = (self._home.copy() if true_home is None else
                               vector(true_home, "true_home", m, "m", broadcast=False))
            self._input = self.DeclareVectorInputPort("cable_lengths", m)
            if self._period > 0.0:  # the lengths read, held (an output of the state itself)
                self._state = self.DeclareDiscreteState(self._home.copy())
                self.DeclarePeriodicDiscreteUpdateEvent(self._period, 0.0, self._update)
                self.DeclareInitializationDiscreteUpdateEvent(self._update)
                tickets = {self.xd_ticket()}
                self.DeclareStateOutputPort("measured_lengths", self._state)
            else:
                tickets = {self._input.ticket()}
                self.DeclareVectorOutputPort("measured_lengths", m, self._calc_lengths,
                                             prerequisites_of_calc=tickets)
            self.DeclareVectorOutputPort("winch_angles", m, self._calc_angles,
                                         prerequisites_of_calc=tickets)

        def _construct_copy(self, other, converter=None):
            deviated = other._deviated
            Impl._construct(self, other._home, other._reel_radius, other._counts_per_turn,
                            other._period, other._noise, other._seed,
                            other._scales if deviated else None,
                            other._offsets if deviated else None,
                            other._true_home if deviated else None, converter=converter)

        @property
        def resolution(self) -> float:
            """Δ, the cable length of one count (m)."""
            return self._resolution

        def _counts(self, lengths):
            return encoder_counts(lengths, self._home, self._resolution)

        def _read(self, lengths):
            """The deviated encoders' reading of `lengths` (`drum_readings`)."""
            return drum_readings(lengths, self._true_home, self._home, self._resolution,
                                 self._scales, self._offsets)

        def _update(self, context, discrete_state):
            lengths = self._input.Eval(context)
            if self._deviated:
                k = round(context.get_time() / self._period)
                discrete_state.set_value(self._state, self._read(
                    lengths + sample_noise(self._seed, k, self._noise, self._home.size)))
                return
            if T is float and self._noise == 0.0:  # lengths + 0: the counts of the lengths
                counts = np.round((lengths - self._home) / self._resolution)
            else:
                k = round(context.get_time() / self._period)
                counts = self._counts(lengths + sample_noise(self._seed, k, self._noise,
                                                             self._home.size))
            read = self._home + self._resolution * counts
            discrete_state.set_value(self._state, read if T is float else
                                     np.array([T(value) for value in read]))

        def _measured(self, context):
            if self._period > 0.0:
                return context.get_discrete_state(self._state).CopyToVector()
            if self._deviated:
                return self._read(self._input.Eval(context))
            return quantized_lengths(self._input.Eval(context), self._home, self._resolution)

        def _calc_lengths(self, context, output):
            output.SetFromVector(self._measured(context))

        def _calc_angles(self, context, output):
            counted = self._measured(context) - self._home
            if self._deviated:
                counted = counted - self._offsets
            output.SetFromVector(counted / self._reel_radius)

    return Impl


WinchEncoders = WinchEncoders_[None]
