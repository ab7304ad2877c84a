"""The TAUV 2022 pool runs (issue 26; ``shared/data/tauv-2022/``): the tutorial's chapter 5 as written.

The runs are imported with ``problems/tauv_2022_map.yaml`` onto ``problems/tauv_2022.yaml`` (the team's
test-day parameters); compare drives the translation with the measured attitude by itself, the
grey-box fit of the translation predicts the left-out runs where the file's parameters predict
nothing, and the 4 m surge at 30 N takes over twice as long on the fitted vehicle. Every
number the tutorial quotes is compared with the program's at the digits it prints.
"""

from __future__ import annotations

import json
import re

import pytest
import yaml

from odin_ocp.cli import main

from .test_docs import ROOT, _quoted, _same

MAP, VEHICLE = ROOT / "problems" / "tauv_2022_map.yaml", ROOT / "problems" / "tauv_2022.yaml"
SURGE = ROOT / "problems" / "tauv_2022_surge_4m.yaml"
FITTED, LEFT_OUT = (0, 2, 4, 6), (8, 10, 12, 14)
DOC = "docs/tutorial.md"


@pytest.fixture(scope="module")
def runs(shared_data, tmp_path_factory):
    """The eight runs, imported as the tutorial's step 1 does."""
    if not MAP.is_file() or not VEHICLE.is_file():
        pytest.skip(f"{MAP.name} and {VEHICLE.name} come with the TAUV importer (issue 26 items 1-2)")
    data = shared_data / "tauv-2022"
    out = tmp_path_factory.mktemp("tauv")
    paths = {}
    for n in FITTED + LEFT_OUT:
        assert main(["import", str(data / f"wrench_{n}.csv"), str(data / f"navigation_state_{n}.csv"), "--map",
                     str(MAP), "--vehicle", str(VEHICLE), "--out", str(out / f"tauv_{n}")]) == 0
        paths[n] = str(out / f"tauv_{n}" / "run.csv")
    return out, paths


def test_tutorial_chapter_5(runs, capsys):
    out, paths = runs
    # Step 2: compare with the test-day parameters, the attitude measured by the tool's own choice.
    assert main(["compare", paths[2], "--vehicle", str(VEHICLE), "--out", str(out / "compare"),
                 "--no-figures", "--no-signatures"]) == 0
    report = json.loads((out / "compare" / "compare.json").read_text())
    assert report["attitude"]["attitude"] == "measured" and report["attitude"]["chosen_by"] == "auto"
    assert "phi" not in report["post"]["fit_percent"]
    quoted = _quoted(DOC, r"predict the DVL's velocity at a fit % of u ([-\d.]+), v ([-\d.]+) and w ([-\d.]+):")
    for channel, value in zip("uvw", quoted):
        _same(DOC, value, report["post"]["fit_percent"][channel], f"compare fit % of {channel}")
    # Step 4: the grey-box fit of the translation, validated on the runs left out.
    capsys.readouterr()
    assert main(["fit", *(paths[n] for n in FITTED), "--vehicle", str(VEHICLE), "--grey-box", "--effect",
                 "thruster_delay,thrust_dead_zone,body_force,sensor_offset", "--validate", *(paths[n] for n in LEFT_OUT),
                 "--out", str(out / "fit")]) == 0
    printed = capsys.readouterr().out
    vehicle = yaml.safe_load((out / "fit" / "fitted_vehicle.yaml").read_text())
    for name, pattern in (("drag.linear.surge", r"`drag.linear.surge: value = ([\d.]+)`"),
                          ("drag.quadratic.surge", r"`drag.quadratic.surge: value = ([\d.]+)`")):
        quoted, = _quoted(DOC, pattern)
        kind, axis = name.split(".")[1:]
        _same(DOC, quoted, vehicle["drag"][kind][axis], name)
    quoted, = _quoted(DOC, r"a command delay of ([\d.]+) s")
    _same(DOC, quoted, vehicle["effects"]["thruster_delay"]["d"], "the delay")
    dvl_x, dvl_z = _quoted(DOC, r"the DVL at x ([-\d.]+) m, z \+([\d.]+) m from the centre of gravity")
    _same(DOC, dvl_x, vehicle["effects"]["sensor_offset"]["dvl.x"], "the DVL's x")
    _same(DOC, dvl_z, vehicle["effects"]["sensor_offset"]["dvl.z"], "the DVL's z")
    table = printed.split("validation runs left out of the fit")[1]
    for n in LEFT_OUT:
        row = re.search(rf"tauv_{n}\s+fit %(.*)", table).group(1)
        program = {c: (float(a), float(b)) for c, a, b in re.findall(r"(\w) ([-\d.]+) -> +([-\d.]+)", row)}
        quoted = _quoted(DOC, rf"\| tauv_{n} \| ([-\d.]+) \| ([-\d.]+) \| ([-\d.]+) \|")
        for channel, value in zip("uvw", quoted):
            _same(DOC, value, program[channel][1], f"tauv_{n} fit % of {channel}")
            assert program[channel][0] < -400.0  # the test-day parameters predict nothing
    # Step 5: the 4 m surge at 30 N with each model; the fitted model's re-simulation confirms its own.
    assert main(["solve", str(SURGE), "--out", str(out / "published"), "--no-figures"]) == 0
    assert main(["solve", str(SURGE), "--vehicle", str(out / "fit" / "fitted_vehicle.yaml"),
                 "--out", str(out / "surge_fitted"), "--no-figures"]) == 0
    published = json.loads((out / "published" / "report.json").read_text())["schedule"]
    surge = json.loads((out / "surge_fitted" / "report.json").read_text())["schedule"]
    quoted, = _quoted(DOC, r"With the test-day parameters the surge takes T = ([\d.]+) s")
    _same(DOC, quoted, published["final_time"], "T with the test-day parameters")
    quoted, = _quoted(DOC, r"With the fitted vehicle it takes T = ([\d.]+) s")
    _same(DOC, quoted, surge["final_time"], "T with the fitted vehicle")
    assert surge["resim_final_error"]["position"] < 1e-5
    # Over twice as long: the fitted drag is four to ten times the file's (issue 26: 12.4-14.9 s
    # against 4.75 s from an independent fit of all eight runs).
    assert 2.0 * published["final_time"] < surge["final_time"] < 4.0 * published["final_time"]


def test_diagnose_both_ways_round(runs):
    """Step 3: ``diagnose`` with no option, four runs fitted and four left out, both ways round, as the
    tutorial quotes it. The body force is refined with the translational parameters: fitted on runs 8-14
    without it, the sway drag and the surge and sway added mass ended at their ceilings, were held at the
    file's 10 N s/m and 10 kg, and runs 0-6 were predicted at a mean v fit % of -667."""
    out, paths = runs
    quoted = _quoted(DOC, r"the mean fit % is u ([-\d.]+), v ([-\d.]+) and w ([-\d.]+); fitted on runs 8-14 "
                          r"instead and judged on 0-6, u ([-\d.]+), v ([-\d.]+) and w ([-\d.]+)\.")
    for k, (fitted, left_out) in enumerate(((FITTED, LEFT_OUT), (LEFT_OUT, FITTED))):
        target = out / f"diagnose_{fitted[0]}"
        assert main(["diagnose", *(paths[n] for n in fitted), "--validate", *(paths[n] for n in left_out),
                     "--out", str(target), "--no-figures", "--json"]) == 0
        report = json.loads((target / "diagnosis.json").read_text())
        assert "body_force" in report["method"]["parameters"]
        if 8 in left_out:  # its DVL reads -0.0 on all three axes at 25.652 s, between 0.33 and 0.26 m/s of sway
            assert any("tauv_8 25.7-25.7 s (u, v, w)" in line for line in report["headline"])
        assert {"drag.linear.sway", "drag.linear.surge"} <= set(report["refined"])
        for j, channel in enumerate("uvw"):
            values = [entry["final"]["fit_percent"][channel] for entry in report["validation"]]
            _same(DOC, quoted[3 * k + j], sum(values) / len(values), f"left-out mean fit % of {channel}")
            assert sum(values) / len(values) > 20.0


@pytest.mark.slow  # 33 s of diagnosis on a cold machine; the default suite keeps under 10 min
def test_diagnose_all_eight_then_surge(runs):
    """Step 6: ``diagnose`` of all eight runs with no option keeps the supply's sag (run tauv_8 loads
    the thrusters as no other run does), names its trade-off with the buoyancy, and the 4 m surge on
    that vehicle is shorter than on the four-run fit: the surge's quadratic drag stays at 0."""
    out, paths = runs
    target = out / "diagnose_all"
    assert main(["diagnose", *(paths[n] for n in FITTED + LEFT_OUT), "--vehicle", str(VEHICLE),
                 "--out", str(target), "--no-figures", "--json"]) == 0
    report = json.loads((target / "diagnosis.json").read_text())
    assert "supply_sag" in report["method"]["translational"]["effects"]
    kept = [entry["effect"] for entry in report["selected"]]
    assert "supply_sag" in kept and "drag.quadratic.surge" not in kept
    assert any(set(pair["parameters"]) == {"buoyancy_force", "supply_sag.c"} and pair["correlation"] < -0.9
               for pair in report["trade_offs"])
    vehicle = yaml.safe_load((target / "fitted_vehicle.yaml").read_text())
    c = vehicle["effects"]["supply_sag"]["c"]
    assert 1.0 < c < 10.0  # a sag, within its bound of 10 per kN
    quoted, = _quoted(DOC, r"c = ([\d.]+) per kN\) and the heave's quadratic")
    _same(DOC, quoted, c, "the supply's sag on all eight runs")
    assert vehicle["drag"]["quadratic"]["surge"] == 0.0
    assert main(["solve", str(SURGE), "--vehicle", str(target / "fitted_vehicle.yaml"), "--uncertainty",
                 "--out", str(out / "surge_all"), "--no-figures"]) == 0
    solved = json.loads((out / "surge_all" / "report.json").read_text())
    surge = solved["schedule"]
    quoted, = _quoted(DOC, r"puts the error bar of T at \+-([\d.]+) s, from the fit's covariance")
    _same(DOC, quoted, solved["uncertainty"]["final_time"]["std"], "the covariance's error bar of T")
    # The covariance's bar is far narrower than the gap between the fits: it cannot see the held drag.
    assert solved["uncertainty"]["final_time"]["std"] < 0.1
    quoted, = _quoted(DOC, r"On this vehicle the surge takes T = ([\d.]+) s")
    _same(DOC, quoted, surge["final_time"], "T on the vehicle of all eight runs")
    assert surge["resim_final_error"]["position"] < 1e-5
    four_run = json.loads((out / "surge_fitted" / "report.json").read_text())["schedule"]["final_time"] \
        if (out / "surge_fitted" / "report.json").is_file() else None
    if four_run is not None:  # step 5 ran first in this module
        quoted, = _quoted(DOC, r"It is ([\d.]+) s faster")
        _same(DOC, quoted, four_run - surge["final_time"], "the four-run fit's surge against all eight's")
