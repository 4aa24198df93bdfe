"""`c4drake linearize SCENARIO.yaml --at X Y Z`: closed-loop poles at a workspace point."""

from __future__ import annotations

import dataclasses

import numpy as np

from c4drake.commands.harness import (add_out, add_scenario, add_set, frame_statement, in_frame,
                                      locked, out_path, relative_files, write_summary)
from c4drake.errors import InputError
from c4drake.io import write_text
from c4drake.model.tensions import NonSmoothAllocation
from c4drake.scenario import load_scenario
from c4drake.studies import linearization as an

HELP = ("Linearise the scenario's closed loop regulating to a fixed point (Drake's Linearize "
        "through plant, computed torque and tension allocator; the zero-order-hold map for "
        "sampled control) and print its poles, damping ratios and stability margin, or why "
        "there are none (a saturated or non-smooth allocation); writes poles.csv and "
        "summary.json. Computed-torque controllers only (certify linearises the others).")

#: Units of summary.json's keys and poles.csv's columns (besides the shared ones).
UNITS = {"at": "m", "omega_n": "rad/s", "zeta": "", "discrete": "", "verdict": "",
         "reason": "", "states": "", "damping_ratio": "", "margin_name": "",
         "stable": "", "smooth": "", "pole_print_rtol": ""}


def add_arguments(parser):
    add_scenario(parser, "scenario YAML file with a computed-torque controller, e.g. "
                         "diagrams/paper_circle.yaml")
    parser.add_argument("--at", nargs=3, type=float, required=True, metavar=("X", "Y", "Z"),
                        help="desired position of the end-effector centre, m")
    add_set(parser, "YAML overrides, e.g. '{plant: {model: elastic}, controller: {period: 0.001}}'")
    add_out(parser, "output folder for poles.csv and summary.json (default: "
                    "results/linearize_<scenario name>)")


def _refuse_outside(scenario, at) -> None:
    """InputError for a point outside the frame (`frame_statement`) or one `simulate` would
    refuse as a start (`Scenario.validate_motion`: e.g. below the lower pulleys)."""

    where = f"--at {' '.join(f'{v:g}' for v in at)}"
    geometry = scenario.geometry
    if hasattr(geometry, "frame_side") and not in_frame(geometry, *at):
        raise InputError(f"{where}: {frame_statement(geometry)}")
    try:
        dataclasses.replace(scenario, initial_position=list(at)).validate_motion()
    except InputError as e:
        reason = str(e).split(": ", 1)[-1]
        raise InputError(f"{where}: {reason}") from None


def run(args) -> int:
    out = out_path(args, f"linearize_{args.scenario.stem}")
    return locked(out, lambda: _run(args, out))  # checked and locked before any work


def _finish(out, summary, rows=None) -> int:
    """poles.csv (`rows`) and summary.json into `out`, listed on the console. The poles, their
    magnitudes and the margin are in 1/s for continuous control, in z (no unit) when sampled."""
    pole = "" if summary["discrete"] else "1/s"
    units = {**UNITS, "real": pole, "imag": pole, "magnitude": pole, "margin": pole}
    written = []
    if rows is not None:
        written.append(write_text(out / "poles.csv", "real,imag,magnitude,damping_ratio\n"
                                  + "".join(f"{r:.10g},{i:.10g},{m:.10g},{z:.10g}\n"
                                            for r, i, m, z in rows)))
    summary["files"] = relative_files(written, out) + ["summary.json"]
    written.append(write_summary(out / "summary.json", summary, units,
                                 {"poles.csv": {c: units[c] for c in ("real", "imag", "magnitude",
                                                                      "damping_ratio")}}
                                 if rows is not None else None))
    for path in written:
        print(f"  wrote {path}")
    return 0


def _run(args, out) -> int:
    scenario = load_scenario(args.scenario, args.overrides)
    kind = scenario.controller.kind
    if kind != "computed_torque":
        raise InputError(f"{args.scenario}: controller.kind = {kind!r}: linearize linearises "
                         "computed torque with its gains; for this controller use c4drake "
                         f"certify {args.scenario}, or --set '{{controller: {{kind: "
                         "computed_torque}}'")
    _refuse_outside(scenario, args.at)
    out.mkdir(parents=True, exist_ok=True)
    period = scenario.controller.period
    discrete = period > 0.0
    print(f"{args.scenario}: {scenario.plant.model} plant, "
          + (f"sampled every {period:g} s" if discrete else "continuous control")
          + f", ω_n = {scenario.controller.omega_n:g} rad/s, ζ = {scenario.controller.zeta:g}, "
          f"at {tuple(args.at)} m")
    summary = {"scenario": str(args.scenario), "plant": scenario.plant.model,
               "controller": kind, "period": period, "discrete": discrete,
               "omega_n": scenario.controller.omega_n, "zeta": scenario.controller.zeta,
               "at": list(args.at)}
    try:
        system = an.linearize_closed_loop(scenario, args.at)
    except an.SaturatedPoint as e:
        print(f"  verdict: saturated, no linearisation: {e}")
        return _finish(out, {**summary, "verdict": "saturated", "reason": str(e)})
    except NonSmoothAllocation as e:
        print(f"  verdict: non-smooth, no poles: {e}")
        return _finish(out, {**summary, "verdict": "non-smooth", "reason": str(e)})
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
    verdict = "stable" if an.is_stable(margin, discrete) else "unstable"
    print(f"  {name}: {margin:.6g} → {verdict}")
    structure = an.point_structure(scenario, args.at)
    smooth = structure is None or structure.smooth
    if not smooth:
        names = scenario.geometry.cable_names
        print(f"  the allocation is non-smooth here ({structure.describe(names)}); the loop's "
              f"linearisations on the pieces agree to {an.PIECE_RTOL:g}, so these are its poles; "
              "the tensions are only piecewise smooth (their rows of C, D are one piece's)")
    summary.update(verdict=verdict,
                   states=len(poles), margin_name=name, margin=float(margin),
                   stable=bool(an.is_stable(margin, discrete)), smooth=bool(smooth),
                   pole_print_rtol=an.POLE_PRINT_RTOL)
    return _finish(out, summary, [(p.real, p.imag, abs(p), z) for p, z in zip(poles, zetas)])
