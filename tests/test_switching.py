"""Switching-time schedules read off the direct controls."""

from pathlib import Path

import numpy as np
import pytest

from odin_ocp.design.direct.transcription import DirectTranscription
from odin_ocp.model.dynamics import OdinModel
from odin_ocp.design.problem import load_problem
from odin_ocp.design.switching.structure import PIECE_GAIN, _merge_short, _runs, classify, fitted_structure, piecewise_fit
from odin_ocp.design.switching.schedule import count_switchings, switching_schedule

PROBLEMS = Path(__file__).resolve().parents[1] / "problems"


def test_structure_reading_merges_short_runs():
    labels = np.array(list("UUUUUUUUIL" + "LLL"))
    runs = _merge_short(_runs(labels), min_len=2)
    assert [r[0] for r in runs] == ["U", "L"]
    assert runs[0][2] == runs[1][1] and runs[-1][2] == len(labels)
    # Chattering between the bounds becomes one interior run (a free level).
    chatter = np.array(list("UUUUULULULLLLLL"))
    assert [r[0] for r in _merge_short(_runs(chatter), min_len=3)] == ["U", "I", "L"]
    assert list(classify(np.array([[1.0], [-0.999], [0.0], [0.5]]), np.array([0.0]))[:, 0]) == list("ULZI")


def test_piecewise_fit_cuts_where_the_mean_changes():
    # Bang, then a chattering singular arc of mean -0.2, then the other bound.
    chatter = np.tile([-1.0, 0.6], 5)
    values = np.concatenate([np.ones(6), chatter, -np.ones(4)])
    fits = piecewise_fit(values, max_pieces=4, min_len=2)
    assert [cuts for _, cuts in fits[:3]] == [[0, 20], [0, 6, 20], [0, 6, 16, 20]]
    assert fits[2][0] == pytest.approx(10 * 0.8 ** 2)        # the chatter about its mean
    assert fits[2][0] - fits[3][0] < PIECE_GAIN               # a fourth piece gains too little
    with pytest.raises(IndexError):
        piecewise_fit(values, max_pieces=11, min_len=2)[10]  # pieces of 2 intervals: at most 10


@pytest.mark.parametrize("budget", [1, 2, 4], ids=lambda b: f"max_switchings={b}")
def test_fitted_structure_keeps_each_thrusters_budget(budget):
    chatter = np.tile([-1.0, 0.6], 5)
    a = np.concatenate([np.ones(6), chatter, -np.ones(4)])
    b = np.concatenate([-np.ones(13), np.ones(7)])            # one switch, at its own time
    structure = fitted_structure(np.stack([a, b], axis=1), interval=0.1, min_dwell=0.2, max_switchings=budget)
    assert structure.max_changes <= budget
    assert 13 in structure.boundaries                         # b switches where it does
    assert structure.level_guess[structure.level_index[0][0]] == pytest.approx(1.0)
    if budget >= 2:                                           # bang, singular arc at its mean, bang
        assert structure.boundaries == [0, 6, 13, 16, 20] and structure.level_guess[1] == pytest.approx(-0.2)
    capped = fitted_structure(np.stack([a, b], axis=1), 0.1, 0.2, budget, max_arcs=2)
    assert capped.n_arcs <= 2 and capped.max_changes <= budget


def test_surge_pure_schedule_is_the_exact_bang_bang():
    problem = load_problem(PROBLEMS / "surge_pure_4m.yaml")
    direct = DirectTranscription(problem, OdinModel(problem.vehicle))
    result = direct.solve()
    s = switching_schedule(direct, result)
    assert len(s.schedule.arcs) == 2                          # one switch
    assert abs(s.final_time - 17.957813) / 17.957813 < 1e-6
    assert s.schedule.start_times[1] == pytest.approx(15.030366, abs=1e-4)
    assert s.switchings == [1, 1, 1, 1, 0, 0, 0, 0]
    assert s.resim_final_error["position"] < 1e-6 and s.success
    assert s.final_time < result.final_time                   # no grid to obey
    report = s.report
    assert set(report) >= {"final_time", "arcs", "switchings", "resim_final_error"}
    wrench = s.schedule.wrenches(problem.vehicle)
    assert wrench[:, 0] == pytest.approx([15, -15])


@pytest.fixture(scope="module")
def six_dof():
    problem = load_problem(PROBLEMS / "surge_6dof_4m.yaml")
    direct = DirectTranscription(problem, OdinModel(problem.vehicle), backend="map")
    result = direct.solve()
    return problem, result, switching_schedule(direct, result)


@pytest.mark.slow
def test_six_dof_surge_schedule_within_one_percent(six_dof):
    problem, result, s = six_dof
    print(s.report)
    assert s.success
    assert s.resim_final_error["position"] < 0.01 and s.resim_final_error["velocity"] < 0.01
    assert max(count_switchings(s.schedule, problem.vehicle)) <= 4
    assert len(s.schedule.arcs) <= problem.schedule.max_arcs
    # Measured: 10.4896 s against the direct 10.4604 s (+0.28 %), switchings [1, 1, 1, 1, 4, 3, 3, 4].
    assert s.final_time <= 1.01 * result.final_time


@pytest.mark.slow
def test_bench_surge_6dof_direct_and_schedule_as_the_cli_solves_them():
    """Issue 14's numbers: Solve_Succeeded, T no worse than rockit's 17.267995 s (its
    MultipleShooting on the same NLP, benchmarks/solve.py) by 0.1 %, schedule within 0.5 %."""
    from odin_ocp.design.pipeline import solve_single

    problem = load_problem(PROBLEMS / "bench_surge_6dof.yaml")
    report, result, s = solve_single(problem, OdinModel(problem.vehicle))
    assert report["status"] == "solved" and result.ipopt_status == "Solve_Succeeded"
    assert result.final_time <= 17.267995 * 1.001
    assert s.final_time <= 1.005 * result.final_time
    assert max(s.switchings) <= 4
    assert s.resim_final_error["position"] <= 0.01
