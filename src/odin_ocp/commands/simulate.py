"""Simulate a thrust schedule with the accurate (CVODES) simulator.

Writes DIR/trajectory.csv (t x y z phi theta psi u v w p q r; angles in degrees,
rates in deg/s), DIR/states.png (six states and the applied wrench) and, for
planar motions, DIR/xy.png; prints the duration and the final state. A schedule
that solve wrote is flown from the state it was designed from (designed_for.initial),
any other from rest at the origin.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

from .options import (SCHEDULE_VEHICLE, add_effect_file_argument, add_out_argument, add_vehicle_argument,
                      output_directory, positive_number, schedule_vehicle_option)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("schedule", metavar="SCHEDULE", help="schedule file (YAML or CSV)")
    add_vehicle_argument(parser, SCHEDULE_VEHICLE)
    add_effect_file_argument(parser)
    add_out_argument(parser, None, "trajectory and figures (default: results/<schedule name>)")
    parser.add_argument("--dt", type=positive_number, default=0.05, help="output grid spacing, s (default 0.05)")
    parser.add_argument("--method", choices=("cvodes", "rk4"), default="cvodes",
                        help="integrator (default: cvodes, the accurate one)")
    parser.add_argument("--no-figures", action="store_true", help="write the CSV only")


def run(args: argparse.Namespace) -> int:
    from ..model.dynamics import STATE_NAMES, OdinModel
    from ..common.plots import Series, is_planar, save_figure, states_figure, xy_figure
    from ..model.schedule import load_schedule
    from ..model.simulate import simulate

    schedule = load_schedule(args.schedule)
    vehicle = schedule_vehicle_option(args, schedule)
    schedule.check_limits(vehicle)
    model = OdinModel(vehicle)
    delay = float(model.transport_delay(model.p_nominal))
    early = schedule.compensated_delay - delay
    if abs(early) > 1e-9:
        print(f"odin-ocp simulate: warning: schedule '{schedule.name}' was advanced for a thruster delay of "
              f"{schedule.compensated_delay:g} s, vehicle {vehicle.name} has {delay:g} s (thruster_delay.d): "
              f"its thrust arrives {abs(early):g} s {'early' if early > 0 else 'late'}", file=sys.stderr)
    # From the state it was designed from (a solved schedule records it), else at rest at the origin.
    trajectory = simulate(model, schedule, x0=schedule.initial_state, dt=args.dt, method=args.method)
    out = Path(args.out) if args.out else Path("results") / schedule.name
    with output_directory(args, out) as stage:
        (stage / "trajectory.csv").write_text(trajectory.to_csv())
        if not args.no_figures:
            series = [Series(schedule.name, trajectory.time, trajectory.states)]
            save_figure(states_figure(series, trajectory.time, trajectory.wrench,
                                      title=f"{schedule.name} ({vehicle.name})"), stage / "states.png")
            if is_planar(trajectory.states):
                save_figure(xy_figure(series, title=schedule.name), stage / "xy.png")
    final = trajectory.final_state.copy()
    final[[3, 4, 5, 9, 10, 11]] = np.degrees(final[[3, 4, 5, 9, 10, 11]])
    print(f"{schedule.name}: {len(schedule.arcs)} arcs, {schedule.total_duration:g} s, vehicle {vehicle.name}")
    units = ["m"] * 3 + ["deg"] * 3 + ["m/s"] * 3 + ["deg/s"] * 3
    print("final state: " + ", ".join(f"{n} = {v:.4f} {u}" for n, v, u in zip(STATE_NAMES, final, units)))
    print(f"wrote {out}/trajectory.csv")
    return 0
