"""Make a synthetic pool run of a schedule: the model plus hidden effects, noisy sensors.

Writes DIR/run.csv (docs/spec.md section 5: measured x, y at 2 Hz, z and attitude at 10 Hz,
commanded thrusts at 10 Hz, the planned wrench; the run is named after DIR) and, beside
it, DIR/run.truth.yaml with the hidden truth (effects, seed, noise, feedback); never the
truth in the run. Example: odin-ocp synth problems/surge_15N.yaml --effect drag:surge=1.4
--effect current:cx=0.02,cy=-0.01 --feedback yaw --seed 3 --out runs/surge

--channels, --rates and --pwm-voltage shape the run like a real vehicle's log: e.g. body rates
at 200 Hz, depth and attitude at 10 Hz, no x and y, the commands as pulse widths
(docs/validation.md section 8).
"""

from __future__ import annotations

import argparse
from pathlib import Path

from .options import (add_effect_file_argument, add_out_argument, add_vehicle_argument, load_vehicle_option,
                      output_directory, seed_number)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("schedule", metavar="SCHEDULE", help="schedule file (YAML or CSV)")
    add_vehicle_argument(parser)
    add_effect_file_argument(parser)
    parser.add_argument("--effect", action="append", default=[], metavar="NAME:param=value,...",
                        help="hidden effect (docs/spec.md section 6 names, or a user effect of --effect-file), e.g. drag:surge=1.4 or "
                             "thruster_gain:g3=0.8; repeat for several")
    parser.add_argument("--noise", choices=("default", "none"), default="default",
                        help="sensor noise (default: 3 cm video x, y; 1 cm depth; 0.2 deg attitude)")
    parser.add_argument("--seed", type=seed_number, default=0, help="noise seed (default 0)")
    parser.add_argument("--feedback", default="", metavar="LOOPS",
                        help="feedback loops in the truth: none (the default), yaw, depth (depth, roll, pitch) "
                             "or yaw,depth")
    parser.add_argument("--channels", default=None, metavar="a,b,...",
                        help="write only these channels, as a real vehicle logs them, e.g. p,q,r,z,phi,theta,psi "
                             "(x y z phi theta psi u v w p q r; default: the six pose channels)")
    parser.add_argument("--rates", default=None, metavar="CH=HZ,...",
                        help="sample rate of some channels, Hz, e.g. p=200,q=200,r=200,z=10 (default: each "
                             "sensor's: gyro p q r 200 Hz, DVL u v w 5 Hz, depth and attitude 10 Hz, video 2 Hz)")
    parser.add_argument("--pwm-voltage", type=float, default=None, metavar="V",
                        help="record the commands as pwm_1..pwm_n through the vehicle's command tables at "
                             "this supply voltage (the vehicle needs thrusters.commands)")
    add_out_argument(parser, None, "run, its hidden truth and figure (default: results/synth_<schedule name>)")
    parser.add_argument("--figure", action="store_true",
                        help="also write DIR/run.png (measured and true states, the recorded wrench)")


def run(args: argparse.Namespace) -> int:
    from ..api.runs import synthesize, synthetic_summary, write_synthetic
    from ..model.schedule import load_schedule
    from ..validation.runs.synthetic import parse_effects, parse_rates

    vehicle = load_vehicle_option(args)
    schedule = load_schedule(args.schedule)
    effects = parse_effects(args.effect, vehicle)
    loops = [f.strip() for f in args.feedback.split(",") if f.strip()]
    channels = [c.strip() for c in args.channels.split(",") if c.strip()] if args.channels is not None else None
    out = Path(args.out) if args.out else Path("results") / f"synth_{schedule.name}"
    run_data = synthesize(schedule, vehicle, effects=effects, noise=args.noise, seed=args.seed, feedback=loops,
                          name=out.resolve().name, channels=channels, pwm_voltage=args.pwm_voltage,
                          rates=parse_rates(args.rates) if args.rates is not None else None)
    with output_directory(args, out) as stage:
        written = write_synthetic(run_data, stage, vehicle, figure=args.figure, schedule_name=schedule.name)
    print(synthetic_summary(run_data))
    print(f"wrote {', '.join(str(out / name) for name in written[:-1])} and {out / written[-1]}")
    return 0
