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
    """The shared data folder: ``../shared/data`` beside the clone, or ``$ODIN_OCP_SHARED_DATA``.

    Missing, it fails the test under CI (which has it) and skips it elsewhere, saying why.
    """
    import os

    path = Path(os.environ.get("ODIN_OCP_SHARED_DATA") or REPO.parent / "shared" / "data")
    if not path.is_dir():
        if os.environ.get("CI"):
            pytest.fail(f"shared data missing at {path}: CI must provide ../shared/data")
        pytest.skip(f"shared data not found at {path} (set ODIN_OCP_SHARED_DATA to its folder)")
    return path
