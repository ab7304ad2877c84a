"""Fit named effects to measured runs and write a vehicle file with them added.

The effects (docs/spec.md section 6 names) are fitted by weighted least squares over
all the runs at once, on top of the vehicle given with --vehicle (whose own effects
stay in), added one at a time in the order a diagnosis adds them, so that fit and
diagnose give the same numbers for the same effects. Only the parameters the runs
determine are fitted; the others keep their values and are listed. Channels the sensor
checks distrust (a fused attitude the rates do not integrate to) are left out, as diagnose
leaves them out, and named on stderr (--trust-all, --channels). An effect the runs
do not support (it lowers the BIC by less than 10) is left out and named on stderr; a
fit that stops before converging writes nothing (exit 1). Inputs beyond the vehicle's
limits and fitted values that are not physics (at a bound, or outside what the physics
allows) are warned about on stderr. The vehicle is the one the runs record (or
--vehicle, which must be the same vehicle). The vehicle file written holds the effects
and, under 'fitted', the list of fits that made it (the earlier ones of a refitted
vehicle kept), each with its date, values, standard errors, their correlation (what
solve --uncertainty reads, docs/spec.md section 8) and runs; every other
command takes it with --vehicle.

Grey box (docs/validation.md, "Real runs"): --param NAME fits a vehicle parameter by its
docs/spec.md section 10 name (drag.linear.roll, inertia.pitch, cb_offset.z ...) from the
vehicle's value, --grey-box every one the rotational equations depend on; the parameters
are refined together first, then the effects added on top, and the fitted values are
written into the vehicle's own fields. --segments S fits segments of about S s restarted
from the measured state (multiple shooting), --loss huber weighs outliers linearly,
--channels picks the channels fitted; with --segments or --validate RUN... the free-run
fit % of the fitted and the left-out runs is printed.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from .options import (add_effect_file_argument, add_fit_arguments, add_out_argument, add_vehicle_argument,
                      fit_options, grey_parameters, load_run_vehicle_option, output_directory)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("runs", metavar="RUN", nargs="+", help="run file(s) (CSV, docs/spec.md section 5)")
    parser.add_argument("--effect", metavar="NAME", action="append", default=[],
                        help="effect to fit (repeat for several): a built-in of docs/spec.md "
                             "section 6 (drag, current, thruster_gain, ...) or a user effect's name; "
                             "--effect, --param or --grey-box is required")
    add_fit_arguments(parser, "fitted")
    add_vehicle_argument(parser)
    add_effect_file_argument(parser)
    add_out_argument(parser, None, "fitted vehicle file DIR/fitted_vehicle.yaml "
                                   "(default: results/fit_<first run name>)")


def run(args: argparse.Namespace) -> int:
    from ..model.dynamics import OdinModel
    from ..validation.diagnosis.diagnose import fit_supported_effects
    from ..validation.fitting.parameters import FitSettings
    from ..validation.fitting.effect_fitter import checked_fit, fitted_vehicle
    from ..validation.runs.checks import input_limit_warnings, pause_warnings
    from ..validation.runs.run_file import read_run
    from ..validation.comparison.sensor_checks import check_sensors, fitted_channels
    from ..validation.diagnosis.verdict import describe_effect
    from ..validation.diagnosis.free_run import free_runs, table_lines
    from ..common.errors import OdinError
    import numpy as np

    effects = []
    for item in args.effect:
        effects += [e.strip() for e in item.split(",") if e.strip()]
    if not effects and not args.params and not args.grey_box:
        raise OdinError("fit needs something to fit: --effect NAME, --param NAME or --grey-box")
    options = fit_options(args)
    runs = [read_run(path) for path in args.runs]
    grey = grey_parameters(args, runs)
    validate = [read_run(path) for path in args.validate]
    vehicle = load_run_vehicle_option(args, runs)
    model = OdinModel(vehicle)
    settings = FitSettings(model, vehicle)
    effects = grey + settings.check(effects)
    for run_data in runs:
        for warning in input_limit_warnings(run_data, vehicle) + pause_warnings(run_data):
            print(f"odin-ocp fit: warning: {warning}", file=sys.stderr)
    trust_all = options.pop("trust_all")
    sensor_checks = [check_sensors(run, trust_all, options["channels"]) for run in runs]
    options["channels"] = fitted_channels(sensor_checks, options["channels"], trust_all)
    for checks in sensor_checks:
        for words in checks.words():
            print(f"odin-ocp fit: sensor check: {words}", file=sys.stderr)
    print(f"fitting {', '.join(effects)} to {len(runs)} run(s)...", file=sys.stderr)
    nominal, fit, order, unsupported = fit_supported_effects(runs, vehicle, effects, model=model, **options)
    checked_fit(fit)
    flags = [flag for effect in fit.effects for flag in settings.implausibility(effect, fit.params[effect])]
    fitted = fitted_vehicle(vehicle, fit)
    out = Path(args.out) if args.out else Path("results") / f"fit_{runs[0].name}"
    with output_directory(args, out) as stage:
        fitted.save(stage / "fitted_vehicle.yaml", directory=out)
    for effect in fit.effects:
        values = ", ".join(f"{p} = {v:.4g} +- {fit.stderr[effect][p]:.2g}" for p, v in fit.params[effect].items())
        print(f"{effect}: {values}")
        if fit.dropped.get(effect):
            print(f"  not determined by these runs (kept as they were): {', '.join(fit.dropped[effect])}")
        units = {short: settings.unit(settings.full_name(effect, short)) for short in fit.params[effect]}
        if effect in grey:
            print(f"  (the vehicle file has {settings.neutral(effect):.4g} {units['value']}; "
                  f"written into its own field)")
            continue
        print(f"  = {describe_effect(effect, fit.params[effect], fit.stderr[effect], units)}")
    left_out = [name for name in fit.dropped if name not in fit.effects]
    if left_out:
        print(f"not determined by these runs (kept at the vehicle's values): {', '.join(left_out)}")
    # Runs without position (a real vehicle's rates and depth) have no position RMSE to give.
    change = (f"position RMSE {nominal.position_rmse:.3f} m -> {fit.position_rmse:.3f} m; "
              if np.isfinite(nominal.position_rmse) and np.isfinite(fit.position_rmse) else "")
    print(f"{change}BIC {nominal.bic:.1f} -> {fit.bic:.1f}; effects added in the order {', '.join(order)}")
    if options["segments"] != 0 or validate:
        values = fit.values()
        lines = table_lines(free_runs(runs, vehicle, values, model=model, channels=options["channels"]),
                            "free runs of the fitted runs (nominal -> fitted):")
        if validate:
            lines += table_lines(free_runs(validate, vehicle, values, model=model, channels=options["channels"]),
                                 "validation runs left out of the fit (nominal -> fitted):")
        print("\n".join(lines))
    for flag in flags:
        print(f"odin-ocp fit: warning: not physics: {flag}; the fit is soaking up something else",
              file=sys.stderr)
    for effect, drop in unsupported.items():
        print(f"odin-ocp fit: warning: the runs do not support {effect} (it lowers the BIC by only "
              f"{drop:.1f}; a significant effect lowers it by 10 or more): not written", file=sys.stderr)
    print(f"wrote {out / 'fitted_vehicle.yaml'}")
    return 0
