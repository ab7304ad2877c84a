"""Fit named effects to measured runs and write a vehicle file with them added.

The effects (docs/spec.md section 6 names) are fitted together by weighted least squares
over all the runs at once, on top of the vehicle given with --vehicle (whose own
effects stay in). Only the parameters the runs determine are fitted; the others
keep their values and are listed. The vehicle file written holds the effects and,
under 'fitted', the fitted values, their standard errors and the runs they come
from; every other command takes it with --vehicle.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from .options import add_out_argument, add_vehicle_argument, output_directory


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("runs", metavar="RUN", nargs="+", help="run file(s) (CSV, docs/spec.md section 5)")
    parser.add_argument("--effect", metavar="NAME", action="append", required=True,
                        help="effect to fit (repeat for several): drag, current, thruster_gain, "
                             "thruster_lag, buoyancy, yaw_moment")
    add_vehicle_argument(parser)
    add_out_argument(parser, None, "fitted vehicle file DIR/fitted_vehicle.yaml "
                                   "(default: results/fit_<first run name>)")


def run(args: argparse.Namespace) -> int:
    from ..validation.fit_parameters import effect_names
    from ..validation.identify import EffectFitter, fitted_vehicle
    from ..validation.verdict import describe_effect
    from ..validation.runs import read_run
    from ..model.vehicle import load_vehicle

    effects = []
    for item in args.effect:
        effects += [e.strip() for e in item.split(",") if e.strip()]
    effects = effect_names(effects)
    vehicle = load_vehicle(args.vehicle)
    runs = [read_run(path) for path in args.runs]
    problem = EffectFitter(runs, vehicle)
    print(f"fitting {', '.join(effects)} to {len(runs)} run(s)...", file=sys.stderr)
    nominal = problem.fit([])
    fit = problem.fit(effects, warm=nominal)
    if not fit.success:
        print(f"odin-ocp fit: warning: the optimiser stopped early ({fit.message})", file=sys.stderr)
    fitted = fitted_vehicle(vehicle, fit)
    out = Path(args.out) if args.out else Path("results") / f"fit_{runs[0].name}"
    with output_directory(args, out) as stage:
        fitted.save(stage / "fitted_vehicle.yaml")
    for effect in fit.effects:
        values = ", ".join(f"{p} = {v:.4g} +- {fit.stderr[effect][p]:.2g}" for p, v in fit.params[effect].items())
        print(f"{effect}: {values}")
        if fit.dropped.get(effect):
            print(f"  not determined by these runs (kept as they were): {', '.join(fit.dropped[effect])}")
        print(f"  = {describe_effect(effect, fit.params[effect], fit.stderr[effect])}")
    print(f"position RMSE {nominal.position_rmse:.3f} m -> {fit.position_rmse:.3f} m "
          f"(BIC {nominal.bic:.1f} -> {fit.bic:.1f})")
    if fit.bic > nominal.bic - 10:
        print(f"odin-ocp fit: warning: the runs do not support {', '.join(effects)} "
              f"(BIC {nominal.bic:.1f} -> {fit.bic:.1f}; a significant effect lowers it by 10 or more)",
              file=sys.stderr)
    print(f"wrote {out / 'fitted_vehicle.yaml'}")
    return 0
