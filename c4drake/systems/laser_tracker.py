"""LaserTracker: a laser tracker following a reflector on the end-effector."""

from __future__ import annotations

from pydrake.autodiffutils import AutoDiffXd
from pydrake.systems.scalar_conversion import TemplateSystem

from c4drake.systems._sampled import spherical_instrument_system

DOC = """The distance, horizontal direction and zenith angle [d, Hz, V] (m, rad, rad) of a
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


@TemplateSystem.define("LaserTracker_", T_list=(float, AutoDiffXd))
def LaserTracker_(T):
    return spherical_instrument_system(T, DOC)


LaserTracker = LaserTracker_[None]
