"""Forked work: values and errors come back, a dying child is reported, serial gives the same."""

import os

import numpy as np
import pytest

from odin_ocp.common.forked import ForkedCall, WarmWorker, can_fork

from .conftest import PROBLEMS

@pytest.fixture
def forking(monkeypatch):
    """Fork here even when an earlier test left a thread running (dask's IO loop would make the
    classes run serially): these children compute, answer and exit. Skipped without fork or
    with one core."""
    if not hasattr(os, "fork") or len(os.sched_getaffinity(0)) < 2:
        pytest.skip("needs fork and two cores")
    monkeypatch.setattr("odin_ocp.common.forked.can_fork", lambda: True)


def _boom():
    raise ValueError("thruster 9 does not exist")


@pytest.mark.parametrize("parallel", [True, False], ids=["forked", "serial"])
def test_call_returns_value_and_raises_errors(parallel):
    call = ForkedCall(lambda: (os.getpid(), np.arange(3.0)), parallel=parallel)
    pid, values = call.result()
    np.testing.assert_array_equal(values, [0.0, 1.0, 2.0])
    assert (pid != os.getpid()) == (parallel and can_fork())
    with pytest.raises(ValueError, match="thruster 9 does not exist"):
        ForkedCall(_boom, parallel=parallel).result()


def test_dead_child_is_an_error_not_a_hang(forking):
    parent = os.getpid()
    call = ForkedCall(lambda: os._exit(3) if os.getpid() != parent else None, what="second direct solve")
    with pytest.raises(RuntimeError, match=r"second direct solve process ended without a result \(exit status 3\)"):
        call.result()


def test_cancel_stops_the_child(forking):
    import time

    call = ForkedCall(lambda: time.sleep(30))
    started = time.perf_counter()
    call.cancel()
    assert time.perf_counter() - started < 5
    with pytest.raises(RuntimeError, match="cancelled"):
        call.result()


def _pid_and_sum(values):
    return os.getpid(), float(np.sum(values))


@pytest.mark.parametrize("parallel", [True, False], ids=["forked", "serial"])
def test_warm_worker_runs_one_call(parallel):
    with WarmWorker(lambda: None, parallel=parallel) as worker:
        pid, total = worker.call(_pid_and_sum, np.ones(4))
    assert total == 4.0
    assert (pid != os.getpid()) == (parallel and can_fork())


def test_warm_worker_closed_unused_and_failing_warm_up(forking):
    WarmWorker(lambda: None).close()
    worker = WarmWorker(_boom)
    with pytest.raises(ValueError, match="thruster 9"):
        worker.call(_pid_and_sum, np.ones(2))


@pytest.mark.slow
def test_parallel_solve_gives_the_serial_answer(forking):
    from odin_ocp.design.pipeline import solve_single
    from odin_ocp.design.problem import load_problem
    from odin_ocp.model.dynamics import OdinModel

    problem = load_problem(PROBLEMS / "surge_6dof_4m.yaml")
    serial = solve_single(problem, OdinModel(problem.vehicle))[0]
    parallel = solve_single(problem, OdinModel(problem.vehicle), parallel=True)[0]
    assert parallel["direct"]["final_time"] == serial["direct"]["final_time"]
    assert parallel["schedule"]["final_time"] == serial["schedule"]["final_time"]
    assert parallel["schedule"]["switchings"] == serial["schedule"]["switchings"]


def _answer(request):
    if request == "boom":
        raise ValueError("thruster 9 does not exist")
    if request == "die":
        os.kill(os.getpid(), 9)
    return os.getpid(), request * 2


def test_server_answers_request_after_request_and_says_when_it_dies(forking):
    from odin_ocp.common.forked import ForkedServer

    server = ForkedServer(_answer, what="run simulations")
    assert server.forked
    answers = []
    for request in (1, 2.5, "ab"):
        server.send(request)
        answers.append(server.receive())
    assert [a for _, a in answers] == [2, 5.0, "abab"]
    assert len({pid for pid, _ in answers}) == 1 and answers[0][0] != os.getpid()  # one child, kept
    server.send("boom")
    with pytest.raises(ValueError, match="thruster 9 does not exist"):
        server.receive()
    server.send(3)  # an error in one request leaves the child serving
    assert server.receive()[1] == 6
    server.send("die")
    with pytest.raises(RuntimeError, match=r"run simulations process ended without a result \(killed by signal 9\)"):
        server.receive()
    assert not server.forked
    server.close()  # closing a dead server is nothing


def test_split_evaluation_is_the_serial_one_bit_for_bit(forking, monkeypatch):
    """Runs simulated half in a forked process give the very residuals, Jacobian and poses
    one process gives (the fits' decisions must not depend on the machine's cores)."""
    from odin_ocp.model.vehicle import load_vehicle
    from odin_ocp.validation.fitting.pieces import SPLIT_WORK, estimated_work
    from odin_ocp.validation.fitting.residuals import RunResiduals

    monkeypatch.setattr("odin_ocp.validation.fitting.residuals.SPLIT_WORK", 1000)  # three short runs split too
    from odin_ocp.validation.runs.synthetic import synthesize

    effects = {"current": {"cy": 0.02}, "thruster_lag": {"tau": 0.2}}
    runs = [synthesize(str(PROBLEMS / "rectangle_adhoc.yaml"), effects=effects, seed=seed)[0] for seed in (1, 2, 3)]
    for k, run in enumerate(runs):
        run.name = f"r{k}"
    vehicle = load_vehicle()
    names = ["current.cx", "current.cy", "thruster_lag.tau"]
    out = {}
    for parallel in (False, True):
        problem = RunResiduals(runs, vehicle, parallel=parallel)
        assert 1000 <= estimated_work(problem.prepared, len(names)) < SPLIT_WORK
        theta = problem.start(names)
        theta[:3] += [0.01, 0.015, 0.25]
        out[parallel] = [problem.evaluate(names, theta), problem.evaluate(names, theta * 1.001, jacobian=False)]
        assert (problem._splitter is not None and problem._splitter.forked) == parallel
        if parallel:  # a child that dies leaves its runs to this process: the numbers the same
            child = problem._splitter.server._pid
            os.kill(child, 9)
            os.waitid(os.P_PID, child, os.WEXITED | os.WNOWAIT)  # dead (not reaped) before the next request
        out[parallel] += [problem.evaluate(names, theta * 1.002), problem.evaluate(names, theta * 1.003, jacobian=False)]
        assert problem._splitter is None or not problem._splitter.forked
    for serial, split in zip(out[False], out[True]):
        assert np.array_equal(serial[0], split[0])
        assert (serial[1] is None and split[1] is None) or np.array_equal(serial[1], split[1])
        assert all(np.array_equal(a, b) for a, b in zip(serial[2], split[2]))


@pytest.mark.parametrize("work, here, there", [
    ([5, 4, 3, 3, 1], [0, 3], [1, 2, 4]),   # 5+3 against 4+3+1: eight each
    ([10, 1, 1, 1], [0], [1, 2, 3]),        # one long run against the rest
    ([2, 2], [0], [1]),
], ids=["even-split", "one-long-run", "two-equal"])
def test_runs_are_dealt_to_two_processes_by_their_work(work, here, there):
    from odin_ocp.validation.fitting.pieces import balanced_halves

    assert balanced_halves(work) == (here, there)


def _square_or_fail(item):
    import time

    if item == "bad":
        raise ValueError("thruster 'bad' is not on this vehicle")
    time.sleep(0.2)  # long enough that the child, once forked, takes items too
    return os.getpid(), item * item


@pytest.mark.parametrize("parallel", [True, False], ids=["forked", "serial"])
def test_shared_map_gives_the_items_results_in_order(parallel, forking):
    from odin_ocp.common.forked import shared_map

    announced = []
    out = shared_map(_square_or_fail, [1, 2, 3, 4, 5, 6], parallel, "squares", announced.append)
    assert [value for _, value in out] == [1, 4, 9, 16, 25, 36]
    assert sorted(announced) == [1, 2, 3, 4, 5, 6]
    pids = {pid for pid, _ in out}
    assert len(pids) == (2 if parallel else 1) and os.getpid() in pids
    for items in ([1, "bad", 2], ["bad", 1, 2, 3]):
        with pytest.raises(ValueError, match="thruster 'bad' is not on this vehicle"):
            shared_map(_square_or_fail, items, parallel, "squares")


def test_candidates_fitted_two_at_a_time_are_the_candidates_fitted_in_turn(forking):
    """The first round deals every second candidate to a forked process: each candidate starts
    from the same primed Jacobian, so every fit and the selection are those of one process."""
    from odin_ocp.model.vehicle import load_vehicle
    from odin_ocp.validation.diagnosis.diagnose import diagnose
    from odin_ocp.validation.runs.synthetic import synthesize

    hidden = {"drag": {"surge": 1.5, "sway": 1.5, "heave": 1.0}, "current": {"cx": 0.03, "cy": -0.02}}
    runs = [synthesize(str(PROBLEMS / "rectangle_adhoc.yaml"), effects=hidden, seed=seed)[0] for seed in (4, 5)]
    for k, run in enumerate(runs):
        run.name = f"pool{k}"
    vehicle = load_vehicle()
    candidates = ["drag", "current", "thruster_gain", "thruster_lag", "buoyancy"]
    results = {parallel: diagnose(runs, vehicle, candidates, parallel=parallel, holdout=False)
               for parallel in (False, True)}
    serial, forked = results[False], results[True]
    assert [c.effect for c in forked.rounds[0]] == [c.effect for c in serial.rounds[0]]
    assert [c.fit.bic for c in forked.rounds[0]] == [c.fit.bic for c in serial.rounds[0]]
    assert forked.not_identifiable == serial.not_identifiable
    assert forked.selected == serial.selected and set(serial.selected) >= {"drag", "current"}
    assert forked.final.values() == serial.final.values()
    assert forked.simulations == serial.simulations
