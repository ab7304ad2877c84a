"""Error bars on a designed schedule and the robust schedule (issue 28).

The fitted vehicle is the demo's (``odin-ocp demo``, seed 2007: a water current and 28 %
more surge drag fitted from the pool run), its ``fitted:`` record written here with the
numbers that fit gives, so that the tests need no 20 s demo. The problem is
problems/surge_pure_4m.yaml.
"""

from __future__ import annotations

import copy
import time

import numpy as np
import pytest
import yaml

from odin_ocp.design.pipeline import solve_single
from odin_ocp.design.problem import load_problem
from odin_ocp.model.dynamics import OdinModel
from odin_ocp.studies.fitted import fitted_distribution
from odin_ocp.model.vehicle import load_vehicle

from .conftest import PROBLEMS

SURGE = PROBLEMS / "surge_pure_4m.yaml"
#: The demo's fit (seed 2007): values, standard errors and the one strong correlation.
DEMO_FIT = {
    "values": {"current.cx": -0.03167813860971904, "current.cy": -4.126118289761965e-05,
               "drag.surge": 1.2826579319169895},
    "stderr": {"current.cx": 0.0017390394303340494, "current.cy": 0.00043298632261389405,
               "drag.surge": 0.01770243878669356},
    "correlation": {"current.cx": {"current.cx": 1.0, "current.cy": -0.0006135180862647567,
                                   "drag.surge": 0.9686245011719021},
                    "current.cy": {"current.cx": -0.0006135180862647567, "current.cy": 1.0,
                                   "drag.surge": -0.0006326894737974079},
                    "drag.surge": {"current.cx": 0.9686245011719021, "current.cy": -0.0006326894737974079,
                                   "drag.surge": 1.0}},
}


def fitted_file(directory, stderr_factor: float = 1.0):
    """The shipped ODIN with the demo's fitted effects and ``fitted:`` record (errors scaled)."""
    document = yaml.safe_load(load_vehicle().to_yaml())
    values = DEMO_FIT["values"]
    document["effects"] = {"current": {"cx": values["current.cx"], "cy": values["current.cy"]},
                           "drag": {"surge": values["drag.surge"]}}
    record = copy.deepcopy(DEMO_FIT)
    record["stderr"] = {k: v * stderr_factor for k, v in record["stderr"].items()}
    document["fitted"] = [{"date": "2026-12-23T00:00:00Z", "effects": ["current", "drag"], **record,
                           "runs": ["pool_run"]}]
    path = directory / f"fitted_{stderr_factor:g}.yaml"
    path.write_text(yaml.safe_dump(document, sort_keys=False))
    return path


@pytest.fixture(scope="module")
def solved(tmp_path_factory):
    path = fitted_file(tmp_path_factory.mktemp("fitted"))
    problem = load_problem(SURGE, load_vehicle(path))
    model = OdinModel(problem.vehicle)
    started = time.perf_counter()
    report, result, switching = solve_single(problem, model)
    return problem, model, report, result, switching, time.perf_counter() - started


def test_the_distribution_is_the_records_covariance(solved):
    problem = solved[0]
    d = fitted_distribution(problem.vehicle)
    se = np.array([DEMO_FIT["stderr"][n] for n in d.names])
    assert d.names == ("current.cx", "current.cy", "drag.surge")
    assert d.covariance[0, 2] == pytest.approx(0.9686245011719021 * se[0] * se[2], rel=1e-12)
    root = d.square_root()
    assert root @ root.T == pytest.approx(d.covariance, rel=1e-9, abs=1e-15)
    assert d.mean == pytest.approx([DEMO_FIT["values"][n] for n in d.names], rel=1e-12)


def test_first_order_miss_agrees_with_the_monte_carlo(solved):
    """Done-when: first-order std of the end position within 15 % of the Monte Carlo one (1000 samples)."""
    from odin_ocp.design.direct.transcription import DirectTranscription
    from odin_ocp.studies.uncertainty import design_uncertainty

    problem, model, _, result, switching, solve_seconds = solved
    block, finals = design_uncertainty(problem, model, DirectTranscription(problem, model), result, switching,
                                       fitted_distribution(problem.vehicle), samples=1000, workers=1)
    first, mc = block["miss"]["position"]["std"], block["monte_carlo"]["position_std"]
    assert first == pytest.approx(0.01953, rel=0.01)  # about 2 cm: the drag and the current it trades with
    assert abs(first - mc) <= 0.15 * mc
    assert block["miss"]["velocity"]["std"] == pytest.approx(block["monte_carlo"]["velocity_std"], rel=0.15)
    assert finals.shape == (1000, 12)
    assert 0.2 < block["monte_carlo"]["p_within_tolerance"] < 0.4
    assert block["ranking"][0]["parameter"] == "drag.surge"
    assert sum(r["share"] for r in block["ranking"]) == pytest.approx(1.0, abs=1e-9)
    # The switching time's derivatives (structure-held re-solves) add up to the multipliers' dT/dp:
    # one switch, two arcs, so T = t1 + d2 and std(T) >= 0 is checked through the time itself.
    assert block["switch_times"][0]["std"] > 0 and block["final_time"]["std"] > 0
    # Done-when: 1000 samples in under ten nominal solve times (serial here; a pool halves it).
    assert block["monte_carlo"]["seconds"] < 10 * solve_seconds + 2.0


def test_switch_time_derivatives_add_up_to_the_time_sensitivity(solved):
    from odin_ocp.design.direct.transcription import DirectTranscription
    from odin_ocp.studies.uncertainty import switch_time_jacobian

    problem, model, _, result, switching, _ = solved
    d = fitted_distribution(problem.vehicle)
    jac = switch_time_jacobian(DirectTranscription(problem, model), result, switching, d)
    index = [model.index[n] for n in d.names]
    # The re-solves' final time moves as the arc NLP's multipliers say (-lam_p, exact).
    d_total = np.asarray(switching.time_sensitivity)[index]
    assert jac[-1] == pytest.approx(d_total, rel=1e-4, abs=1e-9)
    # More drag: a later switch, and a shorter braking arc (the drag brakes too), so the
    # switch moves more than the end.
    assert jac[0, 2] > d_total[2] > 0


def test_zero_standard_errors_give_exactly_the_nominal_numbers(tmp_path):
    from odin_ocp.design.direct.transcription import DirectTranscription
    from odin_ocp.studies.robust import robust_design
    from odin_ocp.studies.uncertainty import design_uncertainty, end_state_sensitivity

    problem = load_problem(SURGE, load_vehicle(fitted_file(tmp_path, 0.0)))
    model = OdinModel(problem.vehicle)
    _, result, switching = solve_single(problem, model)
    d = fitted_distribution(problem.vehicle)
    block, finals = design_uncertainty(problem, model, DirectTranscription(problem, model), result, switching, d,
                                       samples=20)
    nominal = end_state_sensitivity(problem, model, switching.schedule, d, result.p).final_state()
    assert np.array_equal(finals, np.tile(nominal, (20, 1)))
    assert block["final_time"] == {"value": switching.schedule.total_duration, "std": 0.0}
    assert all(s["std"] == 0.0 for s in block["switch_times"])
    assert block["miss"]["position"]["std"] == 0.0 and block["monte_carlo"]["position_std"] == 0.0
    assert block["monte_carlo"]["p_within_tolerance"] == 1.0
    robust, schedule, _ = robust_design(problem, model, result, switching.schedule, d, 0.95, samples=20)
    assert schedule is switching.schedule and robust["final_time"] == robust["nominal_final_time"]
    assert robust["p_within_tolerance"] == robust["nominal_p_within_tolerance"] == 1.0


def test_process_pool_and_dask_give_the_serial_numbers(solved):
    from odin_ocp.studies.uncertainty import monte_carlo

    problem, model, _, result, switching, _ = solved
    d = fitted_distribution(problem.vehicle)
    serial, info = monte_carlo(problem, model, switching.schedule, d, result.p, 40, 3, workers=1)
    pool, pool_info = monte_carlo(problem, model, switching.schedule, d, result.p, 40, 3, workers=2)
    assert info["executor"] == "serial"
    assert np.array_equal(serial, pool)
    distributed = pytest.importorskip("distributed")
    with distributed.LocalCluster(n_workers=1, threads_per_worker=1, processes=True,
                                  dashboard_address=None) as cluster, distributed.Client(cluster) as client:
        remote, remote_info = monte_carlo(problem, model, switching.schedule, d, result.p, 40, 3, client=client)
    assert remote_info["executor"] == "dask"
    assert np.array_equal(serial, remote)


def test_fit_writes_the_correlation_beside_the_standard_errors(tmp_path, capsys):
    """Item 1: the fitted: record holds the correlation of the fitted parameters, effect and
    grey-box vehicle parameters alike, symmetric with a unit diagonal, and fitted_distribution
    reads it back as the fit's covariance about the values written."""
    from odin_ocp.cli import main
    from odin_ocp.validation.runs.run_file import write_run
    from odin_ocp.validation.runs.synthetic import synthesize

    run, _ = synthesize(str(PROBLEMS / "rectangle_adhoc.yaml"),
                        effects={"current": {"cx": 0.02, "cy": -0.015}, "drag": {"surge": 1.5}}, seed=64, name="run")
    path = write_run(run, tmp_path / "run.csv")
    assert main(["fit", str(path), "--effect", "current", "--param", "drag.linear.surge",
                 "--out", str(tmp_path / "fit")]) == 0
    capsys.readouterr()
    vehicle = load_vehicle(tmp_path / "fit" / "fitted_vehicle.yaml")
    record = vehicle.document["fitted"][-1]
    names = list(record["stderr"])
    assert names == ["drag.linear.surge", "current.cx", "current.cy"]
    corr = np.array([[record["correlation"][a][b] for b in names] for a in names])
    assert np.diag(corr) == pytest.approx([1.0, 1.0, 1.0]) and corr == pytest.approx(corr.T)
    assert 0.05 < abs(corr[0, 1]) < 1  # the surge drag trades with the current along the track
    d = fitted_distribution(vehicle)
    assert d.covariance[0, 1] == pytest.approx(corr[0, 1] * record["stderr"]["drag.linear.surge"]
                                               * record["stderr"]["current.cx"], rel=1e-12)
    assert d.mean == pytest.approx([record["values"][n] for n in names], rel=1e-12)
    # The run had 50 % more surge drag: the linear coefficient alone takes it (35.789 shipped).
    assert d.mean[0] == vehicle.values["drag.linear.surge"] > 1.3 * 35.789


def test_solve_uncertainty_writes_the_spec_block_and_robust_the_price(tmp_path, capsys):
    import json

    from odin_ocp.cli import main

    vehicle = fitted_file(tmp_path)
    out = tmp_path / "out"
    assert main(["solve", str(SURGE), "--vehicle", str(vehicle), "--out", str(out), "--robust", "0.95",
                 "--samples", "200", "--no-figures", "--serial"]) == 0
    printed = capsys.readouterr().out
    assert "uncertainty: T = 21.79" in printed and "robust (P = 0.95)" in printed
    report = json.loads((out / "report.json").read_text())
    block = report["uncertainty"]
    assert set(block) >= {"parameters", "samples", "tolerance", "final_time", "switch_times", "miss",
                          "monte_carlo", "ranking"}
    assert set(block["monte_carlo"]) >= {"position_std", "position_rms", "position_quantiles",
                                         "p_within_tolerance", "seconds"}
    assert set(block["miss"]) == {"position", "attitude", "velocity"}
    robust = report["robust"]
    assert set(robust) >= {"probability", "final_time", "nominal_final_time", "p_within_tolerance",
                           "nominal_p_within_tolerance", "samples", "scenarios", "solve_seconds"}
    assert robust["nominal_final_time"] == pytest.approx(21.7947, abs=1e-3)
    # On the demo's fit the scenario design (about 36 s) arrives no more often than the
    # nominal schedule: the nominal one is kept and written, and the note says why.
    assert robust["scenario_final_time"] > 1.3 * robust["nominal_final_time"]
    assert "nominal schedule is kept" in robust["note"]
    # The held sway cannot be steered: the cross current's first-order drift in y bounds every
    # schedule. Its share within 1 cm is 2 Phi(tol / sigma_y) - 1 with sigma_y from the CVODES
    # sensitivity of the nominal schedule (0.71 cm: 84 %); 200 samples give it within 0.06.
    assert robust["held_p_within_tolerance"] == pytest.approx(held_bound(tmp_path), abs=0.06)
    assert "what a pure surge holds (y) ends within the tolerance in only" in robust["note"]
    assert f"robust: {robust['note']}" in printed


def held_bound(tmp_path) -> float:
    from scipy.stats import norm

    from odin_ocp.studies.uncertainty import end_state_sensitivity

    problem = load_problem(SURGE, load_vehicle(fitted_file(tmp_path)))
    model = OdinModel(problem.vehicle)
    _, result, switching = solve_single(problem, model)
    d = fitted_distribution(problem.vehicle)
    jacobian = end_state_sensitivity(problem, model, switching.schedule, d, result.p).evaluate().jacobian
    sigma_y = float(np.sqrt(jacobian[1] @ d.covariance @ jacobian[1]))
    assert 0.006 < sigma_y < 0.009  # the 0.43 mm/s cross current over about 17 s of the 21.8
    return float(2 * norm.cdf(problem.tolerance.position / sigma_y) - 1)


def test_held_share_counts_only_what_a_pure_motion_holds():
    from odin_ocp.studies.robust import held_share

    problem = load_problem(SURGE)
    finals = np.tile(problem.final, (4, 1))
    finals[:, 0] += [0.5, -0.5, 0.0, 0.0]           # the surge's own miss does not count
    finals[:, 1] = [0.0, 0.005, 0.02, -0.011]       # sway: two of four within 1 cm
    assert held_share(problem, finals) == 0.5
    finals[0, 3] = np.radians(1.0)                  # a held roll of 1 deg is out of 0.5 deg
    assert held_share(problem, finals) == 0.25
    assert held_share(load_problem(PROBLEMS / "surge_6dof_4m.yaml"), finals) is None


def test_a_turn_ranks_the_parameters_by_the_heading_miss(tmp_path):
    """One uncertain yaw damping: all of the heading's variance is its, and the turn's heading
    miss moves with it as the CVODES sensitivity says."""
    from odin_ocp.design.direct.transcription import DirectTranscription
    from odin_ocp.studies.uncertainty import design_uncertainty

    document = yaml.safe_load(load_vehicle().to_yaml())
    document["fitted"] = [{"date": "2026-12-24T00:00:00Z", "effects": [], "values": {"drag.linear.yaw": 16.8545},
                           "stderr": {"drag.linear.yaw": 1.0}, "runs": ["turn"]}]
    path = tmp_path / "fitted_yaw.yaml"
    path.write_text(yaml.safe_dump(document, sort_keys=False))
    problem = load_problem(PROBLEMS / "yaw_pure_90deg.yaml", load_vehicle(path))
    model = OdinModel(problem.vehicle)
    _, result, switching = solve_single(problem, model)
    d = fitted_distribution(problem.vehicle)
    block, finals = design_uncertainty(problem, model, DirectTranscription(problem, model), result, switching, d,
                                       samples=100)
    assert block["attitude_ranking"] == [{"parameter": "drag.linear.yaw", "share": pytest.approx(1.0)}]
    # More yaw damping turns less far: the heading's spread is the first-order one (1 N m s of 16.9).
    assert np.std(np.degrees(finals[:, 5])) == pytest.approx(block["miss"]["attitude"]["std"], rel=0.2)
    assert block["miss"]["attitude"]["std"] > 0.05 * problem.tolerance.attitude


def test_uncertainty_needs_a_fitted_vehicle(tmp_path, capsys):
    from odin_ocp.cli import main

    code = main(["solve", str(SURGE), "--out", str(tmp_path / "o"), "--uncertainty", "--no-figures"])
    err = capsys.readouterr().err
    assert code != 0 and "has no fit with standard errors" in err and len(err.strip().splitlines()) == 1
    assert not (tmp_path / "o").exists()
