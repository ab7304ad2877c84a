"""The whole validation loop in about 10 s, on the 4 m minimum-time surge.

Solves the minimum-time problem with the nominal model and exports its schedule;
makes a synthetic pool run of it through a hidden truth (a water current and more
drag than the model has, noisy pool sensors); compares the model with the run;
diagnoses which effect is missing; fits it (a vehicle file); redesigns the schedule
with the fitted vehicle; runs both schedules through the same hidden truth and
shows how far each stops from the target (DIR/summary.png, DIR/summary.json).
"""

from __future__ import annotations

import argparse
import sys

from .options import add_out_argument, add_vehicle_argument, seed_number


def add_arguments(parser: argparse.ArgumentParser) -> None:
    add_out_argument(parser, None, "demo's files (default: results/demo, or results/demo_user_effect "
                                   "with --chapter user-effect)")
    add_vehicle_argument(parser)
    parser.add_argument("--seed", type=seed_number, default=None, help="noise seed of the pool run (default 2007)")
    parser.add_argument("--chapter", choices=("loop", "user-effect"), default="loop",
                        help="loop: design, pool run, diagnose, fit, redesign (docs/tutorial.md); "
                             "user-effect: a run no built-in effect explains, a user effect file, "
                             "diagnose again, redesign (the tutorial's second chapter)")


def run(args: argparse.Namespace) -> int:
    from ..demo import SEED, run_demo, run_user_effect_demo, summary_text
    from ..model.vehicle import load_vehicle

    def progress(text: str) -> None:
        print(text, flush=True)

    seed = SEED if args.seed is None else args.seed
    if args.chapter == "user-effect":
        if args.vehicle:
            print("odin-ocp demo: error: --vehicle applies to the loop chapter only", file=sys.stderr)
            return 1
        out = args.out or "results/demo_user_effect"
        summary = run_user_effect_demo(out, seed=seed, progress=progress)
        print(f"\nthe dive misses by {summary['original']['miss_m']:.3f} m designed with the nominal model, "
              f"{summary['redesigned']['miss_m']:.3f} m redesigned with the fitted user effect; demo took "
              f"{summary['seconds']:.0f} s")
        print(f"wrote {out}/")
        return 0
    out = args.out or "results/demo"
    vehicle = load_vehicle(args.vehicle) if args.vehicle else None
    result = run_demo(out, seed=seed, progress=progress, vehicle=vehicle)
    print()
    print(summary_text(result))
    print(f"wrote {out}/: {', '.join(f for f in result.files if '/' not in f)} "
          f"(and compare/, diagnosis/)", file=sys.stdout)
    return 0
