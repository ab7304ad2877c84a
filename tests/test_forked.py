"""Forked work: values and errors come back, a dying child is reported, serial gives the same."""

import os

import numpy as np
import pytest

from odin_ocp.common.forked import ForkedCall, WarmWorker, can_fork

from .conftest import PROBLEMS

@pytest.fixture
def forking():
    """Skip unless this process may fork now (POSIX, two cores, no other thread running:
    an earlier test's thread pool makes the classes run serially)."""
    if not can_fork():
        import threading

        pytest.skip(f"needs fork, two cores and a single-threaded process (threads: {threading.enumerate()})")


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
