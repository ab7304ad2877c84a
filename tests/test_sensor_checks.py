"""Sensor checks (docs/spec.md section 7 "sensor_checks"): measured channels against each other.

Synthetic runs logged as a real vehicle logs them (a gyro at 200 Hz, attitude and depth at
10 Hz) are written, then one channel is corrupted by a known amount in the file: the check
must name that channel, with that size, and nothing on a clean run.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from odin_ocp.cli import main
from odin_ocp.model.attitude import quaternion_from_euler_np, rotation_from_quaternion_np
from odin_ocp.model.schedule import schedule_from_dict
from odin_ocp.model.vehicle import load_vehicle
from odin_ocp.validation.comparison.sensor_checks import WINDOW, check_sensors, trusted_run
from odin_ocp.validation.diagnosis.diagnose import diagnose
from odin_ocp.validation.runs.run_file import read_run, write_run
from odin_ocp.validation.runs.synthetic import synthesize

REPO = Path(__file__).resolve().parents[1]
HEAVY = REPO / "problems" / "bluerov2_heavy.yaml"
#: Yaw, roll and pitch torques in turn, held a few seconds each (the 2016 BlueROV's runs).
TELEGRAPH = {"name": "telegraph", "arcs": [
    {"duration": 2, "wrench": {"tau3": 0}}, {"duration": 4, "wrench": {"tau3": 4}},
    {"duration": 4, "wrench": {"tau1": 3}}, {"duration": 4, "wrench": {"tau2": -3}},
    {"duration": 4, "wrench": {"tau3": -4, "tau2": 2}}, {"duration": 4, "wrench": {"tau1": -3}}]}
#: Small torques: the vehicle rolls and turns slowly near level. An offset d of the logged phi is
#: a rotation about the body roll axis; turned with the vehicle by an angle a it shows in the
#: other axes too (about d a), so the size of a drift alone is read off a run that turns little.
HOVER = {"name": "hover", "arcs": [
    {"duration": 4, "wrench": {"tau1": 0.4}}, {"duration": 6, "wrench": {"tau3": 0.03}},
    {"duration": 6, "wrench": {"tau1": -0.4}}, {"duration": 6, "wrench": {"tau3": -0.03}}]}
#: A fused attitude drifts and is pulled back by the accelerometer: the drift restarts every
#: RESET s (twice a check window: each window sees the drift of one window).
RESET = 4.0
GYRO_RUN = ["p", "q", "r", "z", "phi", "theta", "psi"]
RATES = {"p": 200, "q": 200, "r": 200}


@pytest.fixture(scope="module")
def heavy():
    return load_vehicle(HEAVY)


def _synthetic(heavy, directory: Path, seed: int, channels=GYRO_RUN, plan=TELEGRAPH, effects=None) -> Path:
    run, _ = synthesize(schedule_from_dict(plan), heavy, effects=effects, seed=seed, channels=channels, rates=RATES,
                        name=f"telegraph_{seed}")
    return write_run(run, directory / f"run_{seed}.csv")


def _corrupt(path: Path, out: Path, change) -> Path:
    """The run file with ``change(run)`` applied to its channels (SI), written again."""
    run = read_run(path)
    change(run)
    return write_run(run, out)


def _add_drift(channel: str, degrees_per_second: float, reset: float | None = RESET):
    """A drift of ``degrees_per_second`` of one angle, restarted every ``reset`` s (None: never)."""
    def change(run):
        t = run.time - run.time[0]
        t = np.mod(t + 1e-9, reset) if reset else t
        run.measured[channel] = run.measured[channel] + np.radians(degrees_per_second) * t
    return change


@pytest.mark.parametrize("seed", [1, 2, 3])
def test_a_clean_synthetic_run_is_not_flagged(heavy, tmp_path, seed):
    checks = check_sensors(read_run(_synthetic(heavy, tmp_path, seed)))
    attitude = next(c for c in checks.checks if c.check == "attitude vs rates")
    assert attitude.disagrees == () and checks.distrusted == ()
    # Noise of 0.2 deg at both ends of a window: a median of about 0.19 deg.
    assert max(attitude.size.values()) < 0.5
    assert checks.used == tuple(GYRO_RUN_ORDER)


GYRO_RUN_ORDER = ("z", "phi", "theta", "psi", "p", "q", "r")


@pytest.mark.parametrize("drift", [1.5, -3.0])
def test_a_drifting_roll_angle_is_flagged_with_its_size(heavy, tmp_path, drift):
    path = _corrupt(_synthetic(heavy, tmp_path, 4, plan=HOVER), tmp_path / "drifting.csv", _add_drift("phi", drift))
    checks = check_sensors(read_run(path))
    attitude = next(c for c in checks.checks if c.check == "attitude vs rates")
    assert attitude.disagrees == ("phi",) and checks.distrusted == ("phi",)
    # drift deg/s over a window of WINDOW s, about the roll axis (the vehicle stays near level).
    assert attitude.size["phi"] == pytest.approx(abs(drift) * WINDOW, rel=0.1)
    assert f"{abs(drift) * WINDOW:.1f}" in attitude.words or f"{attitude.size['phi']:.1f}" in attitude.words
    assert "phi" not in checks.used and "p" in checks.used


def test_a_drift_on_a_tumbling_run_is_flagged_at_least_its_size(heavy, tmp_path):
    path = _corrupt(_synthetic(heavy, tmp_path, 4), tmp_path / "drifting.csv", _add_drift("phi", 1.0))
    attitude = check_sensors(read_run(path)).checks[0]
    assert "phi" in attitude.disagrees and attitude.size["phi"] > 0.9 * 1.0 * WINDOW


def test_a_heading_that_wraps_and_a_pitch_through_90_are_not_flagged(tmp_path):
    """ODIN spun through pitch +-90 deg: phi and psi jump by 180 deg in the file, the rotation does not."""
    spin = {"name": "spin", "arcs": [{"duration": 1, "wrench": {"F3": 6.5445}},
                                     {"duration": 9, "wrench": {"F3": 6.5445, "tau1": 0.5, "tau2": 30.0}}]}
    run, _ = synthesize(schedule_from_dict(spin), seed=7, channels=["p", "q", "r", "phi", "theta", "psi"],
                        rates=RATES, name="spin")
    path = write_run(run, tmp_path / "spin.csv")
    read = read_run(path)
    assert np.nanmax(np.abs(np.degrees(read.measured["theta"]))) > 85  # it does pass pitch 90 deg
    checks = check_sensors(read)
    assert checks.distrusted == ()
    # And a 2 deg/s drift of theta on the same run is found, also there.
    drifted = check_sensors(read_run(_corrupt(path, tmp_path / "spin_drift.csv", _add_drift("theta", 2.0))))
    attitude = drifted.checks[0]
    assert "theta" in attitude.disagrees
    assert max(attitude.size.values()) == pytest.approx(4.0, rel=0.25)


def test_a_second_depth_source_with_a_lever_arm_agrees_and_a_step_does_not(heavy, tmp_path):
    path = _synthetic(heavy, tmp_path, 5)
    run = read_run(path)
    finite = np.isfinite(run.measured["z"]) & np.isfinite(run.measured["phi"])
    angles = np.column_stack([run.measured[c][finite] for c in ("phi", "theta", "psi")])
    down_x = rotation_from_quaternion_np(quaternion_from_euler_np(angles))[:, 2, 0]
    pressure = np.full(len(run.time), np.nan)
    # A pressure sensor 0.2 m ahead of the point z refers to, 1 cm of noise.
    rng = np.random.default_rng(0)
    pressure[finite] = run.measured["z"][finite] - 0.2 * down_x + 0.01 * rng.standard_normal(finite.sum())
    run.extra["depth_pressure"] = pressure
    checks = check_sensors(read_run(write_run(run, tmp_path / "pressure.csv")))
    depth = next(c for c in checks.checks if c.check == "depth vs depth_pressure")
    assert depth.disagrees == ()
    assert depth.extra["lever_arm_x"] == pytest.approx(0.2, abs=0.03)
    # A 0.3 m jump of the pressure half way (a sensor fault): standard deviation 0.15 m.
    half = run.time - run.time[0] > 0.5 * (run.time[-1] - run.time[0])
    run.extra["depth_pressure"] = pressure + 0.3 * half
    checks = check_sensors(read_run(write_run(run, tmp_path / "jump.csv")))
    depth = next(c for c in checks.checks if c.check == "depth vs depth_pressure")
    assert depth.disagrees == ("z",) and "z" in checks.distrusted
    assert depth.size["z"] == pytest.approx(0.15, rel=0.15)


def test_depth_against_a_dvl(heavy, tmp_path):
    path = _synthetic(heavy, tmp_path, 6, channels=GYRO_RUN + ["u", "v", "w"])
    clean = check_sensors(read_run(path))
    motion = next(c for c in clean.checks if c.check == "depth vs vertical motion")
    assert motion.disagrees == ()
    drifting = check_sensors(read_run(_corrupt(path, tmp_path / "sinking.csv", _sink(0.05))))
    motion = next(c for c in drifting.checks if c.check == "depth vs vertical motion")
    assert motion.disagrees == ("z",)
    assert motion.size["z"] == pytest.approx(0.05 * WINDOW, rel=0.15)


def _sink(metres_per_second):
    def change(run):
        run.measured["z"] = run.measured["z"] + metres_per_second * (run.time - run.time[0])
    return change


def test_trusted_run_keeps_only_the_start_of_a_distrusted_channel(heavy, tmp_path):
    run = read_run(_synthetic(heavy, tmp_path, 8))
    kept = trusted_run(run, ("z", "theta", "psi", "p", "q", "r"))
    late = run.time - run.time[0] > 1.0
    assert np.all(np.isnan(kept.measured["phi"][late])) and np.isfinite(kept.measured["phi"][~late]).any()
    assert np.array_equal(kept.measured["theta"], run.measured["theta"], equal_nan=True)
    assert trusted_run(run, run.channels) is run


def test_diagnose_leaves_the_drifting_channel_out_and_says_so(heavy, tmp_path):
    path = _corrupt(_synthetic(heavy, tmp_path, 9), tmp_path / "drifting.csv", _add_drift("phi", 2.0))
    run = read_run(path)
    diagnosis = diagnose([run], heavy, ["drag"], holdout=False)
    report = diagnosis.report()
    assert report["sensor_checks"][0]["distrusted"] == ["phi"]
    assert "phi" not in report["sensor_checks"][0]["used"]
    assert "Sensor check: " in diagnosis.verdict() and "phi" in diagnosis.verdict()
    # A 2 deg/s drift left in the fit would leave phi far above its noise; left out, the
    # (unchanged) model explains what is fitted.
    assert not any(u["channel"] == "phi" for u in report["unexplained"])
    trusting = diagnose([run], heavy, ["drag"], holdout=False, trust_all=True).report()
    assert "phi" in trusting["sensor_checks"][0]["used"]
    assert any(u["channel"] == "phi" for u in trusting["unexplained"])


def test_the_options_reach_the_report(heavy, tmp_path, capsys):
    path = _corrupt(_synthetic(heavy, tmp_path, 10), tmp_path / "drifting.csv", _add_drift("phi", 2.0))
    code = main(["diagnose", str(path), "--vehicle", str(HEAVY), "--effects", "drag", "--json", "--no-figures",
                 "--channels", "psi,r", "--out", str(tmp_path / "d")])
    assert code == 0
    report = json.loads(capsys.readouterr().out)
    assert report["sensor_checks"][0]["used"] == ["psi", "r"]
    assert set(report["final"]["rmse"]) <= {"psi", "r", "z", "phi", "theta", "p", "q"}
    code = main(["compare", str(path), "--vehicle", str(HEAVY), "--no-figures", "--no-signatures",
                 "--out", str(tmp_path / "c")])
    compared = json.loads((tmp_path / "c" / "compare.json").read_text())
    assert compared["sensor_checks"]["distrusted"] == ["phi"]
    assert compared["sensor_checks"]["checks"][0]["size"]["phi"] == pytest.approx(4.0, rel=0.1)


def test_a_bad_channel_name_is_a_one_line_error(heavy, tmp_path, capsys):
    path = _synthetic(heavy, tmp_path, 11)
    code = main(["diagnose", str(path), "--vehicle", str(HEAVY), "--channels", "phi,bogus"])
    err = capsys.readouterr().err.strip()
    assert code != 0 and "bogus" in err and len(err.splitlines()) == 1


# ---------------------------------------------------------------- the 2016 BlueROV runs
TUMBLING = ("pitch_roll_1_2016-04-18-13-11-33", "pitch_roll_2_2016-04-18-13-25-02")


@pytest.mark.parametrize("stem", TUMBLING)
def test_the_tumbling_runs_fused_attitude_disagrees_with_the_rates(stem, shared_data, tmp_path):
    from odin_ocp.validation.runs.logs import import_log

    imported = import_log([shared_data / "bluerov-2016" / f"{stem}.bag"], REPO / "problems" / "bluerov_2016_map.yaml")
    run = read_run(imported.write(tmp_path / "run.csv"))
    checks = check_sensors(run)
    attitude = next(c for c in checks.checks if c.check == "attitude vs rates")
    # What the thesis found: the fused angles do not follow the rates' kinematics.
    assert "phi" in attitude.disagrees and "phi" in checks.distrusted
    assert set(checks.used) >= {"p", "q", "r", "z"}
    # The fused depth and the pressure differ by a lever arm along the body x axis of
    # 0.145 m (found independently by a regression on the raw bag).
    depth = next(c for c in checks.checks if c.check == "depth vs depth_pressure")
    assert depth.disagrees == ()
    assert depth.extra["lever_arm_x"] == pytest.approx(0.145, abs=0.02)
    assert depth.extra["std_before_lever_arm"] > 2 * depth.size["z"]


def test_the_verdict_does_not_judge_the_start_samples_of_a_distrusted_channel(heavy, tmp_path):
    """A distrusted channel keeps its first second for the start pose; the adequacy tests, which
    judge the model against what is measured, leave it out."""
    path = _corrupt(_synthetic(heavy, tmp_path, 12, plan=HOVER), tmp_path / "drifting.csv", _add_drift("phi", 2.0))
    report = diagnose([read_run(path)], heavy, ["drag"], holdout=False).report()
    assert report["sensor_checks"][0]["distrusted"] == ["phi"]
    assert all(u["channel"] != "phi" for u in report["unexplained"])


def test_fit_names_the_distrusted_channel_and_trust_all_fits_it_all_the_same(heavy, tmp_path, capsys):
    run = _synthetic(heavy, tmp_path, 13, plan=HOVER, effects={"drag": {"roll": 1.5}})
    path = _corrupt(run, tmp_path / "drifting.csv", _add_drift("phi", 2.0))
    assert main(["fit", str(path), "--vehicle", str(HEAVY), "--effect", "drag", "--out", str(tmp_path / "f")]) == 0
    err = capsys.readouterr().err
    import re

    size = re.search(r"sensor check: telegraph_13: phi: the fused attitude drifts ([\d.]+) deg per 2 s", err)
    assert size and float(size.group(1)) == pytest.approx(2.0 * WINDOW, rel=0.1)
    assert main(["fit", str(path), "--vehicle", str(HEAVY), "--effect", "drag", "--trust-all",
                 "--out", str(tmp_path / "g")]) == 0
    err = capsys.readouterr().err
    assert "telegraph_13: trust-all: the fit uses z, phi, theta, psi, p, q, r all the same" in err


# ---------------------------------------------------------------- the trusted sensors checked too (issue 27 item 20)
def _scale(channel: str, factor: float):
    def change(run):
        run.measured[channel] = run.measured[channel] * factor
    return change


#: Up and down by a metre or so (a DVL's w then shows a sign).
BOB = {"name": "bob", "arcs": [{"duration": 2, "wrench": {"F3": 0}}, {"duration": 4, "wrench": {"F3": 25}},
                               {"duration": 4, "wrench": {"F3": -25}}, {"duration": 4, "wrench": {"F3": 25}},
                               {"duration": 4, "wrench": {"F3": -25}}]}


@pytest.mark.parametrize("factor, words", [(-1.0, "the opposite sign"),
                                           (np.degrees(1.0), "deg/s written under a rad/s header")])
def test_a_gyro_axis_with_a_sign_or_unit_mistake_is_blamed_not_the_attitude(heavy, tmp_path, factor, words):
    """It blamed the fused attitude for the gyro's mistake, and left phi, theta, psi out of the fit."""
    path = _corrupt(_synthetic(heavy, tmp_path, 4), tmp_path / "gyro.csv", _scale("p", factor))
    checks = check_sensors(read_run(path))
    attitude = next(c for c in checks.checks if c.check == "attitude vs rates")
    assert checks.distrusted == ("p",), attitude.words
    assert checks.used == ("z", "phi", "theta", "psi", "q", "r")
    assert attitude.extra["rate_mistake"]["factor"] == pytest.approx(factor)
    assert max(attitude.extra["rate_mistake"]["sizes_undone"].values()) < 0.5  # the noise, undone
    assert attitude.words.startswith("p: the gyro's rate disagrees with the fused attitude (phi")
    assert f"p divided by {factor:+.4g} agrees to" in attitude.words
    assert attitude.words.endswith(f"as with {words} in p: p left out of the fit, phi, theta, psi kept")


def test_a_drift_with_a_scaled_gyro_axis_elsewhere_still_blames_the_attitude(heavy, tmp_path):
    """A drift is no sign or unit mistake: no gyro axis undone makes the attitude agree."""
    path = _corrupt(_synthetic(heavy, tmp_path, 4, plan=HOVER), tmp_path / "drift.csv", _add_drift("phi", 2.0))
    checks = check_sensors(read_run(path))
    assert checks.distrusted == ("phi",)
    assert "rate_mistake" not in checks.checks[0].extra


def test_a_dvl_with_the_opposite_sign_is_blamed_not_the_depth(heavy, tmp_path):
    path = _corrupt(_synthetic(heavy, tmp_path, 6, channels=GYRO_RUN + ["u", "v", "w"], plan=BOB),
                    tmp_path / "dvl.csv", _scale("w", -1.0))
    checks = check_sensors(read_run(path))
    motion = next(c for c in checks.checks if c.check == "depth vs vertical motion")
    assert motion.disagrees == ("z",) and checks.distrusted == ("w",), motion.words
    assert motion.extra["gain"] == pytest.approx(-1.0, rel=0.1)
    assert motion.words.startswith("w: the vertical speed disagrees with z: the depth changes -")
    assert "as with the opposite sign in w: w left out of the fit, z kept" in motion.words


@pytest.mark.parametrize("factor, words", [(100.0, "cm written as m"), (-1.0, "the opposite sign")])
def test_a_pressure_depth_in_cm_or_of_the_other_sign_is_named_and_z_kept(heavy, tmp_path, factor, words):
    run = read_run(_synthetic(heavy, tmp_path, 5))
    rng = np.random.default_rng(0)
    pressure = run.measured["z"] * factor + 0.01 * rng.standard_normal(len(run.time))
    run.extra["depth_pressure"] = pressure
    checks = check_sensors(read_run(write_run(run, tmp_path / "pressure.csv")))
    depth = next(c for c in checks.checks if c.check == "depth vs depth_pressure")
    assert depth.disagrees == ("z",) and checks.distrusted == () and "z" in checks.used, depth.words
    assert depth.extra["gain"] == pytest.approx(1 / factor, rel=0.05)
    assert depth.words.startswith(f"depth_pressure: disagrees with z: z reads {depth.extra['gain']:+.4g} times "
                                  f"depth_pressure, as with {words} in depth_pressure")


def test_a_lever_arm_no_vehicle_has_is_not_accepted(heavy, tmp_path):
    """A 72 m lever arm was accepted: the difference of the two depths followed the pitch 72 times over."""
    run = read_run(_synthetic(heavy, tmp_path, 5))
    finite = np.isfinite(run.measured["z"]) & np.isfinite(run.measured["phi"])
    angles = np.column_stack([run.measured[c][finite] for c in ("phi", "theta", "psi")])
    down_x = rotation_from_quaternion_np(quaternion_from_euler_np(angles))[:, 2, 0]
    pressure = np.full(len(run.time), np.nan)
    pressure[finite] = run.measured["z"][finite] - 72.0 * down_x
    run.extra["depth_pressure"] = pressure
    checks = check_sensors(read_run(write_run(run, tmp_path / "arm.csv")))
    depth = next(c for c in checks.checks if c.check == "depth vs depth_pressure")
    assert depth.extra["lever_arm_x"] == pytest.approx(72.0, rel=0.02)
    assert depth.disagrees == ("z",) and checks.distrusted == ()
    assert "the two agree only with a lever arm of 72 m, which no sensor on a vehicle has" in depth.words
