"""Sweeps: same numbers on one worker, a local process pool and a Dask cluster."""

import math

import numpy as np
import pytest

from odin_ocp.cli import main
from odin_ocp.common.errors import OdinError
from odin_ocp.studies.sweep import SweepAxis, parse_sweep, run_sweep, sample_values

from .conftest import PROBLEMS

PROBLEM = PROBLEMS / "surge_pure_4m.yaml"
AXES = [SweepAxis("drag.surge", 0.8, 1.2)]
VALUES = sample_values(AXES, samples=5)


@pytest.fixture(scope="module")
def serial():
    return run_sweep(PROBLEM, AXES, VALUES, workers=1, chunk=2, progress=False)


def _same(a, b):
    np.testing.assert_allclose(a.final_time, b.final_time, rtol=1e-10)
    np.testing.assert_allclose(a.miss_position, b.miss_position, rtol=1e-9, atol=1e-12)
    assert [r["status"] for r in a.rows] == [r["status"] for r in b.rows]


def test_serial_sweep_numbers(serial):
    assert serial.executor == "serial"
    t = serial.final_time
    assert np.all(np.isfinite(t))
    assert np.all(np.diff(t) > 0)                         # more drag, slower optimum
    middle = 2                                            # drag.surge = 1: the nominal problem
    assert VALUES[middle, 0] == pytest.approx(1.0)
    assert t[middle] == pytest.approx(serial.nominal_time, abs=1e-7)
    assert t[middle] == pytest.approx(17.957813, rel=2e-4)
    # The nominal schedule lands on target with the nominal drag only.
    miss = serial.miss_position
    assert miss[middle] < 1e-3
    assert miss[0] > 0.1 and miss[-1] > 0.1


def test_local_pool_gives_same_numbers(serial):
    pooled = run_sweep(PROBLEM, AXES, VALUES, workers=2, chunk=2, progress=False)
    assert pooled.executor == "processes" and pooled.workers == 2
    _same(serial, pooled)


def test_dask_local_cluster_gives_same_numbers(serial):
    distributed = pytest.importorskip("distributed")
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=False,
                                  dashboard_address=None) as cluster:
        result = run_sweep(PROBLEM, AXES, VALUES, scheduler=cluster.scheduler_address, chunk=2,
                           progress=False)
    assert result.executor == "dask" and result.workers == 2
    _same(serial, result)


def test_failed_sample_is_reported_and_the_sweep_goes_on(tmp_path, capsys):
    """An opposing current of 1.2 or 0.6 m/s: 15 N cannot make headway, Ipopt reports infeasible."""
    assert main(["sensitivity", str(PROBLEM), "--sweep", "current.cx=-1.2:0", "--samples", "3",
                 "--workers", "1", "--no-progress", "--out", str(tmp_path / "sw")]) == 0
    captured = capsys.readouterr()
    assert "sample 0 (current.cx = -1.2) failed: Ipopt Infeasible_Problem_Detected" in captured.err
    lines = (tmp_path / "sw" / "sweep.csv").read_text().splitlines()
    rows = [line.split(",") for line in lines if not line.startswith("#")]
    header, body = rows[0], rows[1:]
    status = [r[header.index("status")] for r in body]
    assert status == ["failed", "failed", "solved"]
    assert math.isnan(float(body[0][header.index("final_time")]))
    # Nominal drag: the exact optimum of docs/spec.md section 4, within the N = 100 discretisation (0.02 %).
    assert float(body[2][header.index("final_time")]) == pytest.approx(17.957813, rel=2e-4)
    nominal = next(line for line in lines if line.startswith("# nominal_final_time:"))
    assert float(nominal.split(":", 1)[1]) == pytest.approx(17.957813, rel=2e-4)
    assert [float(r[header.index("current.cx")]) for r in body] == pytest.approx([-1.2, -0.6, 0.0])
    assert (tmp_path / "sw" / "sweep.png").exists()


def test_two_parameter_grid_is_serpentine():
    values = sample_values([SweepAxis("drag.surge", 0, 1), SweepAxis("drag.sway", 0, 1)], grid=3)
    assert values.shape == (9, 2)
    # Consecutive samples are grid neighbours.
    steps = np.abs(np.diff(values, axis=0)).sum(axis=1)
    assert np.allclose(steps, 0.5)
    lhs = sample_values([SweepAxis("drag.surge", 0.5, 1.5), SweepAxis("drag.sway", 0.5, 1.5)], samples=16)
    assert lhs.shape == (16, 2) and lhs.min() >= 0.5 and lhs.max() <= 1.5


@pytest.mark.parametrize("text, message", [
    ("drag.surge", "expected NAME=LOW:HIGH"),
    ("drag.surg=0.5:1.5", "unknown parameter 'drag.surg'"),
    ("drag.surge=1.5:0.5", "need LOW < HIGH"),
    ("drag.surge=a:b", "must be numbers"),
], ids=["no-range", "unknown-name", "reversed", "not-numbers"])
def test_bad_sweep_option(text, message):
    with pytest.raises(OdinError, match=message):
        parse_sweep(text)


def test_unreachable_dask_scheduler_is_a_clear_error():
    with pytest.raises(OdinError, match="cannot connect to the Dask scheduler at tcp://127.0.0.1:1"):
        run_sweep(PROBLEM, AXES, VALUES, scheduler="tcp://127.0.0.1:1", connect_timeout=1.0, progress=False)


@pytest.mark.slow
def test_dask_process_cluster_gives_same_numbers(serial):
    """Workers in their own processes (spawned): each builds its solver from the problem file."""
    distributed = pytest.importorskip("distributed")
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  dashboard_address=None) as cluster, distributed.Client(cluster) as client:
        result = run_sweep(PROBLEM, AXES, VALUES, client=client, chunk=2, progress=False)
    _same(serial, result)


def test_two_parameter_map_command(tmp_path, capsys):
    """A 2 x 2 grid of the two surge coefficients: the CSV, the summary and the map."""
    import json

    assert main(["sensitivity", str(PROBLEM), "--sweep", "drag.linear.surge=30:40",
                 "--sweep", "drag.quadratic.surge=30:40", "--grid", "2", "--workers", "1",
                 "--no-progress", "--out", str(tmp_path / "map")]) == 0
    summary = json.loads((tmp_path / "map" / "sweep.json").read_text())
    assert summary["samples"] == 4 and summary["solved"] == 4
    low, high = summary["final_time_range"]
    # Both coefficients at their lowest give the fastest optimum, both highest the slowest.
    assert low < 17.96 < high
    assert (tmp_path / "map" / "sweep.png").stat().st_size > 5000
    assert "4 samples of drag.linear.surge, drag.quadratic.surge" in capsys.readouterr().out


# ------------------------------------------------------------------ the time estimate (issue 22 item 17)
def test_sample_count_without_making_the_samples():
    from odin_ocp.studies.sweep import sample_count

    two = [SweepAxis("drag.surge", 0.5, 1.5), SweepAxis("drag.sway", 0.5, 1.5)]
    assert sample_count(AXES, samples=100_000_000) == 100_000_000
    assert sample_count(two, grid=10_000) == 100_000_000
    assert sample_count(two) == 21
    # Two parameters without --samples: the 21 default samples (an internal error before).
    assert sample_values(two).shape == (21, 2)
    with pytest.raises(OdinError, match="--grid must be at least 1, got 0"):
        sample_count(two, grid=0)


def test_a_sweep_beyond_the_limit_is_refused_with_its_estimate(tmp_path, monkeypatch, capsys):
    from odin_ocp.studies import sweep_budget as sweep

    monkeypatch.setattr(sweep, "SWEEP_TIME_LIMIT", 0.01)
    out = tmp_path / "sweep"
    code = main(["sensitivity", str(PROBLEM), "--sweep", "drag.surge=0.8:1.2", "--samples", "40",
                 "--workers", "1", "--no-progress", "--out", str(out)])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 1 and len(err) == 1 and not out.exists()
    match = __import__("re").search(r"a sweep of 40 samples would take about ([\d.e+]+) (s|min) on 1 worker "
                                    r"\(([\d.e+-]+) s a sample, timed on 4\), beyond the limit of 0\.01 s: .*"
                                    r"\(--allow-long\)$", err[0])
    assert match, err[0]
    estimate = float(match.group(1)) * (60 if match.group(2) == "min" else 1)
    # The four timed samples are kept: 36 left on one worker (two digits printed).
    assert estimate == pytest.approx(36 * float(match.group(3)), rel=0.06)
    code = main(["sensitivity", str(PROBLEM), "--sweep", "drag.surge=0.8:1.2", "--samples", "6",
                 "--workers", "1", "--no-progress", "--no-figures", "--allow-long", "--out", str(out)])
    assert code == 0 and (out / "sweep.csv").is_file()


def test_a_hundred_million_samples_are_refused_before_they_are_made(tmp_path, capsys):
    code = main(["sensitivity", str(PROBLEM), "--sweep", "drag.surge=0.5:1.5", "--samples", "100000000",
                 "--workers", "2", "--no-progress", "--out", str(tmp_path / "sweep")])
    err = capsys.readouterr().err
    assert code == 1
    match = __import__("re").search(r"about ([\d.e+]+) (days|years) on 2 workers \(([\d.e+-]+) s a sample", err)
    assert match, err
    days = float(match.group(1)) * (365.25 if match.group(2) == "years" else 1)
    # 1e8 samples (the four timed ones were others: all are left) on two workers.
    assert days * 86400 == pytest.approx(1e8 * float(match.group(3)) / 2, rel=0.06)


def test_the_timed_first_chunk_is_the_sweeps_first_chunk(serial, monkeypatch):
    """Timed for the estimate, the first chunk is kept: the numbers are those of a plain sweep."""
    from odin_ocp.studies import sweep_budget as sweep

    monkeypatch.setattr(sweep, "_SAMPLE_COST_BOUND", 1e9)   # always time the first chunk
    timed = run_sweep(PROBLEM, AXES, VALUES, workers=1, chunk=2, progress=False, time_limit=1e6)
    assert len(timed.rows) == len(VALUES)
    _same(serial, timed)
