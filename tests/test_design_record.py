"""Schedules record what they were designed for (issue 22 items 4 and 21).

``solve`` writes ``designed_for`` (vehicle file and sha256, effect files, thruster lag and
delay, supply voltage) into the schedule; ``export`` and ``simulate`` use that vehicle and
voltage by default; a designed-at voltage sets the thrust limits from the command tables.
"""

import csv
import re
import json

import numpy as np
import pytest

from odin_ocp.cli import main
from odin_ocp.common.errors import ProblemFileError, ScheduleError
from odin_ocp.design.problem import load_problem
from odin_ocp.model.schedule import designed_vehicle, load_schedule
from odin_ocp.model.vehicle import default_vehicle_path, load_vehicle

from .conftest import PROBLEMS

HEAVY = PROBLEMS / "bluerov2_heavy.yaml"
T200 = default_vehicle_path().parent / "t200"
KGF = 9.80665


@pytest.fixture(scope="module")
def heavy_plan(tmp_path_factory):
    """A BlueROV2 Heavy pure-surge schedule (wrench box |F1| <= 40 N), solved once."""
    out = tmp_path_factory.mktemp("heavy") / "solve"
    assert main(["solve", str(PROBLEMS / "bluerov2_surge_pure_4m.yaml"), "--out", str(out), "--no-figures",
                 "--serial"]) == 0
    return out / "schedule.yaml"


def test_schedule_records_the_vehicle_file_and_its_hash(heavy_plan):
    import hashlib

    record = load_schedule(heavy_plan).design
    assert record["vehicle"] == "BlueROV2 Heavy"
    assert record["vehicle_file"] == str(HEAVY.resolve())
    assert record["vehicle_sha256"] == hashlib.sha256(HEAVY.read_bytes()).hexdigest()
    assert record["thruster_lag"] == 0.0 and record["thruster_delay"] == 0.0 and record["voltage"] is None


def test_export_without_vehicle_writes_the_bluerov2_upload(heavy_plan, tmp_path, capsys):
    """It wrote ODIN's upload (ODIN's voltage columns, 8 thrusts of ODIN's allocation) before."""
    out = tmp_path / "exp"
    assert main(["export", str(heavy_plan), "--out", str(out)]) == 0
    captured = capsys.readouterr()
    assert captured.err == ""
    text = (out / "export.csv").read_text()
    assert "# vehicle: BlueROV2 Heavy\n" in text
    assert "volt_1" not in text                     # ODIN's voltage tables are not the BlueROV2's
    assert "vehicle BlueROV2 Heavy" in captured.out


def test_simulate_without_vehicle_flies_the_bluerov2(heavy_plan, tmp_path):
    out = tmp_path / "sim"
    assert main(["simulate", str(heavy_plan), "--out", str(out), "--no-figures"]) == 0
    final = np.loadtxt(out / "trajectory.csv", delimiter=",", skiprows=1)[-1]
    # The problem's target, 4 m at rest (as ODIN, 126.55 kg, the plan goes well short of it).
    assert final[1] == pytest.approx(4.0, abs=0.01) and final[7] == pytest.approx(0.0, abs=0.01)


def test_another_vehicle_on_purpose_gets_a_one_line_warning(heavy_plan, tmp_path, capsys):
    other = PROBLEMS / "bluerov_2016.yaml"      # its six thrusters can give the plan's wrench arcs
    assert main(["export", str(heavy_plan), "--vehicle", str(other), "--out", str(tmp_path / "e")]) == 0
    err = capsys.readouterr().err
    assert err.count("\n") == 1
    assert err.startswith("odin-ocp export: warning: schedule 'bluerov2_surge_pure_4m_schedule' was designed for "
                          "vehicle BlueROV2 Heavy (")
    assert err.rstrip().endswith("(BlueROV 2016) as asked")


def test_the_recorded_vehicle_itself_gets_no_warning(heavy_plan):
    vehicle, warnings = designed_vehicle(load_schedule(heavy_plan), HEAVY)
    assert vehicle.name == "BlueROV2 Heavy" and warnings == []


def _moved_plan(heavy_plan, tmp_path, vehicle_text):
    """The plan pointed at a copy of its vehicle file (``vehicle_text``; None: missing)."""
    copy = tmp_path / "heavy.yaml"
    if vehicle_text is not None:
        copy.write_text(vehicle_text)
    text = heavy_plan.read_text().replace(str(HEAVY.resolve()), str(copy))
    moved = tmp_path / "plan.yaml"
    moved.write_text(text)
    return moved


def test_a_changed_vehicle_file_is_used_with_a_warning(heavy_plan, tmp_path, capsys):
    moved = _moved_plan(heavy_plan, tmp_path, HEAVY.read_text() + "\n# edited since\n")
    assert main(["export", str(moved), "--out", str(tmp_path / "e")]) == 0
    err = capsys.readouterr().err
    assert err.count("\n") == 1
    assert "changed since schedule 'bluerov2_surge_pure_4m_schedule' was designed for it (sha256 differs); " \
           "using it as it is now" in err


def test_a_missing_vehicle_file_is_an_error(heavy_plan, tmp_path, capsys):
    moved = _moved_plan(heavy_plan, tmp_path, None)
    with pytest.raises(ScheduleError, match=r"was designed for vehicle file .*heavy.yaml, which no longer exists; "
                                            r"pass the vehicle with --vehicle FILE"):
        designed_vehicle(load_schedule(moved))
    assert main(["simulate", str(moved), "--out", str(tmp_path / "s")]) == 1
    assert "which no longer exists" in capsys.readouterr().err
    assert not (tmp_path / "s").exists()


def test_a_recorded_lag_that_the_vehicle_lacks_is_a_warning(heavy_plan, tmp_path):
    moved = tmp_path / "lagged.yaml"
    moved.write_text(heavy_plan.read_text().replace("thruster_lag: 0.0", "thruster_lag: 0.2"))
    _, warnings = designed_vehicle(load_schedule(moved))
    assert warnings == ["schedule 'bluerov2_surge_pure_4m_schedule' was designed for a thruster lag of 0.2 s, "
                        "vehicle BlueROV2 Heavy has 0 s (thruster_lag.tau)"]


@pytest.mark.parametrize("record, message", [
    ("designed_for: 3\n", r"field 'designed_for' must map vehicle"),
    ("designed_for: {voltage: -1}\n", r"field 'designed_for.voltage' must be a positive voltage or null"),
    ("designed_for: {colour: red}\n", r"designed_for.colour"),
], ids=["not_a_mapping", "negative_voltage", "unknown_field"])
def test_bad_design_record_is_refused(tmp_path, record, message):
    path = tmp_path / "s.yaml"
    path.write_text(record + "arcs:\n  - {duration: 1, wrench: {F1: 1}}\n")
    with pytest.raises(ScheduleError, match=message):
        load_schedule(path)


# ------------------------------------------------------------------ designing at a voltage
def _t200_range(volts: float) -> tuple[float, float]:
    """Largest reverse (negative) and forward thrust of the shipped T200 tables at ``volts``,
    linear in the voltage between the two nearest tables (docs/spec.md section 12)."""
    tables = {}
    for v in (14, 16):
        with open(T200 / f"T200_{v}V.csv", encoding="utf-8") as handle:
            rows = list(csv.reader(handle))
        header = [h.strip() for h in rows[0]]
        pwm_col, force_col = header.index("PWM (µs)"), header.index("Force (Kg f)")
        tables[v] = (np.array([float(r[pwm_col]) for r in rows[1:]]), np.array([float(r[force_col]) for r in rows[1:]]))
    grid = np.union1d(tables[14][0], tables[16][0])
    share = (volts - 14) / 2
    curve = KGF * ((1 - share) * np.interp(grid, *tables[14]) + share * np.interp(grid, *tables[16]))
    return curve.min(), curve.max()


def test_limits_at_a_voltage_come_from_the_command_tables():
    low, high = _t200_range(14.8)
    vehicle = load_vehicle(HEAVY).at_voltage(14.8)
    np.testing.assert_allclose(vehicle.thrust_forward, min(51.43, high), rtol=1e-12)
    np.testing.assert_allclose(vehicle.thrust_reverse, min(39.9, -low), rtol=1e-12)
    assert high < 51.43 and -low < 39.9             # a 14.8 V pack gives less than the 16 V limits
    assert vehicle.design_voltage == 14.8


def _pure_surge_thrusters(tmp_path, voltage_line=""):
    path = tmp_path / "surge.yaml"
    path.write_text(f"kind: problem\nname: heavy_pure_surge_thrusters\nvehicle: {HEAVY}\n{voltage_line}"
                    "final: {x: 4}\npure: surge\ncontrols: {type: thrusters}\n"
                    "transcription: {intervals: 60, substeps: 1}\nschedule: {min_dwell: 0.05}\n")
    return path


@pytest.fixture(scope="module")
def surge_at_voltages(tmp_path_factory):
    """The pure surge with the eight thrusters, solved at 14.8 V (problem field) and 16 V (--voltage)."""
    low = _pure_surge_thrusters(tmp_path_factory.mktemp("low"), "voltage: 14.8\n")
    high = _pure_surge_thrusters(tmp_path_factory.mktemp("high"))
    for problem, extra in ((low, []), (high, ["--voltage", "16"])):
        assert main(["solve", str(problem), "--out", str(problem.parent / "out"), "--no-figures", "--serial",
                     *extra]) == 0
    return low.parent / "out", high.parent / "out"


def test_solve_at_14_8_volts_then_export_without_vehicle_or_voltage(surge_at_voltages, tmp_path):
    low, high = surge_at_voltages
    times = [json.loads((d / "report.json").read_text())["schedule"]["final_time"] for d in (low, high)]
    assert times[0] > times[1] + 0.1                # less thrust at 14.8 V: a longer motion
    assert load_schedule(low / "schedule.yaml").design_voltage == 14.8
    out = tmp_path / "exp"
    assert main(["export", str(low / "schedule.yaml"), "--out", str(out)]) == 0
    text = (out / "export.csv").read_text()
    assert "# supply_voltage: 14.8 V\n" in text and "# vehicle: BlueROV2 Heavy\n" in text
    # The push arc: the four horizontal thrusters at the most the tables give at 14.8 V.
    header = next(line for line in text.splitlines() if line.startswith("arc,")).split(",")
    first = dict(zip(header, next(line for line in text.splitlines() if line.startswith("1,")).split(",")))
    assert float(first["thrust_1"]) == pytest.approx(_t200_range(14.8)[1], abs=1e-5)
    assert 1890 <= float(first["pwm_1"]) <= 1900


def test_the_16_volt_schedule_exported_at_14_8_volts_is_refused(surge_at_voltages, tmp_path, capsys):
    """What a user met before: a plan made for the 16 V limits cannot be flown on 14.8 V."""
    _, high = surge_at_voltages
    assert main(["export", str(high / "schedule.yaml"), "--voltage", "14.8", "--out", str(tmp_path / "e")]) == 1
    assert "beyond what the command table gives at 14.8 V" in capsys.readouterr().err


@pytest.mark.parametrize("vehicle_line, voltage, message", [
    ("", "14.8", r"--voltage 14.8: vehicle ODIN has no PWM command tables"),
    (f"vehicle: {HEAVY}\n", "25", r"--voltage 25: vehicle BlueROV2 Heavy: thruster 1: 25 V is outside the command "
                                  r"tables \(10 V .. 20 V\)"),
    (f"vehicle: {PROBLEMS / 'bluerov_2016.yaml'}\n", "12", r"--voltage 12: vehicle BlueROV 2016: thruster 1: 12 V: "
                                                           r"the command table is a single curve"),
], ids=["no_tables", "outside_tables", "single_curve"])
def test_a_voltage_the_tables_cannot_give_is_refused(tmp_path, vehicle_line, voltage, message):
    path = tmp_path / "p.yaml"
    path.write_text(f"kind: problem\n{vehicle_line}final: {{x: 1}}\npure: surge\ncontrols: {{type: thrusters}}\n")
    with pytest.raises(ProblemFileError, match=message):
        load_problem(path, voltage=float(voltage))


def test_problem_voltage_field_is_checked(tmp_path):
    path = tmp_path / "p.yaml"
    path.write_text(f"kind: problem\nvehicle: {HEAVY}\nvoltage: high\nfinal: {{x: 1}}\npure: surge\n"
                    "controls: {type: thrusters}\n")
    with pytest.raises(ProblemFileError, match=r"field 'voltage' must be a (positive|finite) number"):
        load_problem(path)


@pytest.mark.slow
def test_6dof_surge_at_14_8_volts_is_longer_and_exports_without_vehicle(tmp_path):
    """Issue 22's done-criterion on the full 6-DOF BlueROV2 surge (about a minute a solve)."""
    problem = PROBLEMS / "bluerov2_surge_6dof.yaml"
    times = {}
    for volts in ("14.8", "16"):
        out = tmp_path / volts
        assert main(["solve", str(problem), "--voltage", volts, "--out", str(out), "--no-figures"]) == 0
        times[volts] = json.loads((out / "report.json").read_text())["schedule"]["final_time"]
    assert times["14.8"] > times["16"]
    assert main(["export", str(tmp_path / "14.8" / "schedule.yaml"), "--out", str(tmp_path / "exp")]) == 0
    assert "# supply_voltage: 14.8 V\n" in (tmp_path / "exp" / "export.csv").read_text()


def test_a_schedule_records_its_initial_state_and_simulate_starts_there(tmp_path, capsys):
    """Issue 27 item 15: simulate started every schedule at rest at the origin, whatever state it
    was designed from (here a dive from 1.5 m deep ends 1.5 m short of 3.8 m)."""
    problem = tmp_path / "dive.yaml"
    problem.write_text("kind: problem\nname: dive\ninitial: {z: 1.5}\nfinal: {z: 3.8}\npure: heave\n"
                       "controls: {type: wrench, box: {F3: [-30, 30]}}\ntranscription: {intervals: 40}\n")
    assert main(["solve", str(problem), "--out", str(tmp_path / "solve"), "--no-figures", "--serial"]) == 0
    schedule = load_schedule(tmp_path / "solve" / "schedule.yaml")
    assert schedule.design["initial"] == {**{n: 0.0 for n in "x y z phi theta psi u v w p q r".split()}, "z": 1.5}
    np.testing.assert_allclose(schedule.initial_state, [0, 0, 1.5] + [0] * 9)
    capsys.readouterr()
    assert main(["simulate", str(tmp_path / "solve" / "schedule.yaml"), "--no-figures",
                 "--out", str(tmp_path / "sim")]) == 0
    final_z = float(re.search(r"z = ([-\d.]+) m", capsys.readouterr().out).group(1))
    assert final_z == pytest.approx(3.8, abs=0.001)


@pytest.mark.parametrize("record, message", [
    ("{initial: 3}", r"field 'designed_for.initial' must map x, y, z"),
    ("{initial: {depth: 1}}", r"designed_for.initial.depth"),
    ("{initial: {z: deep}}", r"designed_for.initial.z"),
])
def test_a_bad_initial_state_record_is_refused(tmp_path, record, message):
    path = tmp_path / "s.yaml"
    path.write_text(f"designed_for: {record}\narcs:\n  - {{duration: 1, wrench: {{F1: 1}}}}\n")
    with pytest.raises(ScheduleError, match=message):
        load_schedule(path)
