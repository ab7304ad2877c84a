"""Find which physical effect the model is missing, from one or more measured runs.

First the runs' channels are checked against each other (attitude against the integral of
the body rates, depth against vertical motion and a second depth column): a channel that
disagrees is named and left out of the fit (--trust-all or --channels override that).

Every candidate effect (the built-ins of docs/spec.md section 6 and any user effect of
section 11) is fitted on its own by weighted least squares of the simulated against the
measured channels over all runs at once (exact Jacobians, bounds, standard errors; only
the parameters the runs determine), ranked by BIC and marked significant, and flagged
IMPLAUSIBLE when a value sits at its bound or outside what the physics allows; effects
are then selected stepwise until nothing more is significant. Then the final model is
tested against each run's sensor noise (residual size, whiteness, correlation with the
inputs): "explained" only when every measured channel is at the noise; otherwise the
verdict names the channels, the windows and what the residual looks like, and does not
present the selected effects as the whole answer. With two or more different runs the
selection is checked on the last run, fitted without it. Prints a verdict in plain words
(or, with --json, only the docs/spec.md section 7 report on stdout) and writes
DIR/diagnosis.json, DIR/verdict.txt, DIR/rmse_steps.png (the error falling with each
added effect), DIR/trajectories_<run>.png and DIR/xy.png (before and after).

Real runs (docs/validation.md, "Real runs"): --param NAME / --grey-box add the vehicle's
own parameters as candidates (grey box, docs/spec.md section 10), --segments S fits
segments of about S s restarted from the measured state (multiple shooting) and reports
the free-run fit % of the whole runs, --loss huber weighs outliers linearly, --channels
picks the channels fitted, and --validate RUN... simulates runs left out of the fit
(docs/spec.md section 7, ``validation``).

Runs whose rotation cannot be simulated (torque commands at a controller's limit, a simulated
roll or pitch that runs away; --attitude auto, the default) are diagnosed with the translation
driven by the measured attitude (docs/spec.md section 14): the translational vehicle parameters
but the quadratic drag, a constant body force, the DVL's offset, the command delay and the
thrusters' dead zone refined, the quadratic drag per axis, a thruster lag, a weaker reverse
thrust and a supply that sags under the thrusters' load as candidates, 20-s segments, unless options say
otherwise; ``method`` in the report says so, and the verdict names the fitted
parameters the runs cannot tell apart.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

from .options import (add_effect_file_argument, add_fit_arguments, add_out_argument, add_vehicle_argument,
                      load_run_vehicle_option, output_directory)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("runs", metavar="RUN", nargs="+", help="run file(s) (CSV, docs/spec.md section 5)")
    add_vehicle_argument(parser)
    add_effect_file_argument(parser)
    parser.add_argument("--effects", metavar="a,b,...", default=None,
                        help="candidate effects (default: every effect of the vehicle's model: the "
                             "built-ins of docs/spec.md section 6, then its user effects; an empty list is "
                             "an error)")
    parser.add_argument("--json", action="store_true",
                        help="print only the diagnosis report (JSON) on stdout")
    add_out_argument(parser, None, "report and figures (default: results/diagnose/<first run>)")
    parser.add_argument("--no-figures", action="store_true", help="write the report only")
    parser.add_argument("--significant-only", action="store_true",
                        help="faster stepwise rounds: refit only the candidates still significant in "
                             "the round before (default: every remaining candidate, which finds "
                             "effects masked by another)")
    add_fit_arguments(parser, "as a candidate")
    parser.add_argument("--refine", metavar="a,b,...", action="append", default=None,
                        help="effects or vehicle parameters fitted in every model before any candidate is "
                             "tried (the model structure you fix, as MATLAB's greyest frees parameters); "
                             "'grey-box' stands for the --grey-box parameters; 'none' refines nothing "
                             "(default: chosen from the runs, docs/validation.md 'The method')")


def candidate_effects(text: str | None, known) -> list[str]:
    """The effects of ``--effects a,b,...``: every one of ``known`` when the option is not given.

    An empty value names none, which is refused: it used to mean all of them, the
    opposite of what it says.
    """
    from ..common.errors import OdinError

    if text is None:
        return list(known)
    names = [name.strip() for name in text.split(",") if name.strip()]
    if not names:
        raise OdinError(f"--effects {text!r} names no effect; give a,b,... (known: {', '.join(known)}) or leave "
                        "the option out for every effect")
    return names


class ProgressLines:
    """A progress callback: the terminal's ``bar``, or for a stderr that is not a terminal (a log
    file, a notebook's ``!`` command; ``bar`` None) a line at most every :attr:`interval` s, none
    for work that ends sooner, where a bar's carriage returns would pile up in one line."""

    #: Seconds between two lines.
    interval = 20.0

    def __init__(self, what: str, unit: str, bar=None):
        self.what, self.unit, self.bar = what, unit, bar
        self.done, self.start = 0, time.monotonic()
        self.last = self.start

    def __call__(self, label: str) -> None:
        """One more step done, ``label`` the step's name."""
        if self.bar is not None:
            self.bar.set_postfix_str(label)
            self.bar.update(1)
            return
        self.done += 1
        now = time.monotonic()
        if now - self.last >= self.interval:
            self.last = now
            # A long label's end says the step (a fold's "without run_3"), its start the stage.
            label = label if len(label) <= 60 else label[:28] + " ... " + label[-27:]
            try:
                print(f"{self.what}: {self.unit} {self.done} done ({label}); {now - self.start:.0f} s",
                      file=sys.stderr, flush=True)
            except OSError:  # a reader gone (``2>&1 | head``): the work goes on, its lines do not
                self.interval = float("inf")


def run(args: argparse.Namespace) -> int:
    from tqdm import tqdm

    from ..api import diagnose
    from ..api.identify import diagnosis_fits
    from ..model.dynamics import OdinModel
    from ..validation.runs.run_file import read_run

    from ..validation.fitting.parameters import default_candidates

    runs = [read_run(path) for path in args.runs]
    vehicle = load_run_vehicle_option(args, runs)
    validate = [read_run(path) for path in args.validate]
    known = OdinModel(vehicle).effect_names
    effects = candidate_effects(args.effects, known) if args.effects is not None else None  # None: chosen
    total = diagnosis_fits(runs, effects if effects is not None else default_candidates(known), args.params)
    # tqdm's monitor thread would keep the folds from forking (a process with threads must not fork).
    tqdm.monitor_interval = 0
    terminal = sys.stderr.isatty()
    with tqdm(total=total, desc="diagnose", unit="fit", file=sys.stderr, leave=False, disable=not terminal) as bar:
        progress = ProgressLines("diagnose", "fit", bar if terminal else None)

        diagnosis = diagnose(runs, validate, vehicle, effects=effects, params=args.params, grey_box=args.grey_box,
                             refine=args.refine, segments=args.segments, loss=args.loss, channels=args.channels,
                             trust_all=args.trust_all, significant_only=args.significant_only,
                             attitude=args.attitude, progress=progress, parallel=True)
    out = Path(args.out) if args.out else Path("results") / "diagnose" / runs[0].name
    written = _write(args, out, diagnosis, runs + validate)
    if args.json:
        print(json.dumps(diagnosis.report(written), indent=2))
        print(f"wrote {out}", file=sys.stderr)
        return 0
    print(diagnosis.summary(written))
    print(f"wrote {out}/diagnosis.json, verdict.txt" + ("" if args.no_figures else " and figures")
          + (", fitted_vehicle.yaml" if written is not None else ""))
    return 0


def _write(args: argparse.Namespace, out: Path, diagnosis, runs) -> str | None:
    """Write the diagnosis's files into ``out``; returns the fitted vehicle file written, if any."""
    from ..common.fileio import write_json, write_text
    from ..validation.diagnosis.figures import write_diagnosis

    fitted = diagnosis.fitted_vehicle()
    written = str(out / "fitted_vehicle.yaml") if fitted is not None else None
    with output_directory(args, out) as stage:
        if fitted is not None:
            fitted.save(stage / "fitted_vehicle.yaml", directory=out)
        if args.no_figures:
            write_json(stage / "diagnosis.json", diagnosis.report(written))
            write_text(stage / "verdict.txt", diagnosis.verdict(written) + "\n")
        else:
            write_diagnosis(diagnosis, runs, stage, written)
    return written
