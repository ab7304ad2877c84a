"""Synthetic pool runs: the model plus hidden effects, seen through noisy sensors.

The truth is the ODIN model of the given vehicle with extra effects (docs/spec.md
sections 6 and 11: built-in or user effects) that the comparison does not know
about. It is marched at the vehicle's control rate (10 Hz, zero-order hold) with
a lagged RK4 step, so that the seed's feedback loops
(:mod:`odin_ocp.validation.runs.feedback`) can correct the plan tick by tick, and the
recorded thrusts hold their corrections, as on ODIN. A thruster delay is exact:
a tick is split where a delayed command change arrives.

Sensors (defaults, after the seed's pool set-up): video x, y at 2 Hz with 3 cm
noise, depth z at 10 Hz with 1 cm, attitude at 10 Hz with 0.2 deg. The run
holds what a real run holds: measured states, commanded thrusts, the planned
wrench and metadata; the hidden truth is returned separately (and written by
``odin-ocp synth`` to ``RUN.truth.yaml``, never into the run file).
"""

from __future__ import annotations

from pathlib import Path
from typing import Iterable, Mapping, Sequence

import numpy as np
import yaml

from ...model.dynamics import N_STATES, OdinModel, lag_end_thrust, rk4_step
from ...common.errors import OdinError
from .feedback import FEEDBACK_LOOPS, FeedbackController
from ...common.checks import check_sample_count
from ...common.fileio import plain_data, read_yaml, write_text
from ...model.dynamics import drifting_velocity
from .run_file import ANGLE_CHANNELS, MEASURED_CHANNELS, POSE_CHANNELS, Run, display_scale, display_unit, wrapped
from .sensors import DEFAULT_SENSORS, EXTRA_SENSORS, Sensor
from ...model.schedule import Schedule, load_schedule
from ...model.simulate import not_finite_explanation, simulate
from ...model.thrusters import wrench_to_thrusts
from ...model.vehicle import Vehicle, load_vehicle
from .recorded_vehicle import vehicle_metadata

#: Where a synthetic run starts (the seed stabilises ODIN at 1.5 m before each run).
DEFAULT_START = (0.0, 0.0, 1.5)


def check_effects(effects: Mapping[str, Mapping[str, float]] | None,
                  vehicle: Vehicle | None = None) -> dict[str, dict[str, float]]:
    """Validate ``{effect: {param: value}}`` against the effects of ``vehicle``'s model
    (the built-ins of docs/spec.md section 6 and its user effects, section 11)."""
    catalogue = {e.name: e for e in (vehicle if vehicle is not None else load_vehicle()).effect_catalogue()}
    checked: dict[str, dict[str, float]] = {}
    for effect, params in (effects or {}).items():
        if effect not in catalogue:
            raise OdinError(f"unknown effect '{effect}' (known: {', '.join(catalogue)}; a user effect needs "
                            f"--effect-file)")
        table = catalogue[effect].parameters
        for name, value in params.items():
            if name not in table:
                raise OdinError(f"effect '{effect}' has no parameter '{name}' (known: {', '.join(table)})")
            value = float(value)
            if not np.isfinite(value):
                raise OdinError(f"effect '{effect}': parameter '{name}' must be finite, got {value}")
            checked.setdefault(effect, {})[name] = value
    return checked


def parse_effect(text: str, vehicle: Vehicle | None = None) -> tuple[str, dict[str, float]]:
    """Parse a command-line effect ``NAME:param=value,...`` (``drag:surge=1.4,sway=1.4``)."""
    name, sep, rest = text.partition(":")
    name = name.strip()
    if not sep or not rest.strip():
        raise OdinError(f"--effect '{text}': expected NAME:param=value,... (e.g. current:cx=0.02)")
    params = {}
    for item in rest.split(","):
        key, eq, value = item.partition("=")
        if not eq:
            raise OdinError(f"--effect '{text}': '{item}' is not param=value")
        if key.strip() in params:
            raise OdinError(f"--effect '{text}': parameter '{key.strip()}' is given twice; give each once")
        try:
            params[key.strip()] = float(value)
        except ValueError:
            raise OdinError(f"--effect '{text}': value of '{key.strip()}' is not a number ({value!r})") from None
    check_effects({name: params}, vehicle)
    return name, params


def parse_effects(texts: Iterable[str], vehicle: Vehicle | None = None) -> dict[str, dict[str, float]]:
    """Several ``--effect NAME:param=value,...`` merged by effect; a parameter given twice is an error."""
    effects: dict[str, dict[str, float]] = {}
    for text in texts:
        name, params = parse_effect(text, vehicle)
        again = sorted(set(params) & set(effects.get(name, {})))
        if again:
            raise OdinError(f"--effect '{text}': parameter '{again[0]}' of effect '{name}' is already given by an "
                            f"earlier --effect; give each once")
        effects.setdefault(name, {}).update(params)
    return effects


def parse_rates(text: str) -> dict[str, float]:
    """Parse command-line sample rates ``CH=HZ,...`` (``p=200,q=200,z=10``)."""
    rates = {}
    for item in text.split(","):
        if not item.strip():
            continue
        channel, eq, value = item.partition("=")
        if not eq:
            raise OdinError(f"--rates '{text}': '{item}' is not CHANNEL=HZ (e.g. p=200)")
        try:
            rates[channel.strip()] = float(value)
        except ValueError:
            raise OdinError(f"--rates '{text}': rate of '{channel.strip()}' is not a number ({value!r})") from None
    return rates


def synthesize(schedule: Schedule | str | Path, vehicle: Vehicle | None = None,
               effects: Mapping[str, Mapping[str, float]] | None = None, noise: str = "default",
               seed: int = 0, feedback: Iterable[str] = (), dt_truth: float = 0.1,
               start: tuple[float, float, float] = DEFAULT_START, name: str | None = None,
               substeps: int = 2, start_attitude: tuple[float, float, float] = (0.0, 0.0, 0.0),
               channels: Sequence[str] | None = None, rates: Mapping[str, float] | None = None,
               pwm_voltage: float | None = None) -> tuple[Run, dict]:
    """Make a synthetic run of ``schedule`` on a vehicle with hidden effects.

    Parameters
    ----------
    schedule : Schedule or path
        The plan (its wrench is recorded as the planned wrench).
    vehicle : Vehicle, optional
        The model the comparison will use; the shipped ODIN when omitted. The
        truth is this vehicle plus ``effects``.
    effects : dict, optional
        Hidden effects ``{effect: {param: value}}`` (docs/spec.md section 6 names).
    noise : {"default", "none"}
        Sensor noise of :data:`DEFAULT_SENSORS`, or none (same sample rates).
    seed : int
        Seed of the noise generator.
    feedback : iterable of {"yaw", "depth"}
        Loops running in the truth: ``yaw`` holds the planned heading, ``depth``
        the planned depth, roll and pitch (the seed's loops).
    dt_truth : float
        Control tick and recorded input rate, s (10 Hz).
    start : (x, y, z)
        Start position, m; the vehicle starts at rest in the water (moving with
        any current).
    start_attitude : (phi, theta, psi)
        Start attitude, deg (heading 0 by default). With roll and pitch 0 the run starts
        at the roll and pitch where the truth rests (level unless a ``trim`` or a user
        moment tilts it: :meth:`~odin_ocp.model.dynamics.OdinModel.rest_attitude`). The plan is the
        schedule from heading 0, so a start heading is an error the yaw loop removes.
    name : str, optional
        Run name; ``synthetic_<schedule>`` by default.
    substeps : int
        RK4 steps per tick.
    channels : sequence of str, optional
        Write only these channels (:data:`~odin_ocp.validation.runs.run_file.MEASURED_CHANNELS`:
        also body velocities u v w from a DVL and rates p q r from a gyro,
        :data:`~odin_ocp.validation.runs.sensors.EXTRA_SENSORS`), as a real vehicle's log has
        them (depth, attitude and rates, no x and y). Default: the six pose channels.
    rates : mapping, optional
        Channel -> sample rate, Hz, instead of its sensor's (``{"p": 200, "z": 10}``); the
        truth is then recorded finely enough for the fastest channel.
    pwm_voltage : float, optional
        Record the commands as pulse widths (``pwm_1`` .. ``pwm_n``, through the vehicle's
        command tables at this supply voltage, written as ``# voltage:``) instead of thrusts.

    Returns
    -------
    run : Run
    truth : dict
        The hidden truth: effects, seed, noise model, feedback loops and gains,
        schedule name, start state.
    """
    vehicle = vehicle if vehicle is not None else load_vehicle()
    if not isinstance(schedule, Schedule):
        schedule = load_schedule(schedule)
    effects = check_effects(effects, vehicle)
    loops = _check_options(feedback, noise, dt_truth)
    shaped = channels is not None or rates is not None or pwm_voltage is not None
    if shaped:
        sensors, oversample = _chosen_sensors(channels, rates, dt_truth)
        substeps = 1 if oversample > 1 else substeps
    else:
        sensors, oversample = DEFAULT_SENSORS, 1

    truth_vehicle = vehicle.with_effects(effects, origin="--effect") if effects else vehicle
    truth_model = OdinModel(truth_vehicle)
    p_truth = truth_model.p_nominal

    time, planned_thrusts, planned_wrench = _tick_plan(schedule, vehicle, dt_truth)
    rng = np.random.default_rng(seed)
    sigma = {c: (s.sigma if noise == "default" else 0.0) for c, s in {**DEFAULT_SENSORS, **sensors}.items()}
    controller, reference = _feedback_loops(schedule, vehicle, loops, time, dt_truth, start)

    x = _start_state(truth_model, p_truth, start, start_attitude, planned_thrusts[0])
    states, commands = _march(truth_model, p_truth, x, planned_thrusts, vehicle, dt_truth, substeps, sigma, rng,
                              controller, reference, schedule.name, oversample=oversample)
    pwm = None
    if shaped:
        time, states, commands, planned_wrench, measured, input_rows = _shaped_samples(
            states, commands, planned_wrench, sensors, sigma, rng, dt_truth, oversample)
        if pwm_voltage is not None:
            pwm = _pulse_widths(vehicle, commands, pwm_voltage)
            commands = None
    else:
        measured = _sample_sensors(states, sensors, sigma, rng, dt_truth)
        input_rows = None

    run_name = name or f"synthetic_{schedule.name}"
    metadata = _metadata(schedule, vehicle, loops, dt_truth, sensors if shaped else None,
                         pwm_voltage if pwm is not None else None)
    run = Run(name=run_name, time=time, measured=measured, thrusts=commands,
              wrench=planned_wrench, metadata=metadata, pwm=pwm,
              input_rows=None if input_rows is None or input_rows.all() else input_rows)
    truth = {
        "run": run_name,
        "schedule": schedule.name,
        "vehicle": vehicle.name,
        "effects": effects,
        **({"effect_files": [str(f) for f in vehicle.effect_files]} if vehicle.effect_files else {}),
        "seed": int(seed),
        "noise": _noise_document(sensors) if noise == "default" else "none",
        **({"channels": list(sensors), "pwm_voltage": pwm_voltage} if shaped else {}),
        "feedback": list(loops),
        "feedback_gains": controller.gains_dict() if controller is not None else {},
        "dt_truth": float(dt_truth),
        "start": {"x": float(start[0]), "y": float(start[1]), "z": float(start[2]),
                  "phi": float(start_attitude[0]), "theta": float(start_attitude[1]),
                  "psi": float(start_attitude[2])},
        "true_states": states,
    }
    return run, truth


def _metadata(schedule: Schedule, vehicle: Vehicle, loops, dt: float, sensors, pwm_voltage) -> dict[str, str]:
    """The run's ``# key: value`` lines; ``sensors`` and ``pwm_voltage`` for a run shaped like a real log."""
    metadata = {
        "source": "synthetic (odin-ocp synth)",
        "schedule": schedule.name,
        **vehicle_metadata(vehicle),  # name, file and hash: what later commands find it by
        "feedback": ",".join(loops) if loops else "none",
        "sensors": "video x, y 2 Hz; depth z 10 Hz; attitude 10 Hz",
        "inputs": f"commanded thrusts at {1 / dt:g} Hz; F1..tau3 = planned wrench",
    }
    if sensors is not None:
        metadata["sensors"] = "; ".join(f"{c} {1 / sensors[c].period:g} Hz" for c in sensors)
    if pwm_voltage is not None:
        metadata["inputs"] = (f"commanded pulse widths at {1 / dt:g} Hz (command tables at {pwm_voltage:g} V); "
                              f"F1..tau3 = planned wrench")
        metadata["voltage"] = f"{pwm_voltage:g}"
    return metadata


def _check_options(feedback: Iterable[str], noise: str, dt_truth: float) -> tuple[str, ...]:
    """The feedback loops, sorted, once the loops, noise model and tick are known to be valid."""
    loops = tuple(sorted(set(feedback)))
    if "none" in loops:  # the word every summary and run file prints for no loop
        if len(loops) > 1:
            raise OdinError(f"feedback 'none' cannot be combined with loops ({', '.join(l for l in loops if l != 'none')})")
        loops = ()
    unknown = [f for f in loops if f not in FEEDBACK_LOOPS]
    if unknown:
        raise OdinError(f"unknown feedback loop '{unknown[0]}' (known: none, {', '.join(FEEDBACK_LOOPS)})")
    if noise not in ("default", "none"):
        raise OdinError(f"unknown noise model '{noise}' (default or none)")
    if dt_truth <= 0:
        raise OdinError("dt_truth must be positive")
    return loops


def _tick_plan(schedule: Schedule, vehicle: Vehicle, dt: float):
    """The control ticks and the plan held over them: (time, planned thrusts, planned wrench)."""
    n_ticks = check_sample_count(round(schedule.total_duration / dt),
                                 f"a run of {schedule.total_duration:g} s at {1 / dt:g} Hz",
                                 "use a shorter schedule")
    time = np.round(np.arange(n_ticks + 1) * dt, 9)
    # Commands are read at each tick (zero-order hold); the nudge keeps a tick that
    # falls on an arc boundary in the new arc despite rounding.
    arc_index = np.minimum(np.searchsorted(np.cumsum(schedule.durations), time + 1e-9, side="right"),
                           len(schedule.arcs) - 1)
    return time, schedule.thrusts(vehicle)[arc_index], schedule.wrenches(vehicle)[arc_index]


def _feedback_loops(schedule: Schedule, vehicle: Vehicle, loops: tuple[str, ...], time: np.ndarray, dt: float,
                    start) -> tuple[FeedbackController | None, np.ndarray | None]:
    """The loops' controller and the reference they track (the nominal model's trajectory
    of the schedule, from ``start``), or ``(None, None)`` without loops."""
    if not loops:
        return None, None
    reference = simulate(OdinModel(vehicle), schedule, dt=dt, method="cvodes", rtol=1e-8, atol=1e-8).at(time)
    reference[:, :3] += np.asarray(start, float)
    return FeedbackController(vehicle, loops, dt=dt), reference


def _noise_document(sensors) -> dict:
    """The sensors' noise model as the truth file records it (display units)."""
    return {c: {"period_s": s.period, "sigma": float(s.sigma * display_scale(c)), "unit": display_unit(c)}
            for c, s in sensors.items()}


def _march(model: OdinModel, p: np.ndarray, x: np.ndarray, planned_thrusts: np.ndarray, vehicle: Vehicle,
           dt: float, substeps: int, sigma: dict, rng, controller, reference, name: str, oversample: int = 1):
    """The truth, tick by tick: (states, commands), each (n_ticks + 1, ...).

    The loops (if any) correct the plan from the noisy pose each tick; the thrusters
    receive each command ``thruster_delay`` late and lag it (closed form). With
    ``oversample`` k > 1 the states are recorded k times a tick ((n_ticks k + 1, 12)),
    for sensors faster than the control tick.
    """
    step = rk4_step(model, substeps=substeps, lagged=True, attitude="quaternion")
    tau = float(model.lag_time_constant(p))
    delay = float(model.transport_delay(p))
    n_ticks = len(planned_thrusts) - 1
    time = np.arange(n_ticks + 1) * dt
    states = np.empty((n_ticks * oversample + 1, N_STATES))
    commands = np.empty((n_ticks + 1, model.n_thrusters))
    measured_now = np.empty(6)
    delivered = None
    for k in range(n_ticks + 1):
        states[k * oversample] = x
        for j, channel in enumerate(POSE_CHANNELS):
            measured_now[j] = x[j] + sigma[channel] * rng.standard_normal()
        command = planned_thrusts[k].copy()
        if controller is not None:
            correction = controller.correction(measured_now, x, reference[k])
            command = command + wrench_to_thrusts(vehicle, correction)
            command = np.clip(command, -vehicle.thrust_reverse, vehicle.thrust_forward)
        commands[k] = command
        if delivered is None:
            delivered = command.copy()  # a run starts in equilibrium (docs/spec.md section 6)
        if k == n_ticks:
            break
        tick_start = (x.copy(), next(iter(_received(commands, k, dt, delay)))[0], delivered)
        if oversample == 1:
            for received, length in _received(commands, k, dt, delay):
                x = np.array(step(x, received, delivered, 0.0, p, length)).ravel()
                delivered = lag_end_thrust(received, delivered, length, tau)
        else:
            for received, length, record in _sub_ticks(_received(commands, k, dt, delay), dt / oversample):
                x = np.array(step(x, received, delivered, 0.0, p, length)).ravel()
                delivered = lag_end_thrust(received, delivered, length, tau)
                if record is not None and record < oversample:
                    states[k * oversample + record] = x
        if not np.all(np.isfinite(x)):
            raise OdinError(not_finite_explanation(model, p, *tick_start, dt, time[k], f"synthetic run of '{name}'")
                            or f"synthetic run of '{name}' diverged at t = {time[k]:.1f} s")
    return states, commands


def _start_state(model: OdinModel, p: np.ndarray, start, start_attitude, first_thrust) -> np.ndarray:
    """At rest in the water (drifting with any current) at ``start``; with roll and pitch 0
    at the roll and pitch where the truth rests (a trim or a user moment tilts it)."""
    x = np.zeros(N_STATES)
    x[:3] = start
    current = np.array([p[model.index[f"current.c{a}"]] for a in "xyz"])
    x[3:6] = np.radians(start_attitude)
    x[6:9] = drifting_velocity(x[3:6], current)
    if start_attitude[0] == 0.0 and start_attitude[1] == 0.0:
        x[3:5] = model.rest_attitude(first_thrust, p, x)
        x[6:9] = drifting_velocity(x[3:6], current)
    return x


def _sample_sensors(states: np.ndarray, sensors, sigma, rng, dt: float) -> dict[str, np.ndarray]:
    """Each pose channel sampled at its sensor's period with its noise (NaN between samples)."""
    measured: dict[str, np.ndarray] = {}
    for j, channel in enumerate(POSE_CHANNELS):
        every = max(1, int(round(sensors[channel].period / dt)))
        values = np.full(len(states), np.nan)
        picks = np.arange(0, len(states), every)
        values[picks] = states[picks, j] + sigma[channel] * rng.standard_normal(len(picks))
        measured[channel] = values
    return measured


def _sub_ticks(pieces, sub: float):
    """The (command, length) pieces of a tick cut at every ``sub`` s: (command, length, record),
    ``record`` the index of the sub-tick that ends with the piece (None inside one)."""
    elapsed, index = 0.0, 1
    for command, length in pieces:
        left = length
        while left > 1e-12:
            boundary = index * sub - elapsed
            if left >= boundary - 1e-12:
                yield command, boundary, index
                elapsed += boundary
                left -= boundary
                index += 1
            else:
                yield command, left, None
                elapsed += left
                left = 0.0


def _chosen_sensors(channels, rates, dt: float) -> tuple[dict[str, Sensor], int]:
    """The sensors of a run shaped like a real vehicle's, and the truth's recordings per tick."""
    every = {**DEFAULT_SENSORS, **EXTRA_SENSORS}
    chosen = list(channels) if channels is not None else list(POSE_CHANNELS)
    unknown = [c for c in chosen if c not in every]
    if unknown or not chosen:
        raise OdinError(f"unknown channel '{unknown[0] if unknown else ''}' (known: {', '.join(MEASURED_CHANNELS)})")
    rates = dict(rates or {})
    for channel, rate in rates.items():
        if channel not in chosen:
            raise OdinError(f"a rate for channel '{channel}', which the run does not write "
                            f"(channels: {', '.join(chosen)})")
        if not (np.isfinite(rate) and 0 < rate <= 1000):
            raise OdinError(f"rate of channel '{channel}' must be within 0..1000 Hz, got {rate:g}")
    sensors = {c: Sensor(1.0 / rates[c] if c in rates else every[c].period, every[c].sigma)
               for c in MEASURED_CHANNELS if c in chosen}
    fastest = min(s.period for s in sensors.values())
    return sensors, max(1, int(np.ceil(dt / fastest - 1e-9)))


def _shaped_samples(states, commands, planned_wrench, sensors, sigma, rng, dt: float, oversample: int):
    """Each chosen channel at its own rate and times, the commands held at the union of them.

    Returns (time, states at those times, commands, planned wrench, measured channels, and
    whether each row holds a command sample).
    """
    fine = dt / oversample
    picks = {}
    for channel, sensor in sensors.items():
        every = max(1, int(round(sensor.period / fine)))
        picks[channel] = np.arange(0, len(states), every)
    ticks = np.arange(0, len(states), oversample)  # the command samples
    rows = np.unique(np.concatenate([ticks] + list(picks.values())))
    measured = {}
    for channel in sensors:
        j = MEASURED_CHANNELS.index(channel)
        values = np.full(len(rows), np.nan)
        at = np.searchsorted(rows, picks[channel])
        values[at] = states[picks[channel], j] + sigma[channel] * rng.standard_normal(len(at))
        # Angles as a vehicle logs them: within +-180 deg.
        measured[channel] = wrapped(values) if channel in ANGLE_CHANNELS else values
    tick_of = np.minimum(rows // oversample, len(commands) - 1)
    time = np.round(rows * fine, 9)
    return time, states[rows], commands[tick_of], planned_wrench[tick_of], measured, rows % oversample == 0


def _pulse_widths(vehicle: Vehicle, commands: np.ndarray, voltage: float) -> np.ndarray:
    """The commanded thrusts as pulse widths of the vehicle's command tables at ``voltage`` (µs)."""
    from ...common.errors import ThrusterTableError
    from ...model.thrusters import thrust_to_pwm

    unique, inverse = np.unique(commands, axis=0, return_inverse=True)
    try:
        return thrust_to_pwm(vehicle, unique, voltage)[np.ravel(inverse)]
    except ThrusterTableError as exc:  # a command beyond the table at that voltage
        raise OdinError(f"synthetic pulse widths at {voltage:g} V: {exc}") from None


def _received(commands: np.ndarray, k: int, dt: float, delay: float):
    """The commands the thrusters receive over tick k, ``delay`` s late: (command, length) pieces.

    Commands are held per tick; before t = ``delay`` the first one is received.
    """
    start = k * dt - delay
    if delay <= 0.0 or start + dt <= 0.0:
        yield commands[max(k if delay <= 0.0 else 0, 0)], dt
        return
    offset = 0.0
    while offset < dt - 1e-12:
        source = int(np.floor((start + offset) / dt + 1e-9))
        boundary = (source + 1) * dt - start  # where the next command arrives, from the tick start
        length = min(dt, boundary) - offset
        yield commands[max(source, 0)], length
        offset += length


def truth_path(run_path: str | Path) -> Path:
    """Where the hidden truth of a run file goes: ``RUN.truth.yaml`` beside it."""
    run_path = Path(run_path)
    return run_path.with_name(run_path.stem + ".truth.yaml")


def write_truth(truth: dict, run_path: str | Path) -> Path:
    """Write the hidden truth (without the true state history) beside the run file."""
    document = {k: v for k, v in truth.items() if k != "true_states"}
    return write_text(truth_path(run_path), yaml.safe_dump(plain_data(document), sort_keys=False))


def read_truth(run_path: str | Path) -> dict:
    """Read the ``RUN.truth.yaml`` beside a synthetic run."""
    return read_yaml(truth_path(run_path), OdinError, "synthetic run's truth")
