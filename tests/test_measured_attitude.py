"""Translation driven by the measured attitude (docs/spec.md section 14), the sensors where they sit
(``sensor_offset``), a constant body force and the translational grey box with bounds from the
physics (docs/spec.md sections 6 and 10): on synthetic runs of the shipped ODIN whose truth is known."""

from __future__ import annotations

import dataclasses
import importlib
from pathlib import Path

import numpy as np
import pytest

from odin_ocp.model.dynamics import OdinModel
from odin_ocp.model.vehicle import load_vehicle
from odin_ocp.validation.comparison.attitude_choice import choose_attitude, torque_at_limit
from odin_ocp.validation.comparison.measured_attitude import AttitudeTrack, drives_attitude, with_attitude
from odin_ocp.validation.comparison.readings import SensorReadings
from odin_ocp.validation.comparison.simulation import simulate_run
from odin_ocp.validation.diagnosis.named_fits import fit_supported_effects
from odin_ocp.validation.fitting.parameters import (TRANSLATIONAL_PARAMETERS, grey_box_parameters,
                                                   translational_bounds)
from odin_ocp.validation.runs.run_file import Run

DT = 0.02
CHANNELS = ("x", "y", "z", "phi", "theta", "psi", "u", "v", "w", "p", "q", "r")


@pytest.fixture(scope="module")
def odin():
    return load_vehicle()


def _thrusts(seed: int, duration: float = 40.0, hold: float = 2.0) -> tuple[np.ndarray, np.ndarray]:
    """Random piecewise-constant thrusts of the eight thrusters (+-15 N, a new level every ``hold`` s)."""
    rng = np.random.default_rng(seed)
    time = np.arange(0.0, duration + DT / 2, DT)
    levels = rng.uniform(-15.0, 15.0, size=(int(duration / hold) + 1, 8))
    return time, levels[(time / hold).astype(int)]


def _truth_run(vehicle, p, seed: int, name: str, channels=CHANNELS) -> Run:
    """A run whose measurements are the model's own readings with parameter vector ``p`` (no noise)."""
    time, thrusts = _thrusts(seed)
    blank = Run(name, time, {"z": np.zeros(len(time))}, thrusts=thrusts)
    states = simulate_run(blank, vehicle, p=p, method="rk4")
    measured = {c: states[:, CHANNELS.index(c)] for c in channels}
    return Run(name, time, measured, thrusts=thrusts)


def test_driven_translation_reproduces_the_free_one(odin):
    """Fed a free run's own attitude and rates, the driven translation is that run's translation."""
    model = OdinModel(odin)
    run = _truth_run(odin, model.p_nominal, 3, "free")
    assert np.ptp(run.measured["phi"]) > 0.2 and np.ptp(run.measured["psi"]) > 1.0  # it does turn
    driven = with_attitude(run, "measured")
    assert drives_attitude(driven) and not drives_attitude(run)
    states = simulate_run(driven, odin, model=model)
    for k, channel in ((0, "x"), (1, "y"), (2, "z"), (6, "u"), (7, "v"), (8, "w")):
        error = np.max(np.abs(states[:, k] - run.measured[channel]))
        assert error < 2e-3 * max(1.0, np.ptp(run.measured[channel])), (channel, error)


def test_rates_from_the_attitude_slope(odin):
    """Without measured rates, Omega = T^-1 d(Euler)/dt of the attitude recovers the true rates."""
    model = OdinModel(odin)
    run = _truth_run(odin, model.p_nominal, 4, "no_rates", channels=CHANNELS[:9])
    truth = _truth_run(odin, model.p_nominal, 4, "truth")
    track = AttitudeTrack(run)
    inner = slice(50, -50)
    rates = track.rates(run.time - run.time[0])[inner]
    for k, channel in enumerate(("p", "q", "r")):
        reference = truth.measured[channel][inner]
        assert np.sqrt(np.mean((rates[:, k] - reference) ** 2)) < 0.05 * np.std(reference) + 1e-3, channel


def test_dvl_and_depth_read_at_their_offset(odin):
    """A DVL at r reads nu + Omega x r, a depth sensor z + (R r)_z: typed in, not taken from the code."""
    model = OdinModel(odin)
    p = model.p_nominal.copy()
    r_dvl, r_depth = np.array([-0.16, 0.02, 0.11]), np.array([0.3, 0.0, -0.2])
    for a, value in zip("xyz", r_dvl):
        p[model.index[f"sensor_offset.dvl.{a}"]] = value
    for a, value in zip("xyz", r_depth):
        p[model.index[f"sensor_offset.depth.{a}"]] = value
    state = np.zeros((1, 12))
    state[0, 3:6] = [0.0, np.radians(30.0), 0.7]  # pitched 30 deg nose up
    state[0, 6:9] = [0.5, 0.0, 0.1]
    state[0, 9:12] = [0.1, -0.2, 0.3]
    read = SensorReadings(model, p).apply(state)[0]
    p_, q_, r_ = 0.1, -0.2, 0.3
    rx, ry, rz = r_dvl
    assert read[6:9] == pytest.approx([0.5 + q_ * rz - r_ * ry, 0.0 + r_ * rx - p_ * rz, 0.1 + p_ * ry - q_ * rx])
    # Pitch up 30 deg: a point 0.3 m forward is 0.15 m higher (z down), 0.2 m above the CG 0.173 m higher.
    assert read[2] == pytest.approx(-0.3 * 0.5 - 0.2 * np.cos(np.radians(30.0)))


HIDDEN = {"drag.linear.surge": 2.0, "drag.linear.sway": 0.6, "added_mass.heave": 1.5}


def test_driven_fit_recovers_hidden_translational_values(odin):
    """Drag, added mass, the DVL's lever arm, a body force and the delay, fitted on driven runs."""
    model = OdinModel(odin)
    truth = model.p_nominal.copy()
    hidden = {name: factor * truth[model.index[name]] for name, factor in HIDDEN.items()}
    hidden.update({"sensor_offset.dvl.x": -0.16, "sensor_offset.dvl.z": 0.11, "body_force.fy": 3.0,
                   "thruster_delay.d": 0.2})
    for name, value in hidden.items():
        truth[model.index[name]] = value
    runs = [with_attitude(_truth_run(odin, truth, seed, f"hidden_{seed}", channels=CHANNELS[2:9]), "measured")
            for seed in (5, 6)]
    effects = list(HIDDEN) + ["sensor_offset", "body_force", "thruster_delay"]
    _, fit, _, _ = fit_supported_effects(runs, odin, effects, model=model, channels=("z", "u", "v", "w"))
    values = fit.values()
    for name, value in hidden.items():
        assert values[name] == pytest.approx(value, rel=0.03, abs=0.01), name


def test_auto_chooses_measured_for_torques_at_a_limit(odin):
    time, thrusts = _thrusts(7)
    model = OdinModel(odin)
    run = _truth_run(odin, model.p_nominal, 7, "limited", channels=CHANNELS[:9])
    assert choose_attitude([run], odin, model=model).mode == "simulated"  # nothing runs away, no limit
    wrench = np.zeros((len(time), 6))
    wrench[:, 0] = 10.0 * np.sin(time)
    wrench[:, 3] = np.clip(5.0 * np.sin(0.3 * time), -1.0, 1.0)  # clipped at 1 N m most of the run
    commanded = Run("limited", time, run.measured, wrench=wrench)
    assert "tau1 sits at its limit 1 N m" in torque_at_limit(commanded, odin)
    choice = choose_attitude([commanded], odin, model=model)
    assert choice.mode == "measured" and "cannot be simulated" in choice.why
    assert choice.to_dict()["chosen_by"] == "auto"
    assert choose_attitude([commanded], odin, "simulated", model=model).mode == "simulated"


def test_translational_bounds_follow_the_physics():
    """TAUV 2022's file (30 kg, 304.11 N of buoyancy: V = 0.031 m^3): the ceilings are physics, not
    ten times the file's 10 N s/m, which stopped sway and heave drag at 100 N s/m."""
    values = {"mass": 30.0, "buoyancy_force": 304.11, "drag.linear.sway": 10.0, "drag.quadratic.sway": 0.0,
              "added_mass.surge": 10.0}
    volume = 304.11 / (1000.0 * 9.81)
    assert translational_bounds("added_mass.surge", values) == pytest.approx((0.0, 10 * 1000 * volume))
    plate = 0.5 * 1000 * 12 * volume ** (2 / 3)
    assert translational_bounds("drag.quadratic.sway", values) == pytest.approx((0.0, plate))
    assert translational_bounds("drag.linear.sway", values)[1] == pytest.approx(plate) and plate > 500
    assert translational_bounds("buoyancy_force", values) == pytest.approx((0.75 * 294.3, 1.25 * 294.3))
    assert translational_bounds("drag.linear.roll", values) is None
    assert set(grey_box_parameters(["u", "v", "w"])) == set(TRANSLATIONAL_PARAMETERS)
    assert "inertia.roll" in grey_box_parameters(["p", "z"]) and "drag.linear.surge" not in grey_box_parameters(["p", "z"])
    assert "drag.linear.surge" in grey_box_parameters(["p", "u"]) and "buoyancy_force" in grey_box_parameters(["z"])


# ---------------------------------------------------------------- the commands, on a commanded wrench
def _wrench_run(vehicle, p, name: str = "commanded") -> Run:
    """A run commanded by a body wrench whose roll torque sits at a 1 N m limit, measured as a pool AUV
    is (depth, attitude, DVL; no rates), the truth simulated with parameter vector ``p``."""
    time = np.arange(0.0, 40.0 + DT / 2, DT)
    wrench = np.column_stack([20.0 * np.sin(0.4 * time), 10.0 * np.cos(0.3 * time),
                              6.5445 + 5.0 * np.sin(0.5 * time), np.clip(3.0 * np.sin(0.2 * time), -1.0, 1.0),
                              np.zeros(len(time)), 2.0 * np.sin(0.25 * time)])
    blank = Run(name, time, {"z": np.zeros(len(time))}, wrench=wrench)
    states = simulate_run(blank, vehicle, "wrench", p=p, method="rk4")
    channels = ("z", "phi", "theta", "psi", "u", "v", "w")
    return Run(name, time, {c: states[:, CHANNELS.index(c)] for c in channels}, wrench=wrench)


def test_compare_and_fit_commands_drive_the_translation(odin, tmp_path):
    """``compare`` and ``fit --grey-box`` with no --attitude: the tool chooses the measured attitude
    (the roll torque sits at its limit), and the grey box refines the translational parameters."""
    import json

    import yaml

    from odin_ocp.cli import main
    from odin_ocp.validation.runs.run_file import write_run

    model = OdinModel(odin)
    truth = model.p_nominal.copy()
    truth[model.index["drag.linear.surge"]] *= 2.0
    path = write_run(_wrench_run(odin, truth), tmp_path / "commanded.csv")
    assert main(["compare", str(path), "--out", str(tmp_path / "cmp"), "--no-figures", "--no-signatures"]) == 0
    report = json.loads((tmp_path / "cmp" / "compare.json").read_text())
    assert report["attitude"]["attitude"] == "measured" and report["attitude"]["chosen_by"] == "auto"
    assert "phi" not in report["post"]["fit_percent"] and report["post"]["fit_percent"]["u"] < 99.0
    assert main(["fit", str(path), "--grey-box", "--out", str(tmp_path / "fit")]) == 0
    fitted = yaml.safe_load((tmp_path / "fit" / "fitted_vehicle.yaml").read_text())
    nominal = model.p_nominal[model.index["drag.linear.surge"]]
    assert fitted["drag"]["linear"]["surge"] == pytest.approx(2.0 * nominal, rel=0.05)
    assert fitted["inertia"]["roll"] == pytest.approx(model.p_nominal[model.index["inertia.roll"]])  # rotation left alone


def test_driven_plan_refines_the_body_force_with_the_vehicle(odin):
    """A commanded wrench holds what the controller fights at rest: the plan fits a constant body force
    in every model beside the translational parameters (not on trial, where the drag and the added mass
    took that load, ended at their ceilings and were held at the file's values); a user's ``refine``
    that leaves it out keeps it a candidate. The quadratic drag per axis is a candidate too, not
    refined in every model (at pool speeds it trades with the linear drag)."""
    from odin_ocp.validation.diagnosis.method import choose_method
    from odin_ocp.validation.fitting.translational import CANDIDATE_PARAMETERS, translational_plan

    model = OdinModel(odin)
    plan = translational_plan([_wrench_run(odin, model.p_nominal)], odin, model=model)
    refined = ["body_force", "sensor_offset", "thruster_delay", "thrust_dead_zone"]  # the run has a DVL (u v w)
    assert plan.driven and plan.refine[-4:] == refined
    quadratic = [f"drag.quadratic.{axis}" for axis in ("surge", "sway", "heave")]
    assert list(CANDIDATE_PARAMETERS) == quadratic
    assert set(plan.refine[:-4]) == set(TRANSLATIONAL_PARAMETERS) - set(quadratic)
    candidates = [*quadratic, "thruster_lag", "reverse_gain", "supply_sag"]
    assert plan.method()["translational"]["effects"] == candidates
    assert ("the surge's quadratic drag, the sway's quadratic drag, the heave's quadratic drag, a thruster lag, "
            "a weaker reverse thrust and a supply that sags under the thrusters' load as candidates"
            ) in plan.method()["translational"]["why"]
    method = choose_method(plan.runs, None)
    assert plan.drive(method, None, None, None) == candidates
    assert set(refined) <= set(method.parameters)
    given = choose_method(plan.runs, None, refine=["drag.linear.surge"])
    given.parameters = ["drag.linear.surge"]
    assert plan.drive(given, None, None, ["drag.linear.surge"]) == [
        *quadratic, "thruster_lag", "reverse_gain", "supply_sag", "thruster_delay", "thrust_dead_zone", "body_force",
        "sensor_offset"]
    depth_only = Run("depth", plan.runs[0].time, {c: plan.runs[0].measured[c] for c in ("z", "phi", "theta", "psi")},
                     wrench=plan.runs[0].wrench)
    assert "sensor_offset" not in translational_plan([depth_only], odin, "measured", model=model).refine


def test_dead_zone_thrust():
    """Nothing within d of zero, d less beyond, typed in: t - clip(t, -d, d)."""
    import casadi as ca

    from odin_ocp.model.effects import ThrustDeadZone

    command = ca.DM([-5.0, -1.0, 0.0, 0.5, 2.0, 12.0])
    delivered = np.array(ThrustDeadZone().thrust(command, {"d": 1.5})).ravel()
    assert delivered == pytest.approx([-3.5, 0.0, 0.0, 0.0, 0.5, 10.5])
    # A design's commands undo it: 1.5 N more asked for where any thrust is wanted, none where none is.
    from odin_ocp.model.thrusters import commands_for_thrusts

    commands = commands_for_thrusts(np.array([-3.0, 0.0, 2.0]), np.ones(3), 0.5, 1.5)
    assert commands == pytest.approx([-9.0, 0.0, 3.5])  # (-3 - 1.5) / 0.5 in reverse


def test_supply_sag_thrust_and_its_inverse():
    """Every thrust times s, s (1 + c sum|delivered| / 1000) = 1: the load is the delivered
    thrust's; a design's commands undo it in closed form, with the other maps after it."""
    import casadi as ca

    from odin_ocp.model.effects import SupplySag
    from odin_ocp.model.thrusters import commands_for_thrusts

    command = np.array([10.0, -20.0, 0.0, 5.0])
    for c in (4.0, 10.0):
        delivered = np.array(SupplySag().thrust(ca.DM(command), {"c": c})).ravel()
        assert delivered * (1 + c * np.sum(np.abs(delivered)) / 1000) == pytest.approx(command, rel=1e-12)
    # 35 N commanded at c = 4: b = 0.14, s = 2 / (1 + sqrt(1.56)) = 0.889284.
    delivered = np.array(SupplySag().thrust(ca.DM(command), {"c": 4.0})).ravel()
    assert delivered == pytest.approx(command * 0.8892843, rel=1e-6)
    # 8 and 4 N delivered at c = 5: each asked for 1 + 5 x 12 / 1000 = 1.06 times.
    commands = commands_for_thrusts(np.array([8.0, -4.0]), np.ones(2), 1.0, 0.0, 5.0)
    assert commands == pytest.approx([8.48, -4.24])
    assert np.array(SupplySag().thrust(ca.DM(commands), {"c": 5.0})).ravel() == pytest.approx([8.0, -4.0], rel=1e-12)
    # With the other maps: the sag is undone first, then the dead zone, the reverse gain and the gains.
    both = commands_for_thrusts(np.array([[8.0, -4.0]]), np.array([1.0, 2.0]), 0.5, 1.0, 5.0)
    assert both[0] == pytest.approx([8.48 + 1.0, (-4.24 - 1.0) / 0.5 / 2.0])


def test_diagnosis_finds_a_hidden_supply_sag_and_not_one_that_is_not_there(odin):
    """Wrench runs of a vehicle whose thrusts fall with their load (c = 3, hidden: 3-24 % less thrust
    on these runs): a default diagnosis keeps the sag and gives c back; where the truth has none,
    none is kept."""
    import odin_ocp

    model = OdinModel(odin)
    for hidden in (3.0, 0.0):
        truth = model.p_nominal.copy()
        truth[model.index["supply_sag.c"]] = hidden
        runs = [_dead_zone_run(odin, truth, seed) for seed in (11, 12, 13)]
        kept = {s["effect"]: s["params"] for s in odin_ocp.diagnose(runs, vehicle=odin).to_dict()["selected"]}
        assert kept.get("supply_sag", {"c": 0.0})["c"] == pytest.approx(hidden, rel=0.05, abs=0.02)



@pytest.mark.parametrize("effect", ["supply_sag", "thrust_dead_zone"])
def test_a_negative_sag_or_dead_zone_in_a_vehicle_file_is_refused(tmp_path, effect):
    import yaml

    from odin_ocp.model.vehicle import VehicleFileError

    document = yaml.safe_load((Path(__file__).resolve().parents[1] / "problems" / "tauv_2022.yaml").read_text())
    name = {"supply_sag": "c", "thrust_dead_zone": "d"}[effect]
    document.setdefault("effects", {})[effect] = {name: -1.0}
    path = tmp_path / "negative.yaml"
    path.write_text(yaml.safe_dump(document))
    with pytest.raises(VehicleFileError, match=rf"negative.yaml: field 'effects.{effect}.{name}' must not be negative, "
                                               r"got -1$"):
        load_vehicle(path)

def _dead_zone_run(vehicle, p, seed: int) -> Run:
    """A wrench run whose sway and surge commands dwell near zero, then push (a controller at rest,
    then moving), measured as a pool AUV is; the truth simulated with ``p``."""
    rng = np.random.default_rng(seed)
    time = np.arange(0.0, 40.0 + DT / 2, DT)
    hold = 2.5
    levels = rng.uniform(-1.0, 1.0, size=(int(40.0 / hold) + 1, 2)) * np.where(rng.random((int(40.0 / hold) + 1, 1)) < 0.5, 6.0, 25.0)
    steps = levels[(time / hold).astype(int)]
    wrench = np.column_stack([steps[:, 0], steps[:, 1], 6.5445 + 2.0 * np.sin(0.5 * time),
                              np.clip(3.0 * np.sin(0.2 * time), -1.0, 1.0), np.zeros(len(time)), np.zeros(len(time))])
    blank = Run(f"dz_{seed}", time, {"z": np.zeros(len(time))}, wrench=wrench)
    states = simulate_run(blank, vehicle, "wrench", p=p, method="rk4")
    channels = ("z", "phi", "theta", "psi", "u", "v", "w")
    return Run(f"dz_{seed}", time, {c: states[:, CHANNELS.index(c)] for c in channels}, wrench=wrench)


def test_diagnosis_finds_a_hidden_dead_zone_and_not_one_that_is_not_there(odin):
    """A default diagnosis of wrench runs (the translation driven by the measured attitude, the dead
    zone refined with the vehicle's parameters) gives back the thrusters' dead zone where the truth
    has one (1.2 N, hidden), and keeps none where the truth has none."""
    import odin_ocp

    model = OdinModel(odin)
    for hidden in (1.2, 0.0):
        truth = model.p_nominal.copy()
        truth[model.index["thrust_dead_zone.d"]] = hidden
        runs = [_dead_zone_run(odin, truth, seed) for seed in (11, 12, 13)]
        diagnosis = odin_ocp.diagnose(runs, vehicle=odin)
        kept = {s["effect"]: s["params"] for s in diagnosis.to_dict()["selected"]}
        assert diagnosis.to_dict()["method"]["attitude"] == "measured"
        # Where there is none it comes back at 0 (within a tenth of its 0.1 N resolution), or is held there.
        assert kept.get("thrust_dead_zone", {"d": 0.0})["d"] == pytest.approx(hidden, rel=0.05, abs=0.01)


def test_a_driven_diagnosis_of_physics_no_candidate_has_says_so(odin, tmp_path):
    """Runs whose truth pushes sideways in proportion to the surge speed (a skeg, none of the
    effects): fitted on two, validated on a third, the diagnosis says not explained and that
    physics no candidate covers is missing; the headline judges the runs left out by the wrench
    they were planned with (it raised on a run without applied inputs)."""
    import odin_ocp

    from .test_effect_files import SKEG

    path = tmp_path / "skeg.py"
    path.write_text(SKEG)
    truth = odin.with_effect_files([str(path)])
    model = OdinModel(truth)
    p = model.p_nominal.copy()
    p[model.index["skeg.c"]] = 60.0  # the truth's, beyond the bounds a fit of it would keep
    runs = [_dead_zone_run(truth, p, seed) for seed in (21, 22, 23)]
    diagnosis = odin_ocp.diagnose(runs[:2], validate=runs[2:], vehicle=odin)
    headline = "\n".join(diagnosis.headline())
    assert "NOT explained" in headline and "physics no candidate covers" in headline
    assert "skeg" not in headline


def test_a_final_model_whose_step_stopped_at_the_cap_is_continued_and_written(odin, monkeypatch):
    """A step of the selection path stopped at its iteration cap is not the answer: the final model
    is fitted on until it converges, and written (seven TAUV runs, a reverse gain and a thruster lag
    on top of the refined block: the step stopped at 40 iterations, and nothing was written)."""
    import odin_ocp

    diagnose_module = importlib.import_module("odin_ocp.validation.diagnosis.diagnose")  # the module, not the function
    model = OdinModel(odin)
    truth = model.p_nominal.copy()
    truth[model.index["reverse_gain.r"]] = 0.8
    runs = [_dead_zone_run(odin, truth, seed) for seed in (21, 22, 23)]
    plain_path = diagnose_module._select_stepwise

    def stopping_path(fitter, diagnosis, *args, **kwargs):
        plain_path(fitter, diagnosis, *args, **kwargs)
        diagnosis.steps[-1] = dataclasses.replace(diagnosis.steps[-1], success=False,
                                                  message="iteration limit reached")

    monkeypatch.setattr(diagnose_module, "_select_stepwise", stopping_path)
    diagnosis = odin_ocp.diagnose(runs, vehicle=odin)
    assert diagnosis.selected[-1] == "reverse_gain"
    assert diagnosis.final.success and diagnosis.fitted_vehicle() is not None
    assert diagnosis.final.params["reverse_gain"]["r"] == pytest.approx(0.8, rel=0.03)


def test_an_effect_whose_final_fit_is_not_physics_is_cut_from_the_path_and_said(odin, monkeypatch):
    """The candidate check judges an effect on its own fit; fitted to the end with the rest of
    the path it may leave physics (a TAUV reverse gain 1.489 at the check, 1.5 at its bound once
    polished). Such a model is not the answer: the path is cut before that effect, and the
    verdict says why (a hidden reverse gain of 1.3, above the 1.1 the physics allows, forced onto
    the path)."""
    import odin_ocp

    diagnose_module = importlib.import_module("odin_ocp.validation.diagnosis.diagnose")
    model = OdinModel(odin)
    truth = model.p_nominal.copy()
    truth[model.index["reverse_gain.r"]] = 1.3
    runs = [_dead_zone_run(odin, truth, seed) for seed in (21, 22, 23)]
    plain_path = diagnose_module._select_stepwise
    forced = {}

    def path_with_reverse_gain(fitter, diagnosis, *args, **kwargs):
        plain_path(fitter, diagnosis, *args, **kwargs)
        if "reverse_gain" not in diagnosis.selected:
            fit = fitter.fit(diagnosis.selected + ["reverse_gain"],
                             warm=diagnosis.steps[-1] if diagnosis.steps else diagnosis.baseline)
            diagnosis.selected.append("reverse_gain")
            diagnosis.steps.append(fit)
        forced["r"] = diagnosis.steps[-1].params["reverse_gain"]["r"]

    monkeypatch.setattr(diagnose_module, "_select_stepwise", path_with_reverse_gain)
    diagnosis = odin_ocp.diagnose(runs, vehicle=odin)
    assert forced["r"] == pytest.approx(1.3, rel=0.03)  # the forced step did fit the truth
    assert "reverse_gain" not in diagnosis.selected and "reverse_gain" not in diagnosis.final.params
    said = [w for w in diagnosis.warnings if w.startswith("reverse_gain left out of the final model")]
    assert said and "outside what the physics allows [0.4, 1.1]" in said[0]
