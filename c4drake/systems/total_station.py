"""TotalStation: a robotic total station tracking a prism on the end-effector."""

from __future__ import annotations

from pydrake.autodiffutils import AutoDiffXd
from pydrake.systems.scalar_conversion import TemplateSystem

from c4drake.systems._sampled import spherical_instrument_system

DOC = """The slope distance, horizontal direction and zenith angle [d, Hz, V] (m, rad, rad) of
    a prism on the end-effector, read by the `SphericalInstrument` `instrument` every
    `period` s and delivered `latency` s later (`DelayLine`): `valid` is 0 where the line of
    sight is blocked or the reading dropped, `time_stamp` the instant it was taken.

    @system
    name: TotalStation
    input_ports:
    - ee_state
    output_ports:
    - measurement
    - valid
    - time_stamp
    @endsystem
    """


@TemplateSystem.define("TotalStation_", T_list=(float, AutoDiffXd))
def TotalStation_(T):
    return spherical_instrument_system(T, DOC)


TotalStation = TotalStation_[None]
