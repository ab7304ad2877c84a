"""How a command ends when its surroundings fail (issue 22, item 15): stdout piped into a reader
that goes away, stdout on a full device, Ctrl-C (also while a forked child solves)."""

import os
import signal
import subprocess
import sys
import time

import pytest

from odin_ocp.common.forked import ForkedCall, can_fork

from .conftest import PROBLEMS, REPO

SURGE = str(PROBLEMS / "surge_15N.yaml")


def _command(*args):
    env = dict(os.environ, PYTHONPATH=str(REPO / "src"))
    return [sys.executable, "-m", "odin_ocp.cli", *args], env


def test_a_reader_that_goes_away_is_a_quiet_exit(tmp_path):
    """``odin-ocp simulate ... | head -0``: no traceback, no "Exception ignored", status 0."""
    command, env = _command("simulate", SURGE, "--no-figures", "--out", str(tmp_path / "o"))
    process = subprocess.Popen(command, stdout=subprocess.PIPE, stderr=subprocess.PIPE, env=env)
    process.stdout.close()  # the reader is gone before the first line
    err = process.stderr.read().decode()
    assert process.wait(timeout=300) == 0 and err == ""


@pytest.mark.skipif(not os.path.exists("/dev/full"), reason="needs /dev/full")
def test_stdout_on_a_full_device_is_one_line_and_exit_1(tmp_path):
    command, env = _command("simulate", SURGE, "--no-figures", "--out", str(tmp_path / "o"))
    with open("/dev/full", "w") as full:
        done = subprocess.run(command, stdout=full, stderr=subprocess.PIPE, env=env, timeout=300, text=True)
    assert done.returncode == 1
    assert done.stderr == "odin-ocp simulate: error: cannot write to stdout: No space left on device\n"


@pytest.mark.skipif(not can_fork(), reason="the forked second solve needs fork and two cores")
def test_ctrl_c_during_a_6dof_solve_says_interrupted_and_writes_nothing(tmp_path):
    """Ipopt swallows the KeyboardInterrupt of Ctrl-C; the command must still stop with 130."""
    out = tmp_path / "solve"
    command, env = _command("solve", str(PROBLEMS / "surge_6dof_4m.yaml"), "--no-figures", "--out", str(out))
    process = subprocess.Popen(command, stdout=subprocess.PIPE, stderr=subprocess.PIPE, env=env, text=True,
                               start_new_session=True)
    first = process.stderr.readline()  # "...: NLP built (...), solving": both solves are under way
    assert "solving" in first, first
    time.sleep(0.5)  # inside Ipopt, which swallows the interrupt (a 6-DOF solve takes seconds)
    os.killpg(process.pid, signal.SIGINT)  # as the terminal sends it: to the whole group
    out_text, err = process.communicate(timeout=300)
    assert process.returncode == 130, err
    assert err.strip().splitlines()[-1] == "odin-ocp solve: interrupted"
    assert "without a result" not in err and "Traceback" not in err
    assert err.count("interrupted") == 1 and "second direct optimum" not in err  # the child said nothing
    assert out_text == "" and not out.exists()


def _sleep(seconds):
    time.sleep(seconds)
    return seconds


@pytest.fixture
def forking(monkeypatch):
    """Fork even when an earlier test left a thread running (dask's IO loop): these children only
    sleep or exit, and what they test is the parent's reading of how a child ended."""
    monkeypatch.setattr("odin_ocp.common.forked.can_fork", lambda: True)


@pytest.mark.skipif(not can_fork(), reason="needs fork and two cores")
def test_an_interrupt_while_waiting_for_a_child_is_an_interrupt(forking):
    """Before: the wait's cleanup reaped the child and reported that it "ended without a result"."""
    def interrupt(signum, frame):
        raise KeyboardInterrupt

    previous = signal.signal(signal.SIGALRM, interrupt)
    try:
        call = ForkedCall(lambda: _sleep(20), what="second direct solve")
        signal.setitimer(signal.ITIMER_REAL, 0.2)  # only the parent: timers are not inherited
        with pytest.raises(KeyboardInterrupt):
            call.result()
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, previous)


@pytest.mark.skipif(not can_fork(), reason="needs fork and two cores")
def test_a_child_stopped_by_ctrl_c_is_an_interrupt(forking):
    parent = os.getpid()
    call = ForkedCall(lambda: os._exit(130) if os.getpid() != parent else None, what="second direct solve")
    with pytest.raises(KeyboardInterrupt):
        call.result()
    call = ForkedCall(lambda: os.kill(os.getpid(), signal.SIGKILL) if os.getpid() != parent else None)
    with pytest.raises(RuntimeError, match=r"killed by signal 9"):
        call.result()


def test_sys_exit_in_an_effect_file_is_an_error_not_a_silent_success(tmp_path, capsys):
    from odin_ocp.cli import main

    path = tmp_path / "quits.py"
    path.write_text("import sys\nsys.exit(0)\n")
    out = tmp_path / "o"
    assert main(["simulate", SURGE, "--effect-file", str(path), "--out", str(out)]) == 1
    assert capsys.readouterr().err == (f"odin-ocp simulate: error: {path}:2: cannot import: it calls sys.exit(0); "
                                       "an effect file only defines effects\n")
    assert not out.exists()


def test_an_ipopt_failure_after_ctrl_c_is_the_interrupt_not_a_solver_error(monkeypatch):
    """Ctrl-C in Ipopt's first iteration ends it with NonIpopt_Exception_Thrown: status 130, not 1."""
    import signal

    import odin_ocp.common.interrupts as interrupts
    from odin_ocp.common.errors import SolverError
    from odin_ocp.design.acceptance import ipopt_outcome

    failed = {"return_status": "NonIpopt_Exception_Thrown", "iter_count": 0, "success": False}
    with pytest.raises(SolverError, match="did not converge"):
        ipopt_outcome(failed, "problem 'p': Ipopt")
    with interrupts.interrupts_remembered():
        with pytest.raises(KeyboardInterrupt):
            signal.raise_signal(signal.SIGINT)  # the handler remembers it, as during a solve
        with pytest.raises(KeyboardInterrupt):
            ipopt_outcome(failed, "problem 'p': Ipopt")
