"""PWM command tables (docs/spec.md section 12): the shipped T200 tables, their inverse, and the
PWM export read back through the manufacturer's table by an independent reader."""

import csv
from pathlib import Path

import numpy as np
import pytest

from odin_ocp.common.errors import ThrusterTableError, VehicleFileError
from odin_ocp.design.export import export_schedule, read_export
from odin_ocp.model.command_tables import shipped_dataset_dir
from odin_ocp.model.schedule import Schedule
from odin_ocp.model.thrusters import pwm_to_thrust, thrust_to_pwm
from odin_ocp.model.vehicle import load_vehicle

ROOT = Path(__file__).resolve().parents[1]
BLUEROV2 = load_vehicle(ROOT / "problems" / "bluerov2_heavy.yaml")
KGF = 9.80665
VOLTAGES = (10, 12, 14, 16, 18, 20)


def _manufacturer(volts: int) -> tuple[np.ndarray, np.ndarray]:
    """PWM (µs) and thrust (N) of the workbook's sheet at ``volts``, read with the csv module only."""
    path = shipped_dataset_dir("t200") / f"T200_{volts}V.csv"
    with path.open(encoding="utf-8") as handle:
        rows = list(csv.reader(handle))
    assert rows[0][0].strip() == "PWM (µs)" and rows[0][5].strip() == "Force (Kg f)"
    return (np.array([float(r[0]) for r in rows[1:]]), np.array([float(r[5]) * KGF for r in rows[1:]]))


TABLES = {v: _manufacturer(v) for v in VOLTAGES}


def manufacturer_thrust(voltage: float, pwm: np.ndarray) -> np.ndarray:
    """Thrust by the rule of SPEC 12: linear in w per table, linear in V between the two nearest."""
    below = max(v for v in VOLTAGES if v <= voltage)
    above = min(v for v in VOLTAGES if v >= voltage)
    low = np.interp(pwm, *TABLES[below])
    if above == below:
        return low
    share = (voltage - below) / (above - below)
    return (1 - share) * low + share * np.interp(pwm, *TABLES[above])


def test_the_workbook_ships_whole():
    directory = shipped_dataset_dir("t200")
    names = sorted(p.name for p in directory.iterdir())
    assert names == ["README.md"] + [f"T200_{v}V.csv" for v in VOLTAGES]
    assert "T200 Public Performance Data 10-20V September 2019" in (directory / "README.md").read_text()
    for v in VOLTAGES:
        pwm, thrust = TABLES[v]
        assert len(pwm) == 201 and pwm[0] == 1100 and pwm[-1] == 1900
    # The note's numbers for 16 V: +5.245 kgf forward, -4.069 kgf reverse.
    assert TABLES[16][1].max() / KGF == pytest.approx(5.245, abs=5e-4)
    assert TABLES[16][1].min() / KGF == pytest.approx(-4.069, abs=5e-4)


@pytest.mark.parametrize("voltage", [10, 11.0, 12.7, 14, 15.3, 16, 17.25, 19.9, 20],
                         ids=lambda v: f"{v}V")
def test_pwm_reproduces_every_thrust_through_the_manufacturer_table(voltage):
    table = BLUEROV2.command_tables[0]
    low, high = table.range_at(voltage)
    assert high == pytest.approx(manufacturer_thrust(voltage, np.arange(1100, 1901)).max(), abs=1e-9)
    rng = np.random.default_rng(int(voltage * 100))
    thrusts = np.concatenate([rng.uniform(low, high, 400), [low, high, 1e-3, -1e-3, 0.05, -0.05]])
    for thrust in thrusts:
        pwm = table.pwm_for(voltage, thrust)
        assert abs(manufacturer_thrust(voltage, pwm) - thrust) < 0.05
        assert (pwm > 1500) == (thrust > 0) and 1100 <= pwm <= 1900
        # The smallest command that gives the thrust: nothing nearer to 1500 µs reaches it.
        nearer = np.linspace(1500, pwm, 200)[:-1]
        assert np.all(np.abs(manufacturer_thrust(voltage, nearer)) < abs(thrust) + 1e-9)


def test_zero_thrust_is_1500_us_and_round_off_counts_as_zero():
    zero = thrust_to_pwm(BLUEROV2, np.array([0.0, 1e-12, -1e-12, 0, 0, 0, 0, 0]), 16)
    assert np.all(zero == 1500)
    assert np.all(pwm_to_thrust(BLUEROV2, zero, 16) == 0)
    # 1500 µs lies in the measured dead band at every voltage.
    for v in VOLTAGES:
        assert manufacturer_thrust(v, 1500.0) == 0


@pytest.mark.parametrize("voltage, thrust, match", [
    (16, 52.0, r"thruster 3: 52.000 N is beyond what the command table gives at 16 V \(forward at most 51.436 N\)"),
    (12, -30.0, r"thruster 3: -30.000 N is beyond what the command table gives at 12 V \(reverse at most -28.602 N\)"),
    (9.5, 1.0, r"thruster 3: 9.5 V is outside the command tables \(10 V .. 20 V\)"),
])
def test_a_thrust_the_table_cannot_give_is_refused(voltage, thrust, match):
    with pytest.raises(ThrusterTableError, match=match):
        thrust_to_pwm(BLUEROV2, np.array([0, 0, thrust, 0, 0, 0, 0, 0]), voltage)


SURGE = Schedule.from_wrenches([8.3199, 0.1854], [[40, 0, -0.981, 0, 0, 0], [-40, 0, -0.981, 0, 0, 0]],
                               name="bluerov2_surge")
HARD = Schedule.from_thrusts([1.0, 0.5, 2.0], [[51.43, 51.43, 51.43, 51.43, -0.2, 0.2, 0.2, -0.2],
                                              [-39.9, -39.9, -39.9, -39.9, 30.0, -20.0, 12.5, -0.1],
                                              [0.0, 1e-3, -1e-3, 5.0, -5.0, 0.0, 0.0, 0.0]], name="hard")


@pytest.mark.parametrize("schedule", [SURGE, HARD], ids=["surge-wrench", "thrusts-at-limits"])
@pytest.mark.parametrize("voltage", [16, 16.8, 19])
@pytest.mark.parametrize("fmt", ["csv", "json"])
def test_exported_pwm_read_back_gives_every_arcs_thrust(schedule, voltage, fmt, tmp_path):
    path = export_schedule(schedule, BLUEROV2, voltage=voltage).save(tmp_path / f"export.{fmt}")
    back = read_export(path)
    assert back["supply_voltage"] == voltage and back["volts"] is None
    thrusts = schedule.thrusts(BLUEROV2)
    assert back["thrusts"] == pytest.approx(thrusts, abs=1e-12)
    delivered = np.column_stack([manufacturer_thrust(voltage, back["pwm"][:, i]) for i in range(8)])
    assert np.max(np.abs(delivered - thrusts)) < 0.05
    assert np.all(back["pwm"][thrusts == 0] == 1500)


def test_export_at_a_low_voltage_names_the_arc_and_thruster(tmp_path, capsys):
    from odin_ocp.cli import main

    source = tmp_path / "hard.yaml"
    HARD.save(source)
    vehicle = str(ROOT / "problems" / "bluerov2_heavy.yaml")
    out = tmp_path / "e" / "export.csv"
    assert main(["export", str(source), "--vehicle", vehicle, "--voltage", "14", "--out", str(out.parent)]) == 1
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and "arc 1: thruster 1: 51.430 N is beyond" in err and "at 14 V" in err
    assert not out.exists()
    assert main(["export", str(source), "--voltage", "16", "--out", str(out.parent)]) == 1   # ODIN: no PWM tables
    assert "has no PWM command tables" in capsys.readouterr().err
    assert main(["export", str(source), "--vehicle", vehicle, "--voltage", "16", "--rate", "20",
                 "--out", str(out.parent)]) == 0
    back = read_export(out)
    assert back["pwm"].shape == (70, 8) and back["supply_voltage"] == 16


def test_limits_beyond_the_table_at_the_rated_voltage_are_refused(tmp_path):
    text = (ROOT / "problems" / "bluerov2_heavy.yaml").read_text().replace("voltage: 16 ", "voltage: 14 ")
    path = tmp_path / "low.yaml"
    path.write_text(text)
    with pytest.raises(VehicleFileError, match=r"thruster 1's limits \(-39.9 N .. 51.43 N\) exceed its "
                                               r"command table at 14 V"):
        load_vehicle(path)


def test_command_tables_from_the_users_own_csv_files(tmp_path):
    (tmp_path / "t.csv").write_text("PWM (µs),thrust\n1100,-10\n1480,0\n1520,0\n1900,12\n")
    (tmp_path / "t2.csv").write_text("PWM (µs),thrust\n1100,-20\n1480,0\n1520,0\n1900,24\n")
    text = (ROOT / "problems" / "bluerov2_heavy.yaml").read_text()
    text = text.replace("dataset: t200           # Blue Robotics' measured T200 tables, shipped with odin_ocp",
                        "files: {10: t.csv, 20: t2.csv}")
    text = text.replace("voltage: 16 ", "voltage: 20 ").replace("51.43, ", "24, ").replace("51.43]", "24]")
    text = text.replace("39.9, ", "20, ").replace("39.9]", "20]")
    path = tmp_path / "own.yaml"
    path.write_text(text)
    vehicle = load_vehicle(path)
    # At 15 V: half-way, 18 N at 1900 µs; 9 N lies half-way along 1520..1900.
    assert vehicle.command_tables[0].pwm_for(15, 9.0) == pytest.approx(1710)
    # Saved elsewhere (as fit does), the file still finds its tables.
    copy = vehicle.with_effects({"current": {"cx": 0.01}}).save(tmp_path / "fitted" / "v.yaml")
    assert load_vehicle(copy).command_tables[3].pwm_for(15, 9.0) == pytest.approx(1710)
    (tmp_path / "t2.csv").write_text("PWM (µs),thrust\n1100,-20\n1480,zero\n")
    with pytest.raises(VehicleFileError, match=r"t2.csv: line 3, column 'thrust': not a number \('zero'\)"):
        load_vehicle(path)
