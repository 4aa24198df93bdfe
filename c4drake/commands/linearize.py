"""`c4drake linearize SCENARIO.yaml --at X Y Z`: closed-loop poles at a workspace point."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np

from c4drake.commands.harness import add_set
from c4drake.errors import InputError
from c4drake.model.tensions import NonSmoothAllocation
from c4drake.scenario import load_scenario
from c4drake.studies import linearization as an

HELP = ("Linearise the scenario's closed loop regulating to a fixed point (Drake's Linearize "
        "through plant, computed torque and tension allocator; the zero-order-hold map for "
        "sampled control) and print its poles, damping ratios and stability margin, or why "
        "there are none (a saturated or non-smooth allocation).")


def add_arguments(parser):
    parser.add_argument("scenario", type=Path, help="scenario YAML file")
    parser.add_argument("--at", nargs=3, type=float, required=True, metavar=("X", "Y", "Z"),
                        help="desired position of the end-effector centre, m")
    add_set(parser, "YAML overrides, e.g. '{plant: {model: elastic}, controller: {period: 0.001}}'")


def _refuse_outside(scenario, at) -> None:
    """InputError for a point `simulate` would refuse as a start (`Scenario.validate_motion`)."""

    try:
        dataclasses.replace(scenario, initial_position=list(at)).validate_motion()
    except InputError as e:
        reason = str(e).split(": ", 1)[-1]
        raise InputError(f"--at {' '.join(f'{v:g}' for v in at)}: {reason}") from None


def run(args) -> int:
    scenario = load_scenario(args.scenario, args.overrides)
    _refuse_outside(scenario, args.at)
    period = scenario.controller.period
    discrete = period > 0.0
    print(f"{args.scenario}: {scenario.plant.model} plant, "
          + (f"sampled every {period:g} s" if discrete else "continuous control")
          + f", ω_n = {scenario.controller.omega_n:g} rad/s, ζ = {scenario.controller.zeta:g}, "
          f"at {tuple(args.at)} m")
    try:
        system = an.linearize_closed_loop(scenario, args.at)
    except an.SaturatedPoint as e:
        print(f"  verdict: saturated, no linearisation: {e}")
        return 0
    except NonSmoothAllocation as e:
        print(f"  verdict: non-smooth, no poles: {e}")
        return 0
    poles = an.clean_poles(np.linalg.eigvals(system.A()))
    margin = an.stability_margin(poles, discrete)
    zetas = an.damping_ratios(poles, period)
    label = "z" if discrete else "s (1/s)"
    print(f"  {len(poles)} states; imaginary parts below {an.POLE_PRINT_RTOL:g} × |pole| "
          "printed as 0")
    print(f"  {'pole ' + label:>36}  {'|pole|':>10}  {'damping ratio':>13}")
    for pole, zeta in zip(poles, zetas):
        print(f"  {pole.real:17.6g} {pole.imag:+17.6g}j  {abs(pole):10.6g}  {zeta:13.4f}")
    name = "spectral radius" if discrete else "largest real part"
    verdict = "stable" if an.is_stable(margin, discrete) else "NOT stable"
    print(f"  {name}: {margin:.6g} → {verdict}")
    structure = an.point_structure(scenario, args.at)
    if structure is not None and not structure.smooth:
        names = scenario.geometry.cable_names
        print(f"  the allocation is non-smooth here ({structure.describe(names)}); the loop's "
              f"linearisations on the pieces agree to {an.PIECE_RTOL:g}, so these are its poles; "
              "the tensions are only piecewise smooth (their rows of C, D are one piece's)")
    return 0
