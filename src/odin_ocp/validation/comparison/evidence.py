"""The plain words of each fired residual signature (docs/spec.md section 9 ``evidence``).

Each function reads the partial residual of one effect (measured minus the model
with every other effect found) and says what the field notes say to look for:
travel overshoot, drift in the earth frame, correlation with one thruster's
command, the share after command steps, heave and heading drift rates, a steady
attitude offset, forward-reverse asymmetry, a residual in phase with the
acceleration, with the rough size of the effect.
"""

from __future__ import annotations

import numpy as np

from .metrics import continuous, running_mean
from ..runs.run_file import MEASURED_CHANNELS, POSE_CHANNELS, channel_difference, display_scale, display_unit

#: Commands below this (N) count as "thruster unused".
UNUSED_THRUST = 0.05


def measured_residual(measured: np.ndarray, states: np.ndarray) -> np.ndarray:
    """measured (n, 12) - model states (n, 12) in state order, angles compared as angles
    (:func:`~odin_ocp.validation.runs.run_file.channel_difference`)."""
    out = measured - states[:, :len(MEASURED_CHANNELS)]
    for j in (3, 4, 5):
        out[:, j] = channel_difference(measured[:, j], states[:, j], MEASURED_CHANNELS[j])
    return out


def _smoothed(time, values, width=2.0):
    """The finite samples' times and their centred running mean over ``width`` s."""
    valid = np.isfinite(values)
    return time[valid], running_mean(time[valid], values[valid], width)


def _slope(time, values):
    valid = np.isfinite(values)
    if valid.sum() < 3:
        return 0.0, 0.0
    t, v = time[valid], values[valid]
    a = np.column_stack([np.ones_like(t), t])
    coef, *_ = np.linalg.lstsq(a, v, rcond=None)
    fitted = a @ coef
    spread = np.sum((v - v.mean()) ** 2)
    r2 = 1 - np.sum((v - fitted) ** 2) / spread if spread > 0 else 0.0
    return float(coef[1]), float(r2)


def _step_words(comparison, template) -> str:
    """How much of a template's curvature (an acceleration deficit) follows the command steps."""
    time = comparison.time
    applied = comparison.post_thrusts
    step_size = np.abs(np.diff(applied, axis=0)).sum(axis=1)
    steps = time[1:][step_size > max(1.0, 5 * np.median(step_size))]
    if not steps.size:
        return "the residual follows the command changes with a delay"
    after = np.zeros(len(time), bool)
    for ts in steps:
        after |= (time >= ts) & (time <= ts + 1.0)
    weights = np.array([comparison.noise.get(c, 1.0) for c in MEASURED_CHANNELS])
    change = np.nansum(np.abs(np.diff(np.nan_to_num(template[:, :len(weights)] / weights), n=2, axis=0)), axis=1)
    share_after = float(change[after[1:-1]].sum() / max(change.sum(), 1e-12))
    return (f"{len(steps)} command step{'s' if len(steps) > 1 else ''}; {100 * share_after:.0f} % of the "
            f"residual's curvature (an acceleration deficit) comes in the second after them "
            f"({100 * after.mean():.0f} % of the run)")


def _delay_words(names, values, pct, comparison, templates, residual) -> str:
    d = values["thruster_delay.d"]
    return (f"the response comes late by the same time after every command step, steady parts fine: "
            f"{_step_words(comparison, templates['thruster_delay.d'])}; every command arriving about {d:.2f} s "
            f"late (a transport delay) explains {pct} of the residual beyond noise")


def _settled(time: np.ndarray) -> np.ndarray:
    """The samples after the first 3 s (half the run, if shorter): past a start's transient."""
    return time >= time[0] + min(3.0, 0.5 * (time[-1] - time[0]))


def _showing_channel(comparison, template: np.ndarray | None) -> str:
    """The measured channel in which ``template`` (an effect's response) stands out most against the noise."""
    measured = comparison.run.channels
    if template is None:
        return measured[0]
    return max(measured, key=lambda c: np.nansum(template[:, MEASURED_CHANNELS.index(c)] ** 2)
               / comparison.noise.get(c, 1.0) ** 2)


def _trim_words(names, values, pct, comparison, templates, residual) -> str:
    time = comparison.time
    settled = _settled(time)
    parts = []
    for name in names:
        axis = name.rsplit(".", 1)[1]
        j = 4 if axis == "x" else 3
        channel = POSE_CHANNELS[j]
        where = ("forward of" if values[name] > 0 else "aft of") if axis == "x" else \
            ("to starboard of" if values[name] > 0 else "to port of")
        centre = f"a centre of gravity {1000 * abs(values[name]):.2f} mm {where} the centre of buoyancy"
        if channel not in comparison.run.channels:
            shown = _showing_channel(comparison, templates.get(name))
            said = any(part.startswith("the attitude is not measured") for part in parts)
            parts.append(centre if said else f"the attitude is not measured: the tilt shows in the {shown} "
                                             f"residual; {centre}")
            continue
        offset = np.degrees(np.nanmean(residual[settled, j]))
        spread = np.degrees(np.nanstd(residual[settled, j]))
        parts.append(f"the {channel} residual is a steady offset of {offset:+.1f} deg (spread {spread:.1f} deg "
                     f"about it, at rest and under way alike), as a weight off the centre tilts a vehicle whose "
                     f"restoring moment is small; {centre}")
    return "; ".join(parts) + f" explains {pct} of the residual beyond noise"


def _reverse_words(names, values, pct, comparison, templates, residual) -> str:
    r = values["reverse_gain.r"]
    applied = comparison.post_thrusts
    total = np.sum(np.abs(applied))
    reverse = float(np.sum(np.abs(applied[applied < -UNUSED_THRUST])) / total) if total > 0 else 0.0
    vertical = applied[:, 4:8] if applied.shape[1] >= 8 else applied[:, :0]
    hold_words = ""
    if vertical.size and np.mean(vertical < -UNUSED_THRUST) > 0.9:
        rate, _ = _slope(comparison.time, residual[:, 2])
        hold_words = (f"; the vertical thrusters hold depth in reverse, and the vehicle "
                      f"{'rises' if rate < 0 else 'sinks'} {100 * abs(rate):.1f} cm/s relative to the model")
    return (f"the residual follows the sign of the thrust: what reverse thrust drives falls short "
            f"({100 * reverse:.0f} % of the thrust commanded in this run is reverse thrust{hold_words}); every "
            f"thruster delivering about {100 * r:.0f} % of its thrust in reverse explains {pct} of the residual "
            f"beyond noise")


def _added_mass_words(names, values, pct, comparison, templates, residual) -> str:
    name = names[0]
    template = templates.get(name)
    factors = ", ".join(f"x{values[n]:.2f} in {'surge and sway' if n.endswith('horizontal') else n.rsplit('.', 1)[1]}"
                        for n in names)
    words = ""
    if template is not None:
        weights = np.array([comparison.noise.get(c, 1.0) for c in MEASURED_CHANNELS])
        model = comparison.post[:, :3]
        acceleration = np.linalg.norm(np.gradient(np.gradient(model, comparison.time, axis=0),
                                                  comparison.time, axis=0), axis=1)
        busy = acceleration > 0.2 * np.max(acceleration) if np.max(acceleration) > 0 else np.zeros(len(model), bool)
        change = np.nansum(np.abs(np.diff(np.nan_to_num(template[:, :len(weights)] / weights), n=2, axis=0)),
                           axis=1)
        share = float(change[busy[1:-1]].sum() / max(change.sum(), 1e-12))
        words = (f": {100 * share:.0f} % of the residual's curvature comes while the model accelerates "
                 f"({100 * busy.mean():.0f} % of the run), the coasting and steady parts fit")
    return (f"residual in phase with the acceleration, steady speeds fine{words}; more added mass, about "
            f"{factors}, explains {pct} of the residual beyond noise")


_WORDS = {"thruster_delay": _delay_words, "trim": _trim_words, "reverse_gain": _reverse_words,
          "added_mass": _added_mass_words}


def effect_evidence(effect, names, values, share, comparison, templates, post) -> str:
    """Plain words for one fired effect (its kept parameter ``names`` and their ``values``)."""
    time = comparison.time
    residual = measured_residual(comparison.measured, post)
    measured_channels = comparison.run.channels
    pct = f"{100 * share:.0f} %"
    if effect == "drag":
        parts = []
        for name in names:
            dof = name.split(".")[1]
            j = int(np.argmax([np.nansum(templates[name][:, k] ** 2) / comparison.noise.get(c, 1.0) ** 2
                               if c in measured_channels else -1.0 for k, c in enumerate(MEASURED_CHANNELS)]))
            channel = MEASURED_CHANNELS[j]
            scale, unit = display_scale(channel), display_unit(channel)
            _, measured = _smoothed(time, continuous(comparison.measured[:, j], channel))
            valid = np.isfinite(comparison.measured[:, j])
            model_travel = np.ptp(post[valid, j]) * scale
            measured_travel = np.ptp(measured) * scale
            if channel in POSE_CHANNELS:
                verb = "overshoots" if model_travel > measured_travel else "falls short of"
                how = (f"the model {verb} the distance ({model_travel:.2f} {unit} of {channel} travel predicted, "
                       f"{measured_travel:.2f} {unit} measured)")
            else:  # a speed or a rate: its range, not a distance travelled
                verb = "wider" if model_travel > measured_travel else "narrower"
                how = (f"the model's {channel} swings {verb} than measured ({model_travel:.2f} {unit} from its "
                       f"lowest to its highest predicted, {measured_travel:.2f} {unit} measured)")
            parts.append(f"{dof} drag about x{values[name]:.2f}: the residual of {channel} grows "
                         f"with the {dof} speed and {how}")
        return "; ".join(parts) + f"; the speed-dependent drag response explains {pct} of the residual beyond noise"
    if effect == "current" and not {"x", "y"} <= set(measured_channels):
        cx, cy = values.get("current.cx", 0.0), values.get("current.cy", 0.0)
        shown = _showing_channel(comparison, templates.get("current.cx", templates.get("current.cy")))
        return (f"the x-y position is not measured: the drift shows in the {shown} residual; a current of "
                f"about cx = {cx:.3f}, cy = {cy:.3f} m/s explains {pct} of the residual beyond noise")
    if effect == "current":
        vx, r2x = _slope(time, residual[:, 0])
        vy, r2y = _slope(time, residual[:, 1])
        speed = np.hypot(vx, vy)
        heading = np.degrees(np.arctan2(vy, vx))
        applied = comparison.post_thrusts
        from ...model.thrusters import thrusts_to_wrench

        wrench = thrusts_to_wrench(comparison.vehicle, applied)
        idle = np.hypot(wrench[:, 0], wrench[:, 1]) < 0.5
        idle_words = ""
        if idle.sum() * np.median(np.diff(time)) >= 3.0:
            ix, _ = _slope(time[idle], np.where(idle, residual[:, 0], np.nan)[idle])
            iy, _ = _slope(time[idle], np.where(idle, residual[:, 1], np.nan)[idle])
            idle_words = (f"; during the {idle.sum() * np.median(np.diff(time)):.0f} s with no horizontal "
                          f"thrust it drifts at {100 * np.hypot(ix, iy):.1f} cm/s")
        cx, cy = values.get("current.cx", 0.0), values.get("current.cy", 0.0)
        return (f"the x-y residual drifts at {100 * speed:.1f} cm/s towards {round(heading) % 360:.0f} deg in the earth "
                f"frame, linear in time (R^2 {max(r2x, r2y):.2f}){idle_words}; a current of about "
                f"cx = {cx:.3f}, cy = {cy:.3f} m/s explains {pct} of the residual beyond noise")
    if effect == "thruster_gain":
        applied = comparison.post_thrusts
        parts = []
        for name in names:
            i = int(name[-1])
            gain = values[name]
            off_axis = [3, 4, 5, 1, 9, 10, 11, 7] if i <= 4 else [3, 4, 9, 10]
            off_axis = ([k for k in off_axis if MEASURED_CHANNELS[k] in measured_channels]
                        or [MEASURED_CHANNELS.index(_showing_channel(comparison, templates[name]))])
            j = max(off_axis, key=lambda k: np.nansum(templates[name][:, k] ** 2)
                    / comparison.noise.get(MEASURED_CHANNELS[k], 1.0) ** 2)
            channel = MEASURED_CHANNELS[j]
            t, smooth = _smoothed(time, residual[:, j])
            rate = np.gradient(smooth, t) if len(t) > 2 else np.zeros_like(t)
            command = np.interp(t, time, applied[:, i - 1])
            corr = float(np.corrcoef(rate, command)[0, 1]) if np.std(rate) > 0 and np.std(command) > 0 else 0.0
            flips = np.min(applied[:, i - 1]) < -UNUSED_THRUST < UNUSED_THRUST < np.max(applied[:, i - 1])
            flip_words = (" and flips sign with it" if flips else
                          " (its command keeps one sign in this run)")
            parts.append(f"thruster {i} delivers about {100 * gain:.0f} % of its command: the off-axis "
                         f"{channel} residual follows thruster {i}'s command (correlation of its rate with "
                         f"the command {corr:+.2f}){flip_words}")
        return "; ".join(parts) + f"; the single-thruster response explains {pct} of the residual beyond noise"
    if effect == "thruster_lag":
        tau = values["thruster_lag.tau"]
        return (f"residual concentrated right after command steps, decaying within about a second, steady "
                f"parts fine: {_step_words(comparison, templates['thruster_lag.tau'])}; a first-order lag of "
                f"about {tau:.2f} s explains {pct} of the residual beyond noise")
    if effect in _WORDS:
        return _WORDS[effect](names, values, pct, comparison, templates, residual)
    if effect == "buoyancy":
        delta = values["buoyancy.delta"]
        size = f"about {delta:+.1f} N of extra net upward force explains {pct} of the residual beyond noise"
        if "z" in measured_channels:
            rate, r2 = _slope(time, residual[:, 2])
            how = f"(z residual, R^2 {r2:.2f})"
        elif "w" in measured_channels:  # the heave speed's mean: the sinking rate of a level vehicle
            rate, how = float(np.nanmean(residual[_settled(time), 8])), "(heave speed w residual; z not measured)"
        else:
            shown = _showing_channel(comparison, templates.get("buoyancy.delta"))
            return f"the depth is not measured: a constant heave force shows in the {shown} residual; {size}"
        motion = "rises" if rate < 0 else "sinks"
        return (f"constant heave force residual: the vehicle {motion} {100 * abs(rate):.1f} cm/s relative to "
                f"the model on average {how}, whatever the heading; {size}")
    if effect == "yaw_moment":
        n = values["yaw_moment.n"]
        wrench_tau3 = comparison.run.wrench[:, 5] if comparison.run.wrench is not None else None
        planned = ("with no yaw command in the plan" if wrench_tau3 is not None
                   and np.max(np.abs(wrench_tau3)) < 1e-6 else "beyond what the yaw commands give")
        size = f"a constant yaw moment of about {n:+.2f} N m explains {pct} of the residual"
        if "psi" in measured_channels:
            rate, r2 = _slope(time, residual[:, 5])
            return (f"heading drifts steadily at {np.degrees(rate):+.2f} deg/s relative to the model (linear in "
                    f"time, R^2 {r2:.2f}) {planned}; {size}")
        if "r" in measured_channels:  # a steady heading drift is a yaw rate off by its rate
            rate = np.degrees(np.nanmean(residual[_settled(time), 11]))
            return (f"the yaw rate runs {abs(rate):.2f} deg/s {'above' if rate > 0 else 'below'} the model on "
                    f"average after the first seconds (a steady heading drift; the heading is not measured) "
                    f"{planned}; {size}")
        shown = _showing_channel(comparison, templates.get("yaw_moment.n"))
        return f"neither heading nor yaw rate is measured: a steady yaw moment shows in the {shown} residual; {size}"
    return f"explains {pct} of the residual beyond noise"
