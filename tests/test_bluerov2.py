"""The BlueROV2 Heavy, a second real vehicle (issue 15): its file, the exact pure surge, the
6-DOF surge, and a diagnosis of a synthetic run with a hidden effect.

The 1-DOF optimum is computed here in closed form, independently of the solver: bang-bang
with one switch, m v' = u - D1 v - D2 v|v|. From rest with push U the two roots r1 > 0 > r2
of D2 v^2 + D1 v - U give v(t) and x(t) through exponentials that decay (stable long after
the vehicle reaches its terminal speed r1); braking with -U from v0, D1^2 < 4 D2 U, the
speed follows a tangent and the distance a log-cosine.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest
from scipy.integrate import solve_ivp
from scipy.optimize import brentq

from odin_ocp.cli import main
from odin_ocp.design.problem import load_problem
from odin_ocp.model.thrusters import allocation_matrix, allocation_pseudoinverse, wrench_to_thrusts
from odin_ocp.model.vehicle import configuration_from_geometry, load_vehicle

ROOT = Path(__file__).resolve().parents[1]
PROBLEMS = ROOT / "problems"
VEHICLE_FILE = PROBLEMS / "bluerov2_heavy.yaml"
BLUEROV2 = load_vehicle(VEHICLE_FILE)

# The note's matrix (ArduSub Heavy frame), typed in from bluerov2-heavy.md.
HEAVY_TCM = np.array([
    [0.707, 0.707, 0.707, 0.707, 0, 0, 0, 0],
    [-0.707, 0.707, 0.707, -0.707, 0, 0, 0, 0],
    [0, 0, 0, 0, -1, 1, 1, -1],
    [0, 0, 0, 0, -0.21805, -0.21805, 0.21805, 0.21805],
    [0, 0, 0, 0, -0.12, 0.12, -0.12, 0.12],
    [-0.1888, 0.1888, -0.1888, 0.1888, 0, 0, 0, 0]])


# ------------------------------------------------------------------ closed-form 1-DOF optimum
def accelerate(m, d1, d2, push, t):
    """Speed and distance t s after rest under m v' = push - d1 v - d2 v^2."""
    a = d2 / m
    root = math.sqrt(d1 * d1 + 4 * d2 * push)
    r1 = 2 * push / (d1 + root)                 # terminal speed, without cancellation
    r2 = -(d1 + root) / (2 * d2)
    q = r1 / -r2
    decay = math.exp(-a * (r1 - r2) * t)
    v = r1 - (r1 - r2) * q * decay / (1 + q * decay)
    x = r1 * t - (math.log1p(q) - math.log1p(q * decay)) / a
    return v, x


def brake(m, d1, d2, push, v0):
    """Time and distance to stop from v0 under m v' = -push - d1 v - d2 v^2."""
    a, b = d2 / m, d1 / (2 * d2)
    omega = math.sqrt(push / d2 - b * b)        # D1^2 < 4 D2 U for both vehicles
    start, end = math.atan((v0 + b) / omega), math.atan(b / omega)
    t = (start - end) / (a * omega)
    return t, math.log(math.cos(end) / math.cos(start)) / a - b * t


def bang_bang_optimum(m, d1, d2, push, distance, braking=None):
    """(minimum time, switch time) of the rest-to-rest 1-DOF motion over ``distance``
    (pushing with ``push``, braking with ``braking``, default the same)."""
    braking = push if braking is None else braking

    def miss(switch):
        v, x = accelerate(m, d1, d2, push, switch)
        return x + brake(m, d1, d2, braking, v)[1] - distance
    switch = brentq(miss, 1e-9, 1e3, xtol=1e-14, rtol=1e-15)
    return switch + brake(m, d1, d2, braking, accelerate(m, d1, d2, push, switch)[0])[0], switch


def test_closed_form_gives_the_spec_numbers_for_odin():
    total, switch = bang_bang_optimum(126.55 + 70, 35.789, 36.836, 15.0, 4.0)
    assert abs(total - 17.957813) < 1e-6 and abs(switch - 15.030366) < 1e-6
    assert abs(bang_bang_optimum(196.55, 35.789, 36.836, 13.0, 3.0)[0] - 16.084565) < 1e-6


def test_closed_form_stays_exact_at_the_bluerov2s_terminal_speed():
    m, d1, d2, push = 13.5 + 6.36, 13.7, 141.0, 40.0
    terminal = (-d1 + math.sqrt(d1 ** 2 + 4 * d2 * push)) / (2 * d2)
    times = [0.1, 0.5, 1.0, 3.0, 8.3]
    ode = solve_ivp(lambda t, s: [s[1], (push - d1 * s[1] - d2 * s[1] * abs(s[1])) / m], (0, 8.3), [0, 0],
                    t_eval=times, rtol=1e-12, atol=1e-14, method="DOP853")
    for t, x_ode, v_ode in zip(times, ode.y[0], ode.y[1]):
        v, x = accelerate(m, d1, d2, push, t)
        assert v == pytest.approx(v_ode, abs=1e-10) and x == pytest.approx(x_ode, abs=1e-10)
    assert terminal - accelerate(m, d1, d2, push, 1.0)[0] < 1e-3 * terminal    # at terminal speed within 1 s
    stop, _ = brake(m, d1, d2, push, terminal)
    ode = solve_ivp(lambda t, s: [s[1], (-push - d1 * s[1] - d2 * s[1] * abs(s[1])) / m], (0, stop),
                    [0, terminal], rtol=1e-12, atol=1e-14, method="DOP853")
    assert ode.y[1, -1] == pytest.approx(0, abs=1e-9)
    assert brake(m, d1, d2, push, terminal)[1] == pytest.approx(ode.y[0, -1], abs=1e-10)


# ------------------------------------------------------------------ the vehicle file
def test_vehicle_file_holds_table_a1_and_the_heavy_frame():
    v = BLUEROV2.values
    assert v["mass"] == 13.5 and v["buoyancy_force"] == pytest.approx(1000 * 9.81 * 0.0134)
    assert BLUEROV2.net_weight == pytest.approx(13.5 * 9.81 - 1000 * 9.81 * 0.0134)   # +0.981 N: sinks
    expected = {"added_mass.surge": 6.36, "added_mass.sway": 7.12, "added_mass.heave": 18.68,
                "inertia.roll": 0.26, "inertia.pitch": 0.23, "inertia.yaw": 0.37,
                "added_inertia.roll": 0.189, "added_inertia.pitch": 0.135, "added_inertia.yaw": 0.222,
                "drag.linear.surge": 13.7, "drag.linear.sway": 0.0, "drag.linear.heave": 33.0,
                "drag.linear.roll": 0.0, "drag.linear.pitch": 0.8, "drag.linear.yaw": 0.0,
                "drag.quadratic.surge": 141, "drag.quadratic.sway": 217, "drag.quadratic.heave": 190,
                "drag.quadratic.roll": 1.19, "drag.quadratic.pitch": 0.47, "drag.quadratic.yaw": 1.5,
                "cb_offset.z": -0.01}
    assert {k: v[k] for k in expected} == expected
    np.testing.assert_array_equal(allocation_matrix(BLUEROV2), HEAVY_TCM)
    assert np.all(BLUEROV2.thrust_forward == 51.43) and np.all(BLUEROV2.thrust_reverse == 39.9)
    assert BLUEROV2.command_voltage == 16 and BLUEROV2.thruster_tables == ()


def test_positions_and_directions_give_the_published_matrix():
    """The note's geometry (horizontal thrusters taken at the CG's depth, as the matrix does)."""
    positions = [(0.156, 0.111, 0), (0.156, -0.111, 0), (-0.156, 0.111, 0), (-0.156, -0.111, 0),
                 (-0.12, 0.21805, 0), (-0.12, -0.21805, 0), (0.12, 0.21805, 0), (0.12, -0.21805, 0)]
    directions = [(1, -1, 0), (1, 1, 0), (1, 1, 0), (1, -1, 0), (0, 0, -1), (0, 0, 1), (0, 0, 1), (0, 0, -1)]
    np.testing.assert_allclose(configuration_from_geometry(positions, directions), HEAVY_TCM, atol=2e-4)


def test_allocation_is_the_minimum_norm_inverse_of_the_matrix():
    rng = np.random.default_rng(3)
    wrench = rng.normal(size=(20, 6))
    thrusts = wrench_to_thrusts(BLUEROV2, wrench)
    np.testing.assert_allclose(thrusts @ HEAVY_TCM.T, wrench, atol=1e-12)
    np.testing.assert_allclose(allocation_pseudoinverse(BLUEROV2), np.linalg.pinv(HEAVY_TCM), atol=1e-12)


def test_within_limits_allocation_keeps_every_thruster_in_range(tmp_path):
    text = VEHICLE_FILE.read_text().replace("allocation: minimum_norm", "allocation: within_limits")
    path = tmp_path / "within.yaml"
    path.write_text(text)
    within = load_vehicle(path)
    # 170 N of heave: minimum norm asks 42.5 N of reverse from thrusters 5 and 8 (beyond 39.9 N);
    # every vertical thruster pushing 2.6 N more forward gives the same wrench within the limits.
    wrench = np.array([0, 0, 170.0, 0, 0, 0])
    plain = wrench_to_thrusts(BLUEROV2, wrench)
    assert plain.min() == pytest.approx(-42.5)
    thrusts = wrench_to_thrusts(within, wrench)
    np.testing.assert_allclose(thrusts @ HEAVY_TCM.T, wrench, atol=1e-9)
    assert thrusts.max() <= 51.43 + 1e-9 and thrusts.min() >= -39.9 - 1e-9
    # The least-norm such thrusts: the reverse ones just at their limit.
    np.testing.assert_allclose(thrusts[4:], [-39.9, 45.1, 45.1, -39.9], atol=1e-7)
    np.testing.assert_allclose(wrench_to_thrusts(within, wrench / 10), wrench_to_thrusts(BLUEROV2, wrench / 10))


# ------------------------------------------------------------------ solving
@pytest.fixture(scope="module")
def pure_surge_report(tmp_path_factory):
    out = tmp_path_factory.mktemp("bluerov2") / "pure"
    assert main(["solve", str(PROBLEMS / "bluerov2_surge_pure_4m.yaml"), "--out", str(out), "--no-figures"]) == 0
    return out


def test_pure_surge_schedule_is_the_closed_form_optimum(pure_surge_report):
    report = json.loads((pure_surge_report / "report.json").read_text())
    assert report["status"] == "solved" and report["vehicle"] == "BlueROV2 Heavy"
    total, switch = bang_bang_optimum(13.5 + 6.36, 13.7, 141.0, 40.0, 4.0)
    schedule = load_problem(PROBLEMS / "bluerov2_surge_pure_4m.yaml")   # the problem reads
    assert schedule.vehicle.name == "BlueROV2 Heavy"
    assert abs(report["schedule"]["final_time"] - total) / total < 1e-6
    from odin_ocp.model.schedule import load_schedule

    arcs = load_schedule(pure_surge_report / "schedule.yaml")
    assert len(arcs.arcs) == 2 and abs(arcs.durations[0] - switch) / switch < 1e-6
    assert [a.wrench[0] for a in arcs.arcs] == [40, -40]


def test_six_dof_surge_solves_resimulates_within_a_centimetre_and_exports(tmp_path):
    out = tmp_path / "six"
    assert main(["solve", str(PROBLEMS / "bluerov2_surge_6dof.yaml"), "--out", str(out), "--no-figures"]) == 0
    report = json.loads((out / "report.json").read_text())
    assert report["status"] == "solved"
    assert report["schedule"]["resim_final_error"]["position"] < 0.01
    assert report["schedule"]["max_bound_violation"]["attitude_deg"] <= 0.5
    # Pure surge on the four horizontal thrusters at their limits (4 * 0.707 * 51.43 N pushing,
    # 4 * 0.707 * 39.9 N braking) is one admissible motion: the 6-DOF optimum is at least as fast.
    surge_only = bang_bang_optimum(19.86, 13.7, 141.0, 4 * 0.707 * 51.43, 4.0, 4 * 0.707 * 39.9)[0]
    assert report["schedule"]["final_time"] <= surge_only
    # Every thruster within the T200's range at 16 V: the PWM export reads back to every thrust.
    from odin_ocp.design.export import export_schedule
    from odin_ocp.model.schedule import load_schedule
    from odin_ocp.model.thrusters import pwm_to_thrust

    schedule = load_schedule(out / "schedule.yaml")
    table = export_schedule(schedule, BLUEROV2, voltage=16)
    assert np.max(np.abs(pwm_to_thrust(BLUEROV2, table.pwm, 16) - table.thrusts)) < 0.05
    assert main(["export", str(out / "schedule.yaml"), "--vehicle", str(VEHICLE_FILE), "--voltage", "14",
                 "--out", str(tmp_path / "low")]) == 1


# ------------------------------------------------------------------ every command with the BlueROV2
def test_every_command_works_with_the_bluerov2(pure_surge_report, tmp_path, capsys):
    vehicle = str(VEHICLE_FILE)
    rectangle = str(PROBLEMS / "bluerov2_rectangle.yaml")
    # simulate: the pool rectangle; the vehicle file's name in the output
    assert main(["simulate", rectangle, "--vehicle", vehicle, "--out", str(tmp_path / "sim"), "--no-figures"]) == 0
    assert "vehicle BlueROV2 Heavy" in capsys.readouterr().out
    assert (tmp_path / "sim" / "trajectory.csv").exists()
    # export: the solved schedule as T200 PWM at a voltage between two tables
    schedule = str(pure_surge_report / "schedule.yaml")
    assert main(["export", schedule, "--vehicle", vehicle, "--voltage", "15.2", "--out", str(tmp_path / "e")]) == 0
    from odin_ocp.design.export import read_export

    back = read_export(tmp_path / "e" / "export.csv")
    assert back["pwm"].shape == (2, 8) and np.all(back["pwm"][0, :4] > 1500) and np.all(back["pwm"][1, :4] < 1500)
    # synth: a dive in a hidden current; compare sees its signature
    run = tmp_path / "pool" / "run.csv"
    assert main(["synth", str(PROBLEMS / "bluerov2_heave.yaml"), "--vehicle", vehicle,
                 "--effect", "current:cx=0.03,cy=-0.02", "--seed", "4", "--out", str(run.parent)]) == 0
    assert main(["compare", str(run), "--vehicle", vehicle, "--out", str(tmp_path / "cmp"), "--no-figures"]) == 0
    compare = json.loads((tmp_path / "cmp" / "compare.json").read_text())
    assert "current" in [s["effect"] for s in compare["signatures"]]
    # diagnose: the current, and only it, recovered within 0.5 cm/s
    capsys.readouterr()
    assert main(["diagnose", str(run), "--vehicle", vehicle, "--json", "--no-figures",
                 "--out", str(tmp_path / "diag")]) == 0
    report = json.loads(capsys.readouterr().out)
    assert [s["effect"] for s in report["selected"]] == ["current"]
    params = report["selected"][0]["params"]
    assert abs(params["cx"] - 0.03) <= 0.005 and abs(params["cy"] + 0.02) <= 0.005
    # fit: a vehicle file with the current, which the other commands take
    fitted = tmp_path / "fit" / "fitted_vehicle.yaml"
    assert main(["fit", str(run), "--vehicle", vehicle, "--effect", "current", "--out", str(fitted.parent)]) == 0
    refit = load_vehicle(fitted)
    assert refit.name == "BlueROV2 Heavy" and abs(refit.effects["current"]["cx"] - 0.03) <= 0.005
    assert refit.command_tables and np.array_equal(refit.configuration, HEAVY_TCM)
    # sensitivity: dT*/dp of the pure surge, against a finite difference of the closed form
    capsys.readouterr()
    assert main(["sensitivity", str(PROBLEMS / "bluerov2_surge_pure_4m.yaml"), "--local", "--json",
                 "--out", str(tmp_path / "sens")]) == 0
    sens = json.loads(capsys.readouterr().out)
    total = bang_bang_optimum(19.86, 13.7, 141.0, 40.0, 4.0)[0]
    assert sens["final_time"] == pytest.approx(total, rel=1e-3)               # the direct solution, N = 100
    for name, index, nominal in (("drag.quadratic.surge", 2, 141.0), ("drag.linear.surge", 1, 13.7)):
        step = 1e-4 * nominal
        low, high = [19.86, 13.7, 141.0], [19.86, 13.7, 141.0]
        low[index] -= step
        high[index] += step
        slope = (bang_bang_optimum(*high, 40.0, 4.0)[0] - bang_bang_optimum(*low, 40.0, 4.0)[0]) / (2 * step)
        assert sens["d_final_time"][name] == pytest.approx(slope, rel=2e-2), name   # N = 100


# ------------------------------------------------------------------ diagnosis of synthetic BlueROV2 runs
HEAVE = str(PROBLEMS / "bluerov2_heave.yaml")
RECTANGLE = str(PROBLEMS / "bluerov2_rectangle.yaml")


def _diagnosed(schedule, effects, seed):
    from odin_ocp.validation.diagnosis.diagnose import diagnose
    from odin_ocp.validation.runs.synthetic import synthesize

    run, truth = synthesize(schedule, BLUEROV2, effects=effects, seed=seed)
    return diagnose([run], BLUEROV2).report()


def _recovered(report, effects):
    """The selection is exactly the hidden effect, within issue 6's tolerances."""
    if [s["effect"] for s in report["selected"]] != list(effects):
        return False
    tolerance = {"current": 0.005, "buoyancy": 0.5, "thruster_lag": 0.1, "thruster_gain": 0.05}
    for selected in report["selected"]:
        # A weak thruster is one gain, not a pattern over several (no spurious +-1 % on others).
        if selected["effect"] == "thruster_gain" and set(selected["params"]) != set(effects["thruster_gain"]):
            return False
        for name, true in effects[selected["effect"]].items():
            fitted = selected["params"].get(name, float("nan"))
            allowed = tolerance.get(selected["effect"], 0.1 * abs(true))
            if not abs(fitted - true) <= allowed:
                return False
    return True


@pytest.mark.parametrize("effects, seed", [
    ({"buoyancy": {"delta": 2.5}}, 15), ({"buoyancy": {"delta": -1.5}}, 31), ({"buoyancy": {"delta": -1.5}}, 33),
    ({"current": {"cx": 0.02}}, 31), ({"current": {"cx": 0.02}}, 32), ({"current": {"cx": -0.015, "cy": 0.025}}, 33),
], ids=["buoyancy+2.5-s15", "buoyancy-1.5-s31", "buoyancy-1.5-s33", "current-s31", "current-s32", "current2-s33"])
def test_hidden_effect_of_a_bluerov2_dive_is_diagnosed(effects, seed):
    report = _diagnosed(HEAVE, effects, seed)
    assert _recovered(report, effects), report["selected"]
    assert report["explained"] is True


def test_hidden_drag_of_a_bluerov2_rectangle_is_diagnosed():
    effects = {"drag": {"surge": 1.4, "sway": 1.4}}
    report = _diagnosed(RECTANGLE, effects, 11)
    assert _recovered(report, effects) and report["explained"] is True, report["selected"]


# The rectangle spins the vehicle slowly in yaw, and its roll has no linear damping (K_p = 0) but a
# Munk moment: a start attitude taken from the first noisy samples (0.04 deg off) rings on to ~0.8 deg
# of model roll error, so the initial roll and pitch are fitted with the run. A weak thruster turns
# the vehicle round (the nominal heading is 119 deg out): the thrust gains are then chosen again near
# the answer, not on the linearisation at the nominal model (that one picks g1, g2, g4 = 1.17).
@pytest.mark.parametrize("effects, seed", [
    ({}, 31), ({}, 5), ({"current": {"cx": -0.015, "cy": 0.025}}, 31), ({"thruster_lag": {"tau": 0.4}}, 31),
    ({"yaw_moment": {"n": 0.05}}, 31), ({"yaw_moment": {"n": -0.04}}, 6), ({"thruster_gain": {"g3": 0.82}}, 13),
    ({"thruster_gain": {"g3": 0.82}}, 21), ({"thruster_gain": {"g2": 1.12}}, 7),
    ({"drag": {"surge": 1.3, "sway": 1.3}}, 4), ({"buoyancy": {"delta": 1.5}}, 3),
], ids=["nominal-s31", "nominal-s5", "current-s31", "thruster_lag-s31", "yaw_moment-s31", "yaw_moment-s6",
        "gain-g3-s13", "gain-g3-s21", "gain-g2-s7", "drag-s4", "buoyancy-s3"])
def test_hidden_effect_of_a_bluerov2_rectangle_is_diagnosed(effects, seed):
    report = _diagnosed(RECTANGLE, effects, seed)
    assert _recovered(report, effects) and report["explained"] is True, report["selected"]
