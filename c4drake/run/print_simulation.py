"""The closed-loop simulation of a planned print (`c4drake.printing.planning.plan_print`).

The lower pulleys stay put while a layer is printed and move between layers, while the
end-effector rests at the end of the previous segment. So the print runs as one `simulate` per
segment (the travel to a layer and the layer), each with its pulley height, its piece of the
planned trajectory (with the nozzle's reaction and the hose's weight on the plant) and the
previous segment's last position as its start (at rest, orientation zero: the velocity and
attitude left at the end of a segment, of the order of the tracking error, are dropped). The
results are joined into one `SimulationResult` on the print's clock.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from c4drake.model.rigid_body import rotation_matrix
from c4drake.printing.planning import PrintPlan, clearance_segment
from c4drake.run.results import SimulationResult, SlackEvent
from c4drake.scenario import Scenario
from c4drake.run.simulation import simulate

_JOINED = ("t", "position", "desired_position", "orientation", "velocity", "desired_velocity",
           "angular_velocity", "desired_wrench", "tensions", "allocation_status",
           "applied_tensions", "measured_tensions")


def segment_scenario(scenario: Scenario, plan: PrintPlan, k: int, start=None) -> Scenario:
    """The scenario of segment k: its pulley height, its trajectory, its duration and start."""
    layer = plan.layers[k]
    trajectory = plan.trajectory.segment(layer.first_piece, layer.last_piece)
    geometry = scenario.geometry.with_lower_pulley_heights(layer.pulley_height)
    return dataclasses.replace(
        scenario, geometry=geometry, trajectory=trajectory, duration=trajectory.duration(),
        initial_position=None if start is None else [float(x) for x in start])


def simulate_print(scenario: Scenario, plan: PrintPlan, progress: bool = False,
                   layers=None) -> SimulationResult:
    """Simulate the plan segment by segment (the first `layers` segments; default all) and join
    the results; a segment that stops early (failure, interruption) ends the print there."""
    count = len(plan.layers) if layers is None else min(int(layers), len(plan.layers))
    parts, start = [], None
    for k in range(count):
        part = simulate(segment_scenario(scenario, plan, k, start), progress=progress)
        parts.append((plan.layers[k].start_time, part))
        if part.partial or len(part.t) == 0:
            break
        start = part.position[-1]
    return join_results(parts, dataclasses.replace(
        scenario, trajectory=plan.trajectory, duration=plan.trajectory.duration()))


def join_results(parts, scenario: Scenario) -> SimulationResult:
    """One SimulationResult of [(start time, result)] on the print's clock (each part's first
    sample, the previous part's last, dropped)."""
    arrays = {name: [] for name in _JOINED}
    events, slack = [], []
    for i, (offset, part) in enumerate(parts):
        keep = slice(1 if i else 0, None)
        for name in _JOINED:
            value = getattr(part, name)
            arrays[name].append((value + offset if name == "t" else value)[keep])
        events += [dataclasses.replace(e, time=e.time + offset) for e in part.events]
        slack += [SlackEvent(e.time + offset, e.cable, e.slack) for e in part.slack_events]
    joined = {name: np.concatenate(v) for name, v in arrays.items()}
    last = parts[-1][1]
    return SimulationResult(
        **{name: joined[name] for name in _JOINED}, slack_events=slack, scenario=scenario,
        wall_time=sum(p.wall_time for _, p in parts), num_steps=sum(p.num_steps for _, p in parts),
        events=sorted(events, key=lambda e: (e.time, e.kind, e.cable)), partial=last.partial,
        message=last.message)


def nozzle_error(result: SimulationResult, nozzle_offset) -> np.ndarray:
    """(N, 3) desired minus actual nozzle tip: (q_d + c) − (q + R c), c the tip's offset."""
    c = np.asarray(nozzle_offset, dtype=float)
    actual = result.position + np.array([rotation_matrix(rpy) @ c for rpy in result.orientation])
    return result.desired_position + c - actual


def layer_errors(result: SimulationResult, plan: PrintPlan, nozzle_offset) -> list[dict]:
    """Per segment: peak and RMS nozzle error (m) over the samples where it prints, and the
    peak commanded tension (N)."""
    e = np.linalg.norm(nozzle_error(result, nozzle_offset), axis=1)
    printing = plan.trajectory.printing(result.t)
    out = []
    for k, layer in enumerate(plan.layers):
        inside = (result.t >= layer.start_time) & (
            result.t <= layer.start_time + layer.print_time)
        on = inside & printing
        out.append({"peak_nozzle_error": float(e[on].max()) if on.any() else None,
                    "rms_nozzle_error": float(np.sqrt(np.mean(e[on] ** 2))) if on.any()
                    else None,
                    "peak_tension": float(result.tensions[inside].max()) if inside.any()
                    else None,
                    "min_tension": float(result.tensions[inside].min()) if inside.any()
                    else None})
    return out

def deposit_windows(plan: PrintPlan) -> list[tuple]:
    """(start, end, layer height) of every printing piece: when the bead is laid."""
    out = []
    for k, layer in enumerate(plan.layers):
        height = 2.0 * float(plan.boxes.half[plan.boxes.segment == k, 2].max())
        for j in range(layer.first_piece, layer.last_piece):
            piece = plan.trajectory.pieces[j]
            if piece.prints:
                start = plan.trajectory.piece_start(j)
                out.append((start, start + piece.duration, height))
    return out


def replay_print(result: SimulationResult, plan: PrintPlan, nozzle_offset, bead_width,
                 meshcat=None):
    """Record a simulated print into Meshcat from its logs (as `replay_result`): the part grows
    where and when the bead is laid, the lower pulleys move between layers, the cables are
    coloured by tension, and the shortest link between the straight cables (at the simulated
    pose) and the part as planned for the segment (`print_clearances`) is drawn. Returns the
    visualiser (`write_html`)."""
    from pydrake.geometry import StartMeshcat

    from c4drake.systems.visualizer import C4Visualizer, VisualizerConfig

    t = result.t
    config = VisualizerConfig(publish_period=max(float(np.median(np.diff(t))), 1.0 / 60.0),
                              nozzle_offset=[float(x) for x in nozzle_offset],
                              bead_width=float(bead_width), trail_spacing=0.1,
                              max_trail_segments=20_000)
    visualizer = C4Visualizer(StartMeshcat() if meshcat is None else meshcat,
                              result.scenario.geometry, config,
                              np.asarray(result.desired_position, dtype=float),
                              deposit_windows(plan))
    visualizer.Reset()
    states = np.hstack([result.position, result.orientation, np.zeros((len(t), 6))])
    heights = plan.pulley_heights(t)
    next_time = -np.inf
    drawn = []
    for k in range(len(t)):
        if t[k] >= next_time or k == len(t) - 1:
            drawn.append(k)
            next_time = t[k] + 0.999 * config.publish_period
    _, links = print_clearances(result, plan, drawn)
    for k, link in zip(drawn, links):
        visualizer.Draw(states[k], result.tensions[k], lower_pulley_heights=[heights[k]] * 4,
                        desired_position=result.desired_position[k], time=t[k],
                        clearance=link)
    visualizer.PublishRecording()
    return visualizer


def print_clearances(result: SimulationResult, plan: PrintPlan, samples):
    """At the result's `samples` (indices): the clearance (m) between the straight cables at
    the simulated pose and the part as the planner checks it for the sample's segment (the
    layers before it and the whole current layer; on the travel that leads to the layer, the
    layers below it), and the shortest link (point on the cable, point on the part; None
    without a part)."""
    starts = [layer.start_time for layer in plan.layers]
    trajectory, geometry = plan.trajectory, result.scenario.geometry
    body = geometry.body_points()
    parts, leads = [], []
    for j, layer in enumerate(plan.layers):
        anchors = geometry.with_lower_pulley_heights(layer.pulley_height).anchor_points()
        parts.append(((plan.boxes.select(plan.boxes.segment < j), anchors),
                      (plan.boxes.select(plan.boxes.segment <= j), anchors)))
        first = trajectory.pieces[layer.first_piece]
        leads.append(layer.start_time + first.duration if first.kind == "travel"
                     else layer.start_time)
    clearances, links = [], []
    for k in samples:
        segment = max(int(np.searchsorted(starts, result.t[k], side="right")) - 1, 0)
        boxes, anchors = parts[segment][int(result.t[k] >= leads[segment])]
        attachments = result.position[k] + body @ rotation_matrix(result.orientation[k]).T
        d, _, on_cable, on_part = clearance_segment(attachments, anchors, boxes)
        clearances.append(d)
        links.append(None if on_cable is None else (on_cable, on_part))
    return np.array(clearances), links
