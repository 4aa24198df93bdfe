"""How wrong the point pulley is for a 50 m C4: along a path, the cable lengths of swivelling
pulleys of radius r (`c4drake.model.pulleys`) against the point pulleys' (`C4Geometry`), and
where a robot with such pulleys goes when it is given the point pulleys' lengths (its forward
kinematics with pulleys of those lengths).

Two ways of giving the lengths: `raw`, the point model's ‖a_k − b_k‖ measured from the anchor
(the pulley's incoming tangent point); `homed`, the same after the winches were zeroed at the
path's first pose (the encoders' offsets set there, as a homing routine does), which cancels
what the arcs add there. Twelve lengths over-determine the pose: the pose given is the
least-squares one (`forward_kinematics_with_pulleys`) and `residual` what no pose takes up
(stretch and tension error in the cables): a kinematic answer, as a real robot's elastic cables
would weight each cable by its stiffness EA/L and let those given too long go slack. Straight,
rigid cables; pulleys per `default_swivel_axes` unless another `PulleyConfig` axis is given; the
homed errors are those of homing at the path's start (another home gives others).

With the C4's vertical default axes, the largest values along each path (`table` of
`pulley_error_study()`, 25–35 s): ΔL the cable length difference L_pulley − L_point of the upper
(1a … 4b) / lower (5 … 8) cables (each cable's largest |ΔL|, the largest over the group); P
the position error ‖ΔP‖; tilt the rotation's angle; tip the nozzle tip's error (0.8 m below P,
position and tilt together); resid. the RMS length mismatch left; the homed pose's tilt, tip and
residual. The circles: R = 15 m about the frame's axis, the paper's tension study's at z = 5 m
with the lower pulleys at h = 3 m, its controller study's (`diagrams/paper_circle.yaml`) at
z = 3 m, h = 0.

| path            | r (m) | ΔL raw    | ΔL homed     | P raw | P homed | tilt | tip   | resid. |
|-----------------|-------|-----------|--------------|-------|---------|------|-------|--------|
| circle z 5, h 3 | 0.05  | 117 /  35 |  35.6 /  4.0 |   117 |    23.9 |   26 |  43.7 |    6.8 |
| circle z 5, h 3 | 0.10  | 235 /  71 |  71.3 /  8.0 |   234 |    47.7 |   52 |  87.5 |   13.7 |
| circle z 5, h 3 | 0.15  | 353 / 106 | 107.1 / 12.2 |   351 |    71.5 |   77 | 131.3 |   20.6 |
| circle z 5, h 3 | 0.25  | 589 / 178 | 178.9 / 20.8 |   583 |   118.9 |  128 | 218.9 |   34.8 |
| circle z 3, h 0 | 0.05  | 119 /  38 |  35.3 /  5.7 |   116 |    24.9 |   25 |  44.2 |    6.8 |
| circle z 3, h 0 | 0.10  | 238 /  76 |  70.6 / 11.4 |   232 |    49.7 |   50 |  88.5 |   13.7 |
| circle z 3, h 0 | 0.15  | 357 / 115 | 106.0 / 17.3 |   348 |    74.5 |   75 | 132.8 |   20.7 |
| circle z 3, h 0 | 0.25  | 597 / 192 | 177.0 / 29.4 |   577 |   124.1 |  124 | 221.4 |   34.8 |
| house print     | 0.05  | 105 /  31 |   9.5 /  0.7 |   119 |     5.5 |    7 |  11.2 |    1.9 |
| house print     | 0.10  | 210 /  62 |  19.0 /  1.5 |   237 |    11.1 |   14 |  22.5 |    3.8 |
| house print     | 0.15  | 315 /  94 |  28.5 /  2.3 |   355 |    16.7 |   21 |  33.8 |    5.8 |
| house print     | 0.25  | 526 / 157 |  47.7 /  3.9 |   590 |    28.1 |   36 |  56.6 |    9.7 |

(mm; tilt in mrad.) Everything grows in proportion to r. Raw, the arcs r β (β = 133°–158° on the
upper pulleys along the circles, 93°–100° on the lower) lengthen every cable the robot needs,
and the least-squares pose sits ≈ 2.3 r off. Homed, what is left is how much β and the exit
point change along the path: up to 0.7 r on the upper cables of the 15 m circles (their wrap
angles change by up to 24° between the near and the far side), 0.2 r over the house's 8 × 6 m
(8°); the end-effector then tilts, by ≈ 0.5 mrad per mm of radius on the circles (0.14 on the
house), to share the mismatch among the twelve cables. No real sheave makes the point pulley a
millimetre model of the C4.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np

from c4drake.model.geometry import C4Geometry
from c4drake.model.kinematics import NOT_CONVERGED
from c4drake.model.pulleys import (PulleyConfig, cable_lengths_with_pulleys,
                                   forward_kinematics_with_pulleys)
from c4drake.printing.gcode import read_gcode
from c4drake.printing.planning import plan_print
from c4drake.scenario import load_scenario

#: The pulley radii of the study (m, to the rope's centre line): 0.05 m a small sheave; 0.1 and
#: 0.15 m sheaves of D/d = 25 and 38 for an 8 mm steel rope, the usual range for running steel
#: ropes (a guide value); 0.25 m a large one.
RADII = (0.05, 0.1, 0.15, 0.25)
DIAGRAMS = Path(__file__).resolve().parent.parent.parent / "diagrams"
#: The nozzle tip relative to P (m, the printing default).
NOZZLE = np.array([0.0, 0.0, -0.8])


@dataclasses.dataclass
class PulleyError:
    """One path, one pulley radius, N poses: `positions` (N, 3) and the lower pulleys'
    `pulley_heights` (N,); `length_difference` L_pulley − L_point (N, m, m) and
    `homed_length_difference` (less its value at the first pose); for each way of giving the
    lengths (`raw`, `homed`): `pose_error` (N, 3, m), `tilt` (N, rad, the rotation's angle),
    `tip_error` (N, 3, m; the nozzle tip at `NOZZLE` from P) and `residual` (N, m, the RMS of
    the lengths no pose fits); NaN where the forward kinematics did not converge."""

    name: str
    radius: float
    positions: np.ndarray
    pulley_heights: np.ndarray
    length_difference: np.ndarray
    homed_length_difference: np.ndarray
    pose_error: dict
    tilt: dict
    tip_error: dict
    residual: dict

    def summary(self) -> dict:
        """The largest values along the path, in mm and mrad: per cable |ΔL| (raw, homed) and
        the position, tilt, tip and residual of each way."""
        out = {"name": self.name, "radius": self.radius,
               "length_mm": 1e3 * np.abs(self.length_difference).max(axis=0),
               "homed_length_mm": 1e3 * np.abs(self.homed_length_difference).max(axis=0)}
        for way in ("raw", "homed"):
            out[f"{way}_pose_mm"] = 1e3 * np.linalg.norm(self.pose_error[way], axis=1).max()
            out[f"{way}_tilt_mrad"] = 1e3 * self.tilt[way].max()
            out[f"{way}_tip_mm"] = 1e3 * np.linalg.norm(self.tip_error[way], axis=1).max()
            out[f"{way}_residual_mm"] = 1e3 * self.residual[way].max()
        return out


def circle_path(centre=(0.0, 0.0, 5.0), radius=15.0, samples=360):
    """Positions (N, 3) around the circle, from θ = 0."""
    theta = 2.0 * np.pi * np.arange(samples) / samples
    centre = np.asarray(centre, dtype=float)
    return centre + radius * np.column_stack([np.cos(theta), np.sin(theta),
                                              np.zeros(samples)])


def house_path(samples=1000, scenario=DIAGRAMS / "house_print.yaml",
               toolpath=DIAGRAMS / "house.gcode"):
    """The house print's planned end-effector positions (N, 3) and lower-pulley heights (N,)
    at `samples` times over the whole plan (`plan_print` of the scenario's robot)."""
    s = load_scenario(scenario, check_motion=False)
    plan = plan_print(read_gcode(toolpath), s.geometry, s.plant.mass, s.plant.cg_offset,
                      s.allocator.t_min, s.allocator.t_max, s.printing)
    t = np.linspace(0.0, plan.trajectory.duration(), samples)
    return plan.trajectory.evaluate(t)[0], plan.pulley_heights(t)


def _rotation_angle(R) -> float:
    """The angle of the rotation R (rad), accurate near zero."""
    axial = np.array([R[2, 1] - R[1, 2], R[0, 2] - R[2, 0], R[1, 0] - R[0, 1]])
    return float(np.arctan2(0.5 * np.linalg.norm(axial), 0.5 * (np.trace(R) - 1.0)))


def path_error(name, positions, pulley_heights, radius, geometry=None,
               swivel_axis=None) -> PulleyError:
    """`PulleyError` of pulleys of `radius` (m) along `positions` (N, 3), level end-effector,
    with the lower pulleys at `pulley_heights` (one or N) on `geometry` (default C4)."""
    geometry = geometry or C4Geometry()
    positions = np.asarray(positions, dtype=float)
    heights = np.broadcast_to(np.asarray(pulley_heights, dtype=float), positions.shape[:1])
    pulleys = PulleyConfig(radius=radius, swivel_axis=swivel_axis)
    n, m = len(positions), geometry.num_cables
    point, pulley = np.empty((n, m)), np.empty((n, m))
    robots = {}
    for h in np.unique(heights):
        robots[h] = geometry.with_lower_pulley_heights(h)
        at = heights == h
        point[at] = [robots[h].cable_lengths(p) for p in positions[at]]
        pulley[at] = cable_lengths_with_pulleys(robots[h], pulleys, positions[at])
    difference = pulley - point
    homed = difference - difference[0]
    given = {"raw": point, "homed": point + difference[0]}
    pose, tilt, tip, residual = {}, {}, {}, {}
    for way, lengths in given.items():
        pose[way], tip[way] = np.empty((n, 3)), np.empty((n, 3))
        tilt[way], residual[way] = np.empty(n), np.empty(n)
        for i in range(n):
            fk = forward_kinematics_with_pulleys(robots[heights[i]], pulleys, lengths[i],
                                                 guess=(positions[i], np.eye(3)),
                                                 tolerance=np.inf)
            lost = np.nan if fk.status == NOT_CONVERGED else 0.0
            pose[way][i] = fk.position - positions[i] + lost
            tip[way][i] = pose[way][i] + (fk.rotation - np.eye(3)) @ NOZZLE
            tilt[way][i] = _rotation_angle(fk.rotation) + lost
            residual[way][i] = np.sqrt(np.mean(fk.residual ** 2)) + lost
    return PulleyError(name, float(radius), positions, np.array(heights), difference, homed,
                       pose, tilt, tip, residual)


def pulley_error_study(radii=RADII, circle_samples=360, house_samples=1000):
    """`PulleyError` for each radius on the paper's tension-study circle (centre (0, 0, 5) m,
    R = 15 m, lower pulleys at 3 m: section 2.2, `diagrams/conventions.md`), its controller
    study's (`diagrams/paper_circle.yaml`: z = 3 m, lower pulleys at 0 m) and the house print
    (`diagrams/house_print.yaml`, `diagrams/house.gcode`): a list per path name."""
    house, house_heights = house_path(house_samples)
    paths = {"circle z 5, h 3": (circle_path((0.0, 0.0, 5.0), 15.0, circle_samples), 3.0),
             "circle z 3, h 0": (circle_path((0.0, 0.0, 3.0), 15.0, circle_samples), 0.0),
             "house print": (house, house_heights)}
    return {name: [path_error(name, positions, heights, r) for r in radii]
            for name, (positions, heights) in paths.items()}


def table(study) -> str:
    """The study as the module docstring's Markdown table."""
    lines = ["| path            | r (m) | ΔL raw    | ΔL homed     | P raw | P homed | tilt | tip   "
             "| resid. |",
             "|-----------------|-------|-----------|--------------|-------|---------|------|-------"
             "|--------|"]
    for name, errors in study.items():
        for e in errors:
            s = e.summary()
            raw, homed = s["length_mm"], s["homed_length_mm"]
            lines.append(
                f"| {name:<15} | {e.radius:.2f}  | {raw[:8].max():3.0f} / {raw[8:].max():3.0f} | "
                f"{homed[:8].max():5.1f} / {homed[8:].max():4.1f} | {s['raw_pose_mm']:5.0f} | "
                f"{s['homed_pose_mm']:7.1f} | {s['homed_tilt_mrad']:4.0f} | "
                f"{s['homed_tip_mm']:5.1f} | {s['homed_residual_mm']:6.1f} |")
    return "\n".join(lines)
