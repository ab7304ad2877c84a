"""The 2016 BlueROV bags of the other days (../shared/data/bluerov-2016-days, its README gives each
day's layout) import with the maps in problems/, and a run imported with --vehicle goes through
compare, diagnose and fit with and without --vehicle (issue 25 item 7)."""

from __future__ import annotations

import numpy as np
import pytest

from odin_ocp.cli import main
from odin_ocp.validation.runs.logs import import_log
from odin_ocp.validation.runs.run_file import read_run

from .conftest import PROBLEMS

pytest.importorskip("rosbags")

VEHICLE = PROBLEMS / "bluerov_2016.yaml"
MAPS = {"03-21": "bluerov_2016_map_0321.yaml", "04-04": "bluerov_2016_map_0404.yaml",
        "05-25": "bluerov_2016_map.yaml"}
# bag, the thrusters whose command varies (README: "thrusters commanded"; the May controller
# keeps thruster 6 still), command messages a second.
DAYS = [
    ("act_3_4_test_2_2016-03-21-15-06-06", [3, 4], 2.3),
    ("act_1_2_5_6_test_1_2016-03-21-15-23-37", [1, 2, 5, 6], 2.3),
    ("test1_t3_t4_2016-04-04-14-57-52", [3, 4], 4.9),
    ("test1_roll_pitch_2016-04-04-15-11-53", [1, 2, 5, 6], 4.9),
    ("test1_all_2016-04-04-15-23-32", [1, 2, 3, 4, 5, 6], 4.9),
    ("sinPA1F05_2016-05-25-08-24-36", [1, 2, 3, 4, 5], 95),
    ("sinQA1F05_2016-05-25-08-26-38", [1, 2, 3, 4, 5], 95),
    ("sinRA1F05_2016-05-25-08-30-43", [1, 2, 3, 4, 5], 95),
    ("stepAllAttitude_2016-05-25-09-15-24", [1, 2, 3, 4, 5], 95),
    ("sinDepthA05F01_2016-05-25-09-37-41", [1, 2, 3, 4, 5, 6], 95),
]


def day_map(stem: str):
    return PROBLEMS / next(m for day, m in MAPS.items() if f"2016-{day}" in stem)


def measured(run, column):
    values = run.columns[column]
    return values[~np.isnan(values)]


@pytest.mark.parametrize("stem, commanded, rate", DAYS, ids=[d[0].split("_2016")[0] for d in DAYS])
def test_every_day_imports_with_its_map(stem, commanded, rate, shared_data, tmp_path):
    bag = shared_data / "bluerov-2016-days" / f"{stem}.bag"
    out = tmp_path / stem
    assert main(["import", str(bag), "--map", str(day_map(stem)), "--vehicle", str(VEHICLE), "--out", str(out)]) == 0
    run = import_log([bag], day_map(stem))
    pwm = np.column_stack([run.columns[f"pwm_{i}"] for i in range(1, 7)])
    assert [i + 1 for i in range(6) if np.ptp(pwm[:, i]) > 20] == commanded
    assert np.all((pwm >= 1100) & (pwm <= 1900))
    rates = {c.column: c.rate for c in run.channels}
    assert abs(rates["pwm_1"] / rate - 1) < 0.05 if rate < 10 else 90 < rates["pwm_1"] < 100
    assert 160 < rates["phi"] < 230 and rates["phi"] == rates["r"] == rates["z"]
    # Angles in degrees whatever the day's unit (03-21 logs degrees, the others radians): a map
    # with the wrong unit would give angles beyond +-180 deg or a heading that hardly moves.
    for angle in ("phi", "theta", "psi"):
        assert np.all(np.abs(measured(run, angle)) <= 180.0)
    assert np.ptp(measured(run, "psi")) > 20
    # A yaw run turns mostly about z, a roll-pitch run about x and y (the 03-21 order: yaw first).
    peak = {c: np.max(np.abs(measured(run, c))) for c in ("p", "q", "r")}
    if commanded == [3, 4]:
        assert peak["r"] > 1.4 * max(peak["p"], peak["q"]), peak
    if commanded == [1, 2, 5, 6]:
        assert max(peak["p"], peak["q"]) > 2 * peak["r"], peak
    assert 0.1 < np.median(measured(run, "z")) < 4.0  # m below the surface, in the pool
    assert "implausible" not in run.metadata
    text = (out / "run.csv").read_text()
    assert "\n# vehicle: BlueROV 2016\n" in text and "\n# vehicle_sha256: " in text


def test_the_may_logs_topics_without_the_slash_are_the_maps_topics(shared_data):
    run = import_log([shared_data / "bluerov-2016-days" / "sinRA1F05_2016-05-25-08-30-43.bag"],
                     PROBLEMS / "bluerov_2016_map.yaml")
    # The map's /rovio/thrusters is the log's rovio/thrusters: 2,237 commands at about 97 a second.
    assert len(run.time) == 7408 and np.count_nonzero(np.diff(run.columns["pwm_1"])) > 1000
    # The pressure sensor's depth and the fused one agree within a decimetre, as on 04-18.
    assert abs(np.median(measured(run, "z")) - np.median(measured(run, "depth_pressure"))) < 0.10


def test_import_with_vehicle_then_compare_diagnose_and_fit(shared_data, tmp_path, capsys):
    bag = shared_data / "bluerov-2016-days" / "test1_t3_t4_2016-04-04-14-57-52.bag"
    out = tmp_path / "t3_t4"
    assert main(["import", str(bag), "--map", str(day_map(bag.stem)), "--vehicle", str(VEHICLE),
                 "--out", str(out)]) == 0
    run = out / "run.csv"
    assert read_run(run).metadata["vehicle"] == "BlueROV 2016"
    capsys.readouterr()
    for given in ([], ["--vehicle", str(VEHICLE)]):
        assert main(["compare", str(run), *given, "--out", str(tmp_path / f"c{len(given)}")]) == 0, \
            capsys.readouterr().err
    assert main(["diagnose", str(run), "--no-figures", "--out", str(tmp_path / "d")]) == 0, capsys.readouterr().err
    assert main(["fit", str(run), "--effect", "buoyancy", "--out", str(tmp_path / "f")]) == 0
    fitted = capsys.readouterr().out
    # With no vertical thrust the run sinks at a steady 0.14 m/s (2.0 to 2.9 m in 6.5 s) until it
    # rests on the bottom, which is left out: its net weight is the heave drag at that speed,
    # (20.52 + 118.16 * 0.14) * 0.14 = 5.2 N with the vehicle file's drag. (With its last 3 s on
    # the bottom kept in the fit, the buoyancy came out at -2.2 N.)
    delta = float(fitted.split("buoyancy: delta = ")[1].split()[0])
    assert -6.0 < delta < -4.4, fitted
    assert main(["fit", str(run), "--effect", "buoyancy", "--vehicle", str(VEHICLE), "--out",
                 str(tmp_path / "g")]) == 0


# bag, the stretches find_stretches leaves out: (kind, from, to) with None for the run's end. The
# May controller logs 2-3 s of commands before the thrusters act (the logged block of near-constant
# commands ends at 1.6 s in stepAllAttitude, 2.2 s in sinQA1F05 and 2.5 s in sinDepthA05F01), and
# two runs end floating at the surface (their depth stops at 0.24 and 0.27 m, the shallowest of the
# day's runs, and stays). sinQA1F05 and sinDepthA05F01 rock back on their righting moment through
# their lead-ins: the vehicle's own motion, which is no response to the commands. test1_t3_t4 of
# 04-04 commands only the horizontal thrusters 3 and 4: it sinks at a steady 0.14 m/s from 2.0 m
# and stops at 2.90 m, its deepest, at 6.8 s (the depth 3 cm short of it from about 6.5 s), then
# stays within 0.12 m of it: nothing but a floor or a wall stops a sinking vehicle at once.
DAY_STRETCHES = [
    ("stepAllAttitude_2016-05-25-09-15-24", [("lead-in", 0.0, (1.5, 2.5)), ("surface", (13.0, 14.0), None)]),
    ("sinPA1F05_2016-05-25-08-24-36", [("surface", (11.5, 12.5), None)]),
    # Held at 0.57-0.61 m: not the surface. From 24 s thrusters 3 and 4 push a positive yaw ever
    # harder (1694 and 1281 us at 25.6 s) while r falls to -53 deg/s: turned against its commands.
    ("sinQA1F05_2016-05-25-08-26-38", [("lead-in", 0.0, (2.0, 3.0)), ("contact", (23.0, 24.0), None)]),
    # It touches the surface at 14.6-16.4 s and dives again: no end at the surface. At 0.3 m, from
    # 17 s, thrusters 3 and 4 push a positive yaw while r falls to -14 deg/s, and from 18.5 s the
    # thrusters never again act as commanded.
    ("sinDepthA05F01_2016-05-25-09-37-41", [("lead-in", 0.0, (2.0, 3.0)), ("contact", (18.0, 19.0), None)]),
    ("test1_t3_t4_2016-04-04-14-57-52", [("contact", (6.0, 6.8), None)]),
]


@pytest.mark.parametrize("stem, expected", DAY_STRETCHES, ids=[s[0].split("_2016")[0] for s in DAY_STRETCHES])
def test_the_lead_ins_the_surface_and_the_bottom_are_left_out(stem, expected, shared_data, tmp_path):
    from odin_ocp.model.vehicle import load_vehicle
    from odin_ocp.validation.fitting.stretches import find_stretches

    out = tmp_path / stem
    assert main(["import", str(shared_data / "bluerov-2016-days" / f"{stem}.bag"), "--map", str(day_map(stem)),
                 "--vehicle", str(VEHICLE), "--out", str(out)]) == 0
    run = read_run(out / "run.csv")
    found = [s for s in find_stretches(run, load_vehicle(VEHICLE)).left_out if s.kind != "channel"]
    assert [s.kind for s in found] == [kind for kind, _, _ in expected], found
    for stretch, (_, start, end) in zip(found, expected):
        low, high = start if isinstance(start, tuple) else (start, start)
        assert low - 1e-6 <= stretch.start <= high + 1e-6, stretch
        if end is None:
            assert stretch.end == pytest.approx(float(run.time[-1]))
        else:
            assert end[0] <= stretch.end <= end[1], stretch


def test_diagnose_names_the_may_runs_lead_in_and_surface_and_fits_between_them(shared_data, tmp_path, capsys):
    import json

    stem = "stepAllAttitude_2016-05-25-09-15-24"
    out = tmp_path / "run"
    assert main(["import", str(shared_data / "bluerov-2016-days" / f"{stem}.bag"), "--map", str(day_map(stem)),
                 "--vehicle", str(VEHICLE), "--out", str(out)]) == 0
    assert main(["diagnose", str(out / "run.csv"), "--no-figures", "--out", str(tmp_path / "d")]) == 0
    capsys.readouterr()
    report = json.loads((tmp_path / "d" / "diagnosis.json").read_text())
    entry, = report["estimation"]
    lead_in, surface = entry["left_out"]
    assert lead_in["from"] == 0.0 and 1.5 < lead_in["to"] < 2.5 and "did not act" in lead_in["why"]
    assert 13.0 < surface["from"] < 14.0 and "at the surface" in surface["why"]
    assert entry["window"] == pytest.approx([lead_in["to"], surface["from"]], abs=1e-3)
    left = next(line for line in report["headline"] if line.startswith("Left out:"))
    assert "(lead-in)" in left and "(surface)" in left, left
