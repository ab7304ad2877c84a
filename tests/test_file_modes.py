"""Results honour the umask like any other tool (issue 22, item 9): a colleague can read export.csv.

The staging files and directories stay private (0600, 0700) while they are written; the
results get 0666 and 0777 less the umask when they are renamed into place.
"""

import os
import stat

import pytest

from odin_ocp.cli import main
from odin_ocp.common.fileio import atomic_path, staged_directory

from .conftest import PROBLEMS

SURGE = str(PROBLEMS / "surge_15N.yaml")


@pytest.fixture
def umask():
    previous = os.umask(0o022)
    os.umask(previous)

    def set_umask(mask):
        os.umask(mask)

    yield set_umask
    os.umask(previous)


def _mode(path):
    return stat.S_IMODE(path.stat().st_mode)


@pytest.mark.parametrize("mask, file_mode, directory_mode", [(0o022, 0o644, 0o755), (0o077, 0o600, 0o700),
                                                              (0o002, 0o664, 0o775)],
                         ids=["umask-022", "umask-077", "umask-002"])
def test_command_results_follow_the_umask(tmp_path, capsys, umask, mask, file_mode, directory_mode):
    umask(mask)
    out = tmp_path / "surge"
    assert main(["export", SURGE, "--out", str(out)]) == 0  # a new directory: the stage renamed
    assert main(["synth", SURGE, "--noise", "none", "--out", str(tmp_path / "run")]) == 0
    assert main(["simulate", SURGE, "--no-figures", "--out", str(out)]) == 0  # merged into it
    assert _mode(out) == directory_mode and _mode(tmp_path / "run") == directory_mode
    for path in (out / "export.csv", out / "trajectory.csv", tmp_path / "run" / "run.csv",
                 tmp_path / "run" / "run.truth.yaml"):
        assert _mode(path) == file_mode, path


def test_staged_files_stay_private_until_renamed(tmp_path, umask):
    umask(0o022)
    with atomic_path(tmp_path / "a.csv") as tmp:
        tmp.write_text("x")
        assert _mode(tmp) == 0o600
    assert _mode(tmp_path / "a.csv") == 0o644
    with staged_directory(tmp_path / "new", ["b.csv"]) as stage:
        assert _mode(stage) == 0o700
        (stage / "b.csv").write_text("y")
    assert _mode(tmp_path / "new") == 0o755 and _mode(tmp_path / "new" / "b.csv") == 0o644
