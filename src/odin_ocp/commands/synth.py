"""Make a synthetic pool run of a schedule: the model plus hidden effects, noisy sensors.

Writes RUN.csv (docs/spec.md section 5: measured x, y at 2 Hz, z and attitude at 10 Hz,
commanded thrusts at 10 Hz, the planned wrench) and, beside it, RUN.truth.yaml
with the hidden truth (effects, seed, noise, feedback); never the truth in the run.
Example: odin-ocp synth problems/surge_15N.yaml --effect drag:surge=1.4
--effect current:cx=0.02,cy=-0.01 --feedback yaw --seed 3 --out runs/surge.csv
"""

from __future__ import annotations

import argparse
from pathlib import Path

from .options import add_vehicle_argument


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("schedule", metavar="SCHEDULE", help="schedule file (YAML or CSV)")
    add_vehicle_argument(parser)
    parser.add_argument("--effect", action="append", default=[], metavar="NAME:param=value,...",
                        help="hidden effect (docs/spec.md section 6 names), e.g. drag:surge=1.4 or "
                             "thruster_gain:g3=0.8; repeat for several")
    parser.add_argument("--noise", choices=("default", "none"), default="default",
                        help="sensor noise (default: 3 cm video x, y; 1 cm depth; 0.2 deg attitude)")
    parser.add_argument("--seed", type=int, default=0, help="noise seed (default 0)")
    parser.add_argument("--feedback", default="", metavar="LOOPS",
                        help="feedback loops in the truth: yaw, depth (depth, roll, pitch) or yaw,depth")
    parser.add_argument("--out", metavar="RUN.csv", required=True, help="run file to write")
    parser.add_argument("--figure", action="store_true",
                        help="also write RUN.png (measured and true states, the recorded wrench)")


def run(args: argparse.Namespace) -> int:
    import numpy as np

    from ..common.errors import OdinError
    from ..validation.runs import write_run
    from ..model.schedule import load_schedule
    from ..validation.synth import parse_effect, synthesize, write_truth
    from ..model.vehicle import load_vehicle

    vehicle = load_vehicle(args.vehicle)
    schedule = load_schedule(args.schedule)
    effects: dict[str, dict[str, float]] = {}
    for text in args.effect:
        name, params = parse_effect(text)
        effects.setdefault(name, {}).update(params)
    loops = [f.strip() for f in args.feedback.split(",") if f.strip()]
    out = Path(args.out)
    if out.suffix.lower() != ".csv":
        raise OdinError(f"--out {out}: a run file ends in .csv")
    run_data, truth = synthesize(schedule, vehicle, effects=effects, noise=args.noise, seed=args.seed,
                                 feedback=loops, name=out.stem)
    write_run(run_data, out)
    truth_file = write_truth(truth, out)
    if args.figure:
        from ..common.plots import Series, save_figure, states_figure

        measured = np.full((len(run_data.time), 12), np.nan)
        for j, channel in enumerate(("x", "y", "z", "phi", "theta", "psi")):
            measured[:, j] = run_data.measured[channel]
        series = [Series("measured", run_data.time, measured, style="-", marker="."),
                  Series("truth", run_data.time, truth["true_states"], style="--")]
        from ..model.thrusters import thrusts_to_wrench

        recorded = thrusts_to_wrench(vehicle, run_data.thrusts)  # the plan plus any loop's corrections
        save_figure(states_figure(series, run_data.time, recorded,
                                  title=f"{run_data.name}: synthetic run of {schedule.name}"),
                    out.with_suffix(".png"))
    hidden = ", ".join(f"{e}({', '.join(f'{k}={v:g}' for k, v in p.items())})" for e, p in effects.items())
    print(f"{run_data.name}: {schedule.name}, {run_data.duration:g} s, {len(run_data.time)} samples, "
          f"feedback {','.join(loops) or 'none'}, noise {args.noise}, seed {args.seed}")
    print(f"hidden effects: {hidden or 'none'}")
    print(f"wrote {out} and {truth_file}")
    return 0
