"""Cable faults: which single-cable losses the robot survives (its actuation redundancy).

With a cable broken, its tension is zero and its column leaves the structure matrix (eq. 4): the
remaining m − 1 cables must balance the wrench of eq. 3 on their own. The verdict at each pose is
the workspace LP's (`c4drake.model.feasibility.FeasibilityLP`), so it comes with tensions or a certificate.
"""

import dataclasses

import numpy as np

from c4drake.model.feasibility import FeasibilityLP, check_tension_limits
from c4drake.model.wrench import PAPER_MASS, required_wrench


@dataclasses.dataclass
class CableLossStudy:
    """Per lost cable k (and with none lost), the tension margin s* (N) at each pose.

    margins[k, i] is s* at pose i with cable k broken (row m: all cables intact); the pose holds
    its load when s* ≥ 0.
    """

    positions: np.ndarray
    cable_names: tuple
    margins: np.ndarray

    @property
    def survives(self) -> np.ndarray:
        """(m,) True where the robot holds the load at every pose with that cable lost."""
        return np.all(self.margins[:-1] >= 0.0, axis=1)

    @property
    def feasible_fraction(self) -> np.ndarray:
        """(m + 1,) fraction of the poses that stay feasible, per lost cable (last: none lost)."""
        return np.mean(self.margins >= 0.0, axis=1)

    def table(self) -> str:
        lines = ["lost cable   poses held   min tension margin (N)"]
        for name, fraction, margin in zip((*self.cable_names, "none"), self.feasible_fraction,
                                          self.margins.min(axis=1)):
            lines.append(f"{name:>10}   {100 * fraction:8.1f} %   {margin:14.1f}")
        return "\n".join(lines)


def single_cable_loss(geometry, positions, wrench=None, t_min=0.0, t_max=10_000.0):
    """The tension margin along `positions` (N, 3) with each cable lost in turn (and none).

    `wrench` is what the cables must supply (J T = w, eq. 3; default: the paper's 1000 N load);
    `t_min`, `t_max` one value each or one per cable (the lost cable's are dropped with it).
    """
    positions = np.atleast_2d(np.asarray(positions, dtype=float))
    w = required_wrench(PAPER_MASS) if wrench is None else np.asarray(wrench, dtype=float)
    m = geometry.num_cables
    t_min, t_max = check_tension_limits(t_min, t_max, m)
    Js = geometry.jacobians(positions)
    full = FeasibilityLP(m, t_min, t_max)
    uniform = FeasibilityLP(m - 1, t_min, t_max) if np.ndim(t_min) == 0 else None
    margins = np.empty((m + 1, len(positions)))
    for k in range(m):
        keep = np.arange(m) != k
        reduced = uniform if uniform is not None else FeasibilityLP(m - 1, t_min[keep],
                                                                    t_max[keep])
        margins[k] = [reduced.solve(J[:, keep], w).margin for J in Js]
    margins[m] = [full.solve(J, w).margin for J in Js]
    return CableLossStudy(positions, tuple(geometry.cable_names), margins)
