"""`c4drake linearize SCENARIO.yaml --at X Y Z`: closed-loop poles at a workspace point."""

from __future__ import annotations

from pathlib import Path

import numpy as np

HELP = ("Linearise the scenario's closed loop regulating to a fixed point (Drake's Linearize "
        "through plant, computed torque and tension allocator; the zero-order-hold map for "
        "sampled control) and print its poles, damping ratios and stability margin.")


def add_arguments(parser):
    parser.add_argument("scenario", type=Path, help="scenario YAML file")
    parser.add_argument("--at", nargs=3, type=float, required=True, metavar=("X", "Y", "Z"),
                        help="desired position of the end-effector centre, m")
    parser.add_argument("--set", dest="overrides", default=None, metavar="YAML",
                        help="YAML overrides, e.g. '{plant: {model: elastic}, controller: "
                             "{period: 0.001}}'")


def run(args) -> int:
    from c4drake import analysis as an
    from c4drake.scenario import load_scenario

    scenario = load_scenario(args.scenario, args.overrides)
    system = an.linearize_closed_loop(scenario, args.at)
    poles = np.linalg.eigvals(system.A())
    poles = poles[np.lexsort((poles.imag, poles.real))]
    period = system.time_period()
    discrete = period > 0.0
    margin = an.stability_margin(poles, discrete)
    plant = scenario.plant
    print(f"{args.scenario}: {plant.model} plant, "
          + (f"sampled every {period:g} s" if discrete else "continuous control")
          + f", ω_n = {scenario.controller.omega_n:g} rad/s, ζ = {scenario.controller.zeta:g}, "
          f"at {tuple(args.at)} m: {len(poles)} states")
    zetas = an.damping_ratios(poles, period)
    label = "z" if discrete else "s (1/s)"
    print(f"  {'pole ' + label:>36}  {'|pole|':>10}  {'damping ratio':>13}")
    for pole, zeta in zip(poles, zetas):
        print(f"  {pole.real:17.6g} {pole.imag:+17.6g}j  {abs(pole):10.6g}  {zeta:13.4f}")
    name = "spectral radius" if discrete else "largest real part"
    verdict = "stable" if an.is_stable(margin, discrete) else "NOT stable"
    print(f"  {name}: {margin:.6g} → {verdict}")
    return 0
