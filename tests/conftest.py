"""Shared fixtures: the shipped vehicle and its model, built once per session."""

from pathlib import Path

import numpy as np
import pytest
from tqdm import tqdm

from odin_ocp.model.dynamics import OdinModel
from odin_ocp.model.vehicle import load_vehicle

# tqdm's monitor thread would otherwise outlive the first progress bar of the session and
# keep odin_ocp.common.forked from forking (it never forks a threaded process), so that the
# fork tests would skip in the full suite.
tqdm.monitor_interval = 0

REPO = Path(__file__).resolve().parents[1]
PROBLEMS = REPO / "problems"


@pytest.fixture(scope="session")
def vehicle():
    return load_vehicle()


@pytest.fixture(scope="session")
def model(vehicle):
    return OdinModel(vehicle)


@pytest.fixture(scope="session")
def bluerov():
    """The 2016 BlueROV of problems/bluerov_2016.yaml (six thrusters)."""
    return load_vehicle(PROBLEMS / "bluerov_2016.yaml")


@pytest.fixture(scope="session")
def hold_force(vehicle):
    return vehicle.hold_force


def wrench(**components):
    """A body wrench vector from named components (others zero)."""
    names = ("F1", "F2", "F3", "tau1", "tau2", "tau3")
    unknown = set(components) - set(names)
    assert not unknown, unknown
    return np.array([components.get(n, 0.0) for n in names], float)


@pytest.fixture(scope="session")
def shared_data():
    """The shared data directory (``<clone>/../shared/data``, or ``$ODIN_OCP_SHARED_DATA``):
    missing, a test fails in CI (``CI`` set) and skips elsewhere."""
    import os

    root = Path(os.environ.get("ODIN_OCP_SHARED_DATA") or REPO.parent / "shared" / "data")
    if not root.is_dir():
        if os.environ.get("CI"):
            pytest.fail(f"shared data directory {root} is missing (CI is set)")
        pytest.skip(f"shared data directory {root} is missing (set ODIN_OCP_SHARED_DATA)")
    return root


#: The channels of a logged-style synthetic run: rates at 200 Hz, attitude and depth at 10 Hz.
RATE_RUN_CHANNELS = ("p", "q", "r", "phi", "theta", "psi", "z")


def hidden_truth_runs(schedule: dict, vehicle, hidden: dict, directory: Path, name: str, seeds=(1, 2)):
    """Runs of ``schedule`` (a schedule document) flown by ``vehicle`` with the ``hidden`` parameter
    values, one per seed, rates at 200 Hz; returns (runs, paths of their run files ``NAME_SEED.csv``)."""
    from odin_ocp.model.schedule import schedule_from_dict
    from odin_ocp.validation.fitting.effect_fitter import with_parameters
    from odin_ocp.validation.runs.run_file import write_run
    from odin_ocp.validation.runs.synthetic import synthesize

    truth = with_parameters(vehicle, hidden)
    runs, paths = [], []
    for seed in seeds:
        run, _ = synthesize(schedule_from_dict(schedule), truth, seed=seed, name=f"{name}_{seed}",
                            channels=list(RATE_RUN_CHANNELS), rates={"p": 200, "q": 200, "r": 200})
        runs.append(run)
        paths.append(write_run(run, directory / f"{name}_{seed}.csv"))
    return runs, paths
