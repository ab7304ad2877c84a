"""Compare the model with a measured run, as the seed does (docs/spec.md section 9).

Three trajectories are set side by side at the run's sample times:

- experimental: the measured pose;
- pre-theoretical: the model driven by the planned wrench (when the run has it);
- post-theoretical: the model driven by the thrusts actually applied (volts
  through the thruster model, or the commanded thrusts).

All three start from the same initial state: at rest (unless the run gives
velocities in ``u v w p q r`` columns) at a pose estimated from the first samples
(see :func:`estimate_initial_state`). The fit % is MATLAB ``compare``'s, over the
free-run horizon (a simulation from the initial state, not a one-step prediction).
Reports give positions in m and angles in deg (docs/spec.md section 7).
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field

import numpy as np

from ...common.fileio import plain_data
from ...model.dynamics import ANGLE_STATES, N_STATES, STATE_NAMES, OdinModel
from .evidence import measured_residual
from .metrics import channel_metrics, failing_windows, noise_levels
from ..runs.checks import check_run, input_limit_warnings, run_part, run_segments
from .measured_attitude import ANGULAR_CHANNELS, drives_attitude
from .simulation import simulate_run
from .sensor_checks import check_sensors
from ..runs.run_file import (MEASURED_CHANNELS, POSE_CHANNELS, Run, display_scale, unwrapped,
                             display_unit)
from ...model.vehicle import Vehicle

#: A cell of a residuals CSV row that %-formatting wrote for a NaN or an infinity.
_NON_FINITE_CELL = re.compile(r"(^|,)-?(?:nan|inf)(?=,|$)", re.MULTILINE)
#: Seconds of the run start used to estimate the initial pose (x, y come at 2 Hz).
INITIAL_WINDOW = {"x": 2.0, "y": 2.0, "z": 1.0, "phi": 1.0, "theta": 1.0, "psi": 1.0}
#: Run columns that give the initial body velocities (m/s, deg/s).
VELOCITY_COLUMNS = STATE_NAMES[6:]
#: Seconds of the run start whose measured velocities and rates give the initial ones.
INITIAL_RATE_WINDOW = 0.1


def measured_matrix(run: Run) -> np.ndarray:
    """Measured channels as an (n, 12) array in state order, NaN where missing or not measured."""
    out = np.full((len(run.time), len(MEASURED_CHANNELS)), np.nan)
    for j, channel in enumerate(MEASURED_CHANNELS):
        if channel in run.measured:
            out[:, j] = run.measured[channel]
    return out


def estimate_initial_state(run: Run, vehicle: Vehicle, model: OdinModel | None = None,
                           source: str = "applied") -> np.ndarray:
    """Initial state of a run: rest (or the run's velocities), pose from the first samples.

    The first samples are noisy and the vehicle may already move, so each pose
    channel is the mean, over its first :data:`INITIAL_WINDOW` seconds, of the
    measurement minus the model's own motion from a zero pose in that window.
    Channels the run does not measure start at 0.
    """
    model = model if model is not None else OdinModel(vehicle)
    x0 = np.zeros(N_STATES)
    relative = run.time - run.time[0]
    for k, name in enumerate(VELOCITY_COLUMNS):
        column = run.measured.get(name)
        if column is None:
            continue
        # The first samples of a fast sensor (a gyro at 200 Hz) are averaged over a
        # tenth of a second; a slow one gives its first sample.
        finite = np.flatnonzero(np.isfinite(column))
        if len(finite):
            window = finite[relative[finite] <= relative[finite[0]] + INITIAL_RATE_WINDOW]
            x0[6 + k] = float(np.mean(column[window]))
    measured = measured_matrix(run)
    for j in (3, 4, 5):
        measured[:, j] = unwrapped(measured[:, j])  # a start at +-180 deg is not a start at 0

    def offsets(shape: np.ndarray) -> np.ndarray:
        pose = np.zeros(6)
        for j, channel in enumerate(POSE_CHANNELS):
            values = measured[:, j]
            window = (relative <= INITIAL_WINDOW[channel] + 1e-9) & np.isfinite(values)
            if not np.any(window):
                valid = np.flatnonzero(np.isfinite(values))
                window = np.zeros(len(values), bool)
                window[valid[:3]] = True
            if np.any(window):
                pose[j] = np.mean(values[window] - shape[window, j])
        return pose

    # First pass: raw means (enough for the heading, which turns the motion);
    # second pass: subtract the model's motion from that pose.
    x0[:6] = offsets(np.zeros((len(relative), 6)))
    start = x0.copy()
    start[:3] = 0.0
    shape = simulate_run(run, vehicle, source, x0=start, model=model, method="rk4")
    shape[:, 3:6] -= start[3:6]
    x0[:6] = offsets(shape[:, :6])
    return x0



# ------------------------------------------------------------------ comparison
@dataclass
class Comparison:
    """The comparison of a run with the model (python-control style result object).

    Attributes
    ----------
    run : Run
    vehicle : Vehicle
    time : numpy.ndarray
        s from the run start.
    initial_state : numpy.ndarray, (12,)
    measured : numpy.ndarray, (n, 6)
        Measured pose (SI, rad; NaN where missing).
    post, pre : numpy.ndarray (n, 12) or None
        Post-theoretical (applied thrusts) and pre-theoretical (planned wrench) states.
    metrics : dict
        ``{"post": {channel: ChannelMetrics}, "pre": {...}}``.
    noise : dict
        Estimated white-noise level per channel (SI, rad).
    windows : list of FailingWindow
        Where the post-theoretical model fails.
    signatures : list of odin_ocp.validation.comparison.signatures.Signature
        The residual signatures that fired.
    checks : list of odin_ocp.validation.comparison.signatures.Signature
        Every signature check, fired or not.
    success : bool
    post_source : str
        Input family of the post-theoretical trajectory: ``applied`` (volts,
        thrusts or pwm), or ``wrench`` when the run holds only the plan.
    parts : list of (rows, initial state, Run) or None
        A run that pauses (:func:`~odin_ocp.validation.runs.checks.run_segments`): each
        part's rows, its own initial state and the part as a run; every trajectory is
        simulated part by part, never through a pause. None for a run without pauses.
    warnings : list of str
        One line per pause found.
    sensor_checks : odin_ocp.validation.comparison.sensor_checks.SensorChecks or None
        The run's channels checked against each other (:mod:`~odin_ocp.validation.comparison.sensor_checks`).
    attitude : dict or None
        The ``--attitude`` decision (:meth:`~odin_ocp.validation.comparison.attitude_choice.AttitudeChoice.to_dict`):
        with ``measured`` the translation was driven by the measured attitude, the angular channels not compared.
    notes : list of str
        How the vehicle was chosen (the one the run records, when not the shipped ODIN).
    left_out : list
        The stretches diagnose and fit leave out (:class:`~odin_ocp.validation.fitting.stretches.LeftOut`,
        found by :func:`odin_ocp.compare`): compare judges the whole run, and names them.
    """

    run: Run
    vehicle: Vehicle
    time: np.ndarray
    initial_state: np.ndarray
    measured: np.ndarray
    post: np.ndarray
    pre: np.ndarray | None
    metrics: dict
    noise: dict
    windows: list = field(default_factory=list)
    signatures: list = field(default_factory=list)
    checks: list = field(default_factory=list)
    success: bool = True
    post_source: str = "applied"
    parts: list | None = None
    warnings: list = field(default_factory=list)
    sensor_checks: object = None
    attitude: dict | None = None
    notes: list = field(default_factory=list)
    left_out: list = field(default_factory=list)

    @property
    def post_thrusts(self) -> np.ndarray:
        """The (n, 8) thrusts driving the post-theoretical trajectory."""
        return self.run.inputs(self.vehicle, self.post_source)

    @property
    def channels(self) -> tuple[str, ...]:
        """The channels compared (not the angular ones of a run driven by its measured attitude)."""
        return tuple(c for c in self.run.channels if c in self.metrics.get("post", {}))

    def residual(self, which: str = "post") -> np.ndarray:
        """measured - model, (n, 12) in state order, SI/rad, NaN where not measured (angles compared
        as angles: :func:`~odin_ocp.validation.runs.run_file.channel_difference`)."""
        model = self.post if which == "post" else self.pre
        if model is None:
            raise ValueError(f"run '{self.run.name}' has no {which}-theoretical trajectory")
        return measured_residual(self.measured, model)

    def rmse(self, which: str = "post") -> dict[str, float]:
        """Channel -> RMSE of the ``post``- or ``pre``-theoretical model (m, deg, m/s, deg/s)."""
        return {c: m.rmse for c, m in self.metrics[which].items()}

    def fit_percent(self, which: str = "post") -> dict[str, float]:
        """Channel -> fit % (MATLAB compare) of the ``post``- or ``pre``-theoretical model."""
        return {c: m.fit_percent for c, m in self.metrics[which].items()}

    def to_dict(self) -> dict:
        """The comparison report (docs/spec.md section 9 keys and more)."""
        x0 = self.initial_state.copy()
        x0[list(ANGLE_STATES)] = np.degrees(x0[list(ANGLE_STATES)])
        out = {
            "run": self.run.name,
            "vehicle": self.vehicle.name,
            "duration": float(self.time[-1]),
            "units": {c: display_unit(c) for c in self.channels},
            "horizon": "free run (simulation from the initial state), fit % as MATLAB compare",
            "initial_state": {n: float(v) for n, v in zip(STATE_NAMES, x0)},
            "noise": {c: float(v * display_scale(c)) for c, v in self.noise.items()},
        }
        if self.attitude is not None:
            out["attitude"] = self.attitude
        for which in ("post", "pre"):
            if which in self.metrics:
                metrics = self.metrics[which]
                out[which] = {
                    "input": ("planned wrench" if which == "pre" or self.post_source == "wrench"
                              else "applied volts" if self.run.volts is not None
                              else "applied thrusts" if self.run.thrusts is not None
                              else "pwm through the command tables"),
                    "rmse": {c: m.rmse for c, m in metrics.items()},
                    "fit_percent": {c: m.fit_percent for c, m in metrics.items()},
                    "max_error": {c: m.max_error for c, m in metrics.items()},
                    "max_error_time": {c: m.max_error_time for c, m in metrics.items()},
                    "final_error": {c: m.final_error for c, m in metrics.items()},
                }
        if self.parts is not None:
            out["segments"] = [{"start": float(self.time[rows[0]]), "end": float(self.time[rows[-1]]),
                                "initial_state": {n: float(v) for n, v in zip(STATE_NAMES, start)}}
                               for rows, start, _ in self.parts]
            out["warnings"] = list(self.warnings)
        out["left_out"] = [s.to_dict() for s in self.left_out]
        out["failing_windows"] = [w.to_dict() for w in self.windows]
        out["signatures"] = [s.to_dict() for s in self.signatures]
        out["signature_checks"] = [s.to_dict(full=True) for s in self.checks]
        if self.sensor_checks is not None:
            out["sensor_checks"] = self.sensor_checks.to_dict()
        out["success"] = self.success
        return plain_data(out, json_safe=True)

    def to_pandas(self):
        """A pandas.DataFrame, one row per model (``post``, ``pre``) and channel: its metrics (m, deg, s)."""
        from ...common.series import data_frame

        rows = [{"model": which, "channel": c, "unit": display_unit(c), **m.to_dict()}
                for which in ("post", "pre") for c, m in self.metrics.get(which, {}).items()]
        return data_frame(rows)

    def plot(self, ax=None, channel: str | None = None):
        """``states.png`` of ``odin-ocp compare`` (returned); with ``ax``, one ``channel`` on that axes."""
        if ax is None:
            return comparison_states_figure(self)
        channel = channel or self.channels[0]
        j, scale = MEASURED_CHANNELS.index(channel), display_scale(channel)
        valid = np.isfinite(self.measured[:, j])
        ax.plot(self.time[valid], self.measured[valid, j] * scale, "k.", markersize=2, label="experimental")
        for which, model, style in (("pre", self.pre, ":"), ("post", self.post, "--")):
            if model is not None:
                ax.plot(self.time, model[:, j] * scale, style, label=f"{which}-theoretical")
        ax.set(xlabel="t (s)", ylabel=f"{channel} ({display_unit(channel)})")
        ax.legend()
        return ax.figure

    def save(self, directory, figures: bool = True) -> None:
        """Write what ``odin-ocp compare`` writes: compare.json, metrics.csv, residuals.csv, the figures."""
        from pathlib import Path

        from ...common.fileio import write_json, write_text

        directory = Path(directory)
        write_json(directory / "compare.json", self.to_dict())
        write_text(directory / "metrics.csv", metrics_csv(self))
        write_text(directory / "residuals.csv", residuals_csv(self))
        if figures:
            comparison_figures(self, directory)

    def summary(self) -> str:
        """Plain-text summary for the terminal."""
        lines = [f"run {self.run.name}: {self.time[-1]:g} s, {len(self.time)} samples, "
                 f"vehicle {self.vehicle.name}"]
        if self.attitude is not None and self.attitude["attitude"] == "measured":
            lines.append(self.attitude["why"])
        header = f"{'channel':8s} {'unit':4s} " + " ".join(f"{h:>10s}" for h in (
            "post rmse", "post fit%", "pre rmse", "pre fit%", "max err", "at s", "final err"))
        lines.append(header)
        for c in self.channels:
            post = self.metrics["post"][c]
            pre = self.metrics.get("pre", {}).get(c)
            cells = [f"{post.rmse:10.3f}", f"{post.fit_percent:10.1f}",
                     f"{pre.rmse:10.3f}" if pre else f"{'-':>10s}",
                     f"{pre.fit_percent:10.1f}" if pre else f"{'-':>10s}",
                     f"{post.max_error:10.3f}", f"{post.max_error_time:10.1f}", f"{post.final_error:10.3f}"]
            lines.append(f"{c:8s} {display_unit(c):4s} " + " ".join(cells))
        if self.left_out:
            lines.append("stretches diagnose and fit leave out (judged here with the rest of the run):")
            lines += [f"  {s.start:.1f}-{s.end:.1f} s: {s.why}" for s in self.left_out]
        lines.append("where the model fails (post-theoretical):")
        lines += [f"  {w.words}" for w in self.windows] or ["  nowhere above the noise"]
        lines.append("residual signatures:")
        lines += [f"  {s.effect}: {s.evidence}" for s in self.signatures] or ["  none fired"]
        if self.sensor_checks is not None:
            lines.append("sensor checks:")
            lines += [f"  {c.words}" for c in self.sensor_checks.checks] or ["  none possible"]
        return "\n".join(lines)


def compare_run(run: Run, vehicle: Vehicle | None = None, signatures: bool = True,
                model: OdinModel | None = None, attitude: str = "auto") -> Comparison:
    """Compare a run with the model of ``vehicle`` (docs/spec.md section 9).

    Parameters
    ----------
    run : Run
    vehicle : Vehicle, optional
        The model; the shipped ODIN when omitted.
    signatures : bool
        Also run the residual-signature checks (:mod:`odin_ocp.validation.comparison.signatures`).
    model : OdinModel, optional
        The vehicle's model, built once by the caller and handed down to every
        simulation of the comparison (built here when omitted).
    attitude : {"auto", "measured", "simulated"}
        ``measured``: the translation is driven by the run's measured attitude and the angular
        channels are not compared (docs/spec.md section 14); ``auto`` chooses
        (:func:`~odin_ocp.validation.comparison.attitude_choice.choose_attitude`).

    Returns
    -------
    Comparison

    Raises
    ------
    OdinError
        If the run is too short or its positions are not metres
        (:func:`~odin_ocp.validation.runs.checks.check_run`).
    """
    from ...model.vehicle import load_vehicle

    vehicle = vehicle if vehicle is not None else load_vehicle()
    check_run(run)
    run.check_vehicle(vehicle)
    model = model if model is not None else OdinModel(vehicle)
    from .attitude_choice import choose_attitude

    choice = choose_attitude([run], vehicle, attitude, model)
    run = choice.apply([run])[0]
    skipped = ANGULAR_CHANNELS if drives_attitude(run) else ()
    # Without applied thrusts, volts or pwm the plan is all there is: post = pre.
    post_source = "applied" if run.has_applied else "wrench"
    rows, warning = run_segments(run)
    parts = None
    if warning is None:
        x0 = estimate_initial_state(run, vehicle, model, source=post_source)
        post = simulate_run(run, vehicle, post_source, x0=x0, model=model)
        pre = simulate_run(run, vehicle, "wrench", x0=x0, model=model) if run.wrench is not None else None
    else:
        # Each part from its own initial state: nothing is integrated through a pause.
        parts = []
        post = np.full((len(run.time), N_STATES), np.nan)
        pre = np.full((len(run.time), N_STATES), np.nan) if run.wrench is not None else None
        for k, part_rows in enumerate(rows, start=1):
            part = run_part(run, part_rows, f"{run.name}_part{k}")
            start = estimate_initial_state(part, vehicle, model, source=post_source)
            post[part_rows] = simulate_run(part, vehicle, post_source, x0=start, model=model)
            if pre is not None:
                pre[part_rows] = simulate_run(part, vehicle, "wrench", x0=start, model=model)
            parts.append((part_rows, start, part))
        x0 = parts[0][1]
    time = run.time - run.time[0]
    measured = measured_matrix(run)
    metrics: dict = {}
    for which, states in (("post", post), ("pre", pre)):
        if states is None:
            continue
        metrics[which] = {c: channel_metrics(time, measured[:, j], states[:, j], c)
                          for j, c in enumerate(MEASURED_CHANNELS) if c in run.measured and c not in skipped}
    noise = noise_levels(run)
    windows = []
    for j, c in enumerate(MEASURED_CHANNELS):
        if c in run.measured and c not in skipped:
            windows += failing_windows(time, measured[:, j], post[:, j], c, noise[c])
    simulated = np.zeros(len(run.time), bool)
    for part_rows in rows:
        simulated[part_rows] = True
    success = bool(np.all(np.isfinite(post[simulated])) and (pre is None or np.all(np.isfinite(pre[simulated]))))
    comparison = Comparison(run=run, vehicle=vehicle, time=time, initial_state=x0, measured=measured,
                            post=post, pre=pre, metrics=metrics, noise=noise, windows=windows,
                            success=success, post_source=post_source, parts=parts,
                            warnings=input_limit_warnings(run, vehicle) + ([warning] if warning else []),
                            attitude=choice.to_dict())
    comparison.sensor_checks = check_sensors(run)
    if signatures:
        from .signatures import check_signatures

        comparison.checks = check_signatures(comparison, model=model)
        comparison.signatures = [s for s in comparison.checks if s.fired]
    return comparison


# ------------------------------------------------------------------ files and figures
def metrics_csv(comparison: Comparison) -> str:
    """Per-channel metrics, one row per trajectory and channel (report units)."""
    lines = ["trajectory,channel,unit,rmse,fit_percent,max_error,max_error_time_s,final_error,samples"]
    for which in ("post", "pre"):
        for channel, m in comparison.metrics.get(which, {}).items():
            lines.append(f"{which},{channel},{display_unit(channel)},{m.rmse:.6g},{m.fit_percent:.6g},"
                         f"{m.max_error:.6g},{m.max_error_time:.6g},{m.final_error:.6g},{m.samples}")
    return "\n".join(lines) + "\n"


def residuals_csv(comparison: Comparison) -> str:
    """Measured, post- and pre-theoretical pose and the residuals (measured - model) per sample.

    Columns: ``t``, then for each measured channel ``CH``, ``CH_post``, ``CH_pre``
    (when there is a plan), ``CH_residual_post``, ``CH_residual_pre``; m and deg;
    blank where the channel has no sample.
    """
    columns = ["t"]
    data = [comparison.time]
    residual_post = comparison.residual("post")
    residual_pre = comparison.residual("pre") if comparison.pre is not None else None
    for j, c in enumerate(MEASURED_CHANNELS):
        if c not in comparison.run.measured:
            continue
        scale = display_scale(c)
        columns += [c, f"{c}_post"]
        data += [comparison.measured[:, j] * scale, comparison.post[:, j] * scale]
        if comparison.pre is not None:
            columns.append(f"{c}_pre")
            data.append(comparison.pre[:, j] * scale)
        columns.append(f"{c}_residual_post")
        data.append(residual_post[:, j] * scale)
        if comparison.pre is not None:
            columns.append(f"{c}_residual_pre")
            data.append(residual_pre[:, j] * scale)
    table = np.column_stack(data)
    # One %-format a row, then the non-finite cells blanked: a 1,000,000-row run in
    # seconds, not half a minute of one f-string a cell.
    row = ",".join(["%.8g"] * table.shape[1])
    body = "\n".join(row % tuple(values) for values in table.tolist())
    body = _NON_FINITE_CELL.sub(r"\1", body)
    return ",".join(columns) + "\n" + body + "\n"


def comparison_figures(comparison: Comparison, directory, dpi: int = 110) -> list:
    """Write the seed-style figures into ``directory``; returns the paths.

    ``states.png``: the six pose channels, experimental solid, pre-theoretical
    dotted, post-theoretical dashed, and the applied wrench; ``inputs.png``: the
    applied thrusts; ``residuals.png``: measured - model per channel with the
    failing windows shaded; ``xy.png``: the x-y path.
    """
    from pathlib import Path

    from ...common.plots import legend_location, plt, save_figure, thrusts_figure, xy_figure
    from ...model.thrusters import thruster_groups
    from .panels import channel_axes, is_pose_run

    directory = Path(directory)
    c = comparison
    paths = [save_figure(_shaded(comparison_states_figure(c), c), directory / "states.png", dpi=dpi)]
    applied = c.post_thrusts
    paths.append(save_figure(thrusts_figure(c.time, applied, (c.vehicle.thrust_forward, c.vehicle.thrust_reverse),
                                            title=f"{c.run.name}: applied thrusts", groups=thruster_groups(c.vehicle)),
                             directory / "inputs.png", dpi=dpi))
    if is_pose_run(c.channels):
        fig, axes = plt.subplots(2, 3, figsize=(12, 6), sharex=True)
        panels = {channel: axes[j // 3, j % 3] for j, channel in enumerate(POSE_CHANNELS)}
        for ax in axes[-1, :]:
            ax.set_xlabel("t (s)")
    else:
        fig, panels = channel_axes(c.channels)
    residual_post = c.residual("post")
    residual_pre = c.residual("pre") if c.pre is not None else None
    for channel, ax in panels.items():
        j = MEASURED_CHANNELS.index(channel)
        scale = display_scale(channel)
        if channel in c.run.measured:
            valid = np.isfinite(c.measured[:, j])
            ax.plot(c.time[valid], residual_post[valid, j] * scale, "--", color="tab:red",
                    lw=1, label="measured - post")
            if c.pre is not None:
                ax.plot(c.time[valid], residual_pre[valid, j] * scale, ":", color="tab:blue",
                        lw=1, label="measured - pre")
            noise = c.noise.get(channel, 0.0) * scale
            ax.axhspan(-2 * noise, 2 * noise, color="0.85", label="±2 noise")
        for k, w in enumerate(w for w in c.windows if w.channel == channel):
            ax.axvspan(w.start, w.end, color="tab:orange", alpha=0.2, label="model fails" if k == 0 else None)
        ax.axhline(0, color="k", lw=0.5)
        ax.set_ylabel(f"{channel} residual ({display_unit(channel)})")
        ax.grid(alpha=0.3)
    first = next(iter(panels.values()))
    first.legend(fontsize=7, loc=legend_location(first))
    fig.suptitle(f"{c.run.name}: residuals, failing windows shaded")
    fig.tight_layout()
    paths.append(save_figure(_shaded(fig, c), directory / "residuals.png", dpi=dpi))
    if "x" not in c.run.measured or "y" not in c.run.measured:
        return paths
    paths.append(save_figure(xy_figure(comparison_series(c), title=f"{c.run.name}: x-y path"), directory / "xy.png", dpi=dpi))
    return paths


def _shaded(fig, comparison: Comparison):
    """``fig`` with hatched bands over the stretches diagnose and fit leave out (compare judges them too)."""
    from ...common.plots import legend_location

    offset = float(comparison.run.time[0] - comparison.time[0])
    axes = [ax for ax in fig.axes if ax.has_data()]
    for k, stretch in enumerate(comparison.left_out):
        for ax in axes:
            if stretch.kind == "channel" and not any(c in (ax.get_ylabel() or "") for c in stretch.channels):
                continue
            ax.axvspan(stretch.start - offset, stretch.end - offset, facecolor="none", edgecolor="0.45",
                       hatch="//", lw=0, zorder=0, label="left out by diagnose" if k == 0 and ax is axes[0] else None)
    if comparison.left_out and axes and axes[0].get_legend() is not None:
        axes[0].legend(fontsize=7, loc=legend_location(axes[0]))
    return fig


def comparison_states_figure(comparison: Comparison):
    """The pose channels (or the run's own channels), experimental solid, pre- dotted, post-theoretical
    dashed, and the applied wrench: ``states.png`` of ``odin-ocp compare``."""
    from ...common.plots import states_figure
    from ...model.thrusters import thrusts_to_wrench
    from .panels import channels_figure, is_pose_run

    c, series = comparison, comparison_series(comparison)
    title = f"{c.run.name}: experimental (solid), pre- (dotted), post-theoretical (dashed)"
    if is_pose_run(c.channels):
        return states_figure(series, c.time, thrusts_to_wrench(c.vehicle, c.post_thrusts), title=title)
    # A run without the six pose channels (a gyro, depth and attitude): its own channels.
    return channels_figure(series, c.channels, title=title)


def comparison_series(comparison: Comparison) -> list:
    """Experimental, pre- and post-theoretical trajectories as figure series, in the seed's styles."""
    from ...common.plots import SEED_STYLES, Series

    c = comparison
    measured = c.measured.copy()
    series = [Series("experimental", c.time, measured, style=SEED_STYLES["experimental"], color="k")]
    if c.pre is not None:
        series.append(Series("pre-theoretical", c.time, c.pre, style=SEED_STYLES["pre-theoretical"],
                             color="tab:blue"))
    series.append(Series("post-theoretical", c.time, c.post, style=SEED_STYLES["post-theoretical"],
                         color="tab:red"))
    return series
