"""Runs shaped like a real vehicle's log (docs/spec.md section 5): a gyro at its own rate, depth
and attitude, no x and y, pulse widths; pauses; and the sizes a fit takes."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from odin_ocp.cli import main
from odin_ocp.common.errors import OdinError
from odin_ocp.model.schedule import schedule_from_dict
from odin_ocp.model.vehicle import load_vehicle
from odin_ocp.validation.comparison.compare import compare_run
from odin_ocp.validation.diagnosis.diagnose import diagnose
from odin_ocp.validation.diagnosis.named_fits import fit_named_effects
from odin_ocp.validation.runs.checks import GAP_LIMIT, split_at_gaps
from odin_ocp.validation.runs.run_file import Run, read_run, write_run
from odin_ocp.validation.runs.synthetic import synthesize

REPO = Path(__file__).resolve().parents[1]
HEAVY = REPO / "problems" / "bluerov2_heavy.yaml"
#: The 2016 BlueROV's yaw runs: the yaw pair at +- full level, held a few seconds each.
YAW_TELEGRAPH = {"name": "yaw_telegraph", "arcs": [
    {"duration": 2, "wrench": {"tau3": 0}}, {"duration": 4, "wrench": {"tau3": 4}},
    {"duration": 4, "wrench": {"tau3": -4}}, {"duration": 3, "wrench": {"tau3": 0}},
    {"duration": 4, "wrench": {"tau3": -4}}, {"duration": 3, "wrench": {"tau3": 4}}]}
REAL_CHANNELS = ["p", "q", "r", "z", "phi", "theta", "psi"]


@pytest.fixture(scope="module")
def heavy():
    return load_vehicle(HEAVY)


@pytest.fixture(scope="module")
def yaw_run(heavy, tmp_path_factory):
    """A BlueROV2 Heavy yaw run with 30 % more yaw drag, logged as the 2016 BlueROV's: body rates at
    100 Hz, depth and attitude at 10 Hz, pulse widths at 16 V, heading within +-180 deg."""
    run, truth = synthesize(schedule_from_dict(YAW_TELEGRAPH), heavy, effects={"drag": {"yaw": 1.3}}, seed=5,
                            channels=REAL_CHANNELS, rates={"p": 100, "q": 100, "r": 100}, pwm_voltage=16.0,
                            name="yaw_like_2016")
    path = write_run(run, tmp_path_factory.mktemp("yaw") / "run.csv")
    return path, truth


def test_synth_writes_only_the_chosen_channels_at_their_rates(yaw_run):
    path, truth = yaw_run
    header = next(line for line in path.read_text().splitlines() if not line.startswith("#"))
    assert header.split(",")[:7] == ["t", "z", "phi", "theta", "psi", "p", "q"]
    assert "x" not in header.split(",") and "thrust_1" not in header and "pwm_8" in header
    run = read_run(path)
    assert run.channels == ("z", "phi", "theta", "psi", "p", "q", "r")
    assert run.metadata["voltage"] == "16"
    # 20 s at 100 Hz and at 10 Hz.
    assert np.isfinite(run.measured["r"]).sum() == 2001
    assert np.isfinite(run.measured["psi"]).sum() == 201
    # Commands at the 10 Hz control tick, blank (held) in between.
    assert run.input_rows.sum() == 201
    # The heading turns several times round and is logged within +-180 deg.
    heading = np.degrees(run.measured["psi"][np.isfinite(run.measured["psi"])])
    assert np.all(np.abs(heading) <= 180.0) and np.ptp(np.degrees(truth["true_states"][:, 5])) > 360


def test_compare_on_rates_and_attitude_reports_fit_percent(yaw_run, heavy, tmp_path):
    path, _ = yaw_run
    out = tmp_path / "cmp"
    assert main(["compare", str(path), "--vehicle", str(HEAVY), "--out", str(out)]) == 0
    report = json.loads((out / "compare.json").read_text())
    assert set(report["post"]["fit_percent"]) == set(REAL_CHANNELS)
    assert report["units"]["r"] == "deg/s"
    # The nominal model's yaw rate misses the 30 % extra drag: r terminal speed sqrt(1.3) too high.
    assert 60 < report["post"]["fit_percent"]["r"] < 95
    # The heading is compared as an angle: the wrapped log does not count 360 deg turns as error.
    assert report["post"]["rmse"]["psi"] < 90
    fired = [s["effect"] for s in report["signatures"]]
    assert fired == ["drag"] and "current" not in fired  # a current needs x, y: it must not fire
    assert "x" not in report["post"]["rmse"]
    assert not (out / "xy.png").exists() and (out / "states.png").exists()


def test_diagnose_recovers_yaw_drag_from_rates_and_attitude_only(yaw_run, heavy):
    path, _ = yaw_run
    diagnosis = diagnose([read_run(path)], heavy, effects=["drag", "thruster_gain", "yaw_moment", "current"])
    assert diagnosis.selected == ["drag"]
    assert diagnosis.final.params["drag"]["yaw"] == pytest.approx(1.3, abs=0.02)
    report = diagnosis.report()
    assert set(report["final"]["fit_percent"]) == set(REAL_CHANNELS)
    # With the drag in, the yaw rate is explained down to the gyro's 0.3 deg/s noise.
    assert report["final"]["rmse"]["r"] == pytest.approx(0.3, rel=0.1)
    assert report["final"]["fit_percent"]["r"] > 99
    assert report["baseline"]["fit_percent"]["r"] < 95
    assert report["explained"]


# ------------------------------------------------------------------ pauses (issue 22 item 10)
def _joined(first: Run, second: Run, gap: float, name: str = "paused") -> Run:
    """Two runs as one, the second starting ``gap`` s after the first ends."""
    offset = first.time[-1] + gap - second.time[0]
    return Run(name=name, time=np.concatenate([first.time, second.time + offset]),
               measured={c: np.concatenate([first.measured[c], second.measured[c]]) for c in first.measured},
               thrusts=np.vstack([first.thrusts, second.thrusts]), wrench=np.vstack([first.wrench, second.wrench]),
               metadata=dict(first.metadata))


@pytest.fixture(scope="module")
def paused_run():
    """Two surge runs with 40 % more surge drag, 100 s apart, the second 3 m further along x."""
    first, _ = synthesize(REPO / "problems" / "surge_15N.yaml", effects={"drag": {"surge": 1.4}}, seed=11)
    second, _ = synthesize(REPO / "problems" / "surge_15N.yaml", effects={"drag": {"surge": 1.4}}, seed=12,
                           start=(3.0, 0.0, 1.5))
    return _joined(first, second, 100.0), first, second


def test_a_pause_splits_the_run_with_one_warning(paused_run):
    run, first, second = paused_run
    parts, warnings = split_at_gaps([run])
    assert [p.name for p in parts] == ["paused_part1", "paused_part2"]
    assert [len(p.time) for p in parts] == [len(first.time), len(second.time)]
    assert len(warnings) == 1 and "\n" not in warnings[0]
    assert f"no sample for 100.0 s from {first.duration:.1f} s" in warnings[0]
    assert f"more than the {GAP_LIMIT:g} s a run may pause" in warnings[0]


def test_commands_missing_longer_than_the_limit_split_too(paused_run):
    _, first, _ = paused_run
    rows = np.ones(len(first.time), bool)
    rows[50:250] = False  # 20 s without a command from 5 s on
    run = Run(name="quiet", time=first.time, measured=first.measured, thrusts=first.thrusts, input_rows=rows)
    parts, warnings = split_at_gaps([run])
    assert len(parts) == 2 and "no command for" in warnings[0]
    # What the vehicle was told more than the limit after the last command is unknown: left out.
    assert parts[0].time[-1] == pytest.approx(first.time[49] + GAP_LIMIT)
    assert parts[1].time[0] == pytest.approx(first.time[250])


def test_compare_does_not_integrate_through_the_pause(paused_run):
    run, _, second = paused_run
    comparison = compare_run(run, signatures=False)
    assert len(comparison.parts) == 2 and comparison.warnings
    # The second part starts where it was measured (3 m further along x, at rest), not where the
    # first part's last command, held for 100 s, would have taken the model.
    assert comparison.parts[1][1][0] == pytest.approx(3.0, abs=0.05)
    alone = compare_run(second, signatures=False)
    rows = comparison.parts[1][0]
    np.testing.assert_allclose(comparison.post[rows, :6], alone.post[:, :6], atol=1e-6)


def test_fit_on_a_paused_run_recovers_the_hidden_drag(paused_run):
    run, _, _ = paused_run
    _, fit, _ = fit_named_effects([run], load_vehicle(), ["drag"])
    assert sorted(fit.run_rmse) == ["paused_part1", "paused_part2"]
    assert fit.params["drag"]["surge"] == pytest.approx(1.4, abs=3 * fit.stderr["drag"]["surge"] + 0.02)


# ------------------------------------------------------------------ long runs (issue 22 item 16)
def test_a_fit_beyond_its_size_is_refused_up_front(paused_run, monkeypatch):
    from odin_ocp.validation.fitting import residuals

    run, _, _ = paused_run
    monkeypatch.setattr(residuals, "MAX_FIT_SAMPLES", 1000)
    with pytest.raises(OdinError, match=r"run\(s\) 'paused_part1', 'paused_part2': [\d,]+ measured samples; a fit "
                                        r"takes at most 1,000 \(about 2 GB of memory\)"):
        fit_named_effects([run], load_vehicle(), ["drag"])


def test_march_keeping_only_the_sampled_rows_is_the_full_march(paused_run, model):
    from odin_ocp.validation.comparison.simulation import integration_grid, march

    run, _, _ = paused_run
    grid = integration_grid(np.arange(300) * 0.1, run.thrusts[:300], 0.03)
    z0 = np.concatenate([np.zeros(12), run.thrusts[0]])
    full = march(model, grid, z0, model.p_nominal)
    kept = march(model, grid, z0, model.p_nominal, rows=grid.sample_step, columns=[0, 5, 11])
    np.testing.assert_array_equal(kept, full[grid.sample_step][:, [0, 5, 11]])


BAD_SYNTH = [
    ("unknown_channel", ["--channels", "p,q,zz"], r"unknown channel 'zz' \(known: x, y, z, phi, theta, psi, u, v, w"),
    ("rate_of_an_absent_channel", ["--channels", "p,psi", "--rates", "z=10"],
     r"a rate for channel 'z', which the run does not write \(channels: p, psi\)"),
    ("rate_not_a_number", ["--channels", "r", "--rates", "r=fast"], r"--rates 'r=fast': rate of 'r' is not a number"),
    ("rate_too_high", ["--channels", "r", "--rates", "r=5000"], r"rate of channel 'r' must be within 0..1000 Hz"),
    ("pwm_without_tables", ["--channels", "r", "--pwm-voltage", "16"],
     r"synthetic pulse widths at 16 V: .*has no PWM command tables"),
]


@pytest.mark.parametrize("options, message", [b[1:] for b in BAD_SYNTH], ids=[b[0] for b in BAD_SYNTH])
def test_bad_synth_channel_options_are_one_line_errors(options, message, tmp_path, capsys):
    import re

    code = main(["synth", str(REPO / "problems" / "surge_15N.yaml"), "--out", str(tmp_path / "run")] + options)
    err = capsys.readouterr().err.strip()
    assert code == 1 and len(err.splitlines()) == 1 and re.search(message, err), err
    assert not (tmp_path / "run").exists()
