"""Two commands into one ``--out`` at once: the second is refused in one line (issue 22 item 13).

The lock is held from this test process (a plain ``fcntl.flock`` on the documented lock
file, as another odin-ocp process would hold it); the command runs in a second process.
Nothing here depends on timing: the holder keeps the lock until the command has finished.
"""

from __future__ import annotations

import fcntl
import os
import subprocess
import sys
import threading
from pathlib import Path

import pytest

from odin_ocp.cli import main
from odin_ocp.common import locks
from odin_ocp.common.errors import OutputError
from odin_ocp.common.locks import lock_path, output_lock

SRC = Path(__file__).resolve().parents[1] / "src"


def _odin(*args: str, cwd: Path) -> subprocess.CompletedProcess:
    env = {**os.environ, "PYTHONPATH": str(SRC)}
    code = "import sys; from odin_ocp.cli import main; sys.exit(main())"
    return subprocess.run([sys.executable, "-c", code, *args], cwd=cwd, env=env, capture_output=True,
                          text=True, timeout=300)


def _hold(path: Path) -> int:
    path.parent.mkdir(parents=True, exist_ok=True)
    descriptor = os.open(path, os.O_RDWR | os.O_CREAT, 0o666)
    fcntl.flock(descriptor, fcntl.LOCK_EX | fcntl.LOCK_NB)
    return descriptor


def test_lock_file_sits_beside_the_output_directory(tmp_path):
    assert lock_path(tmp_path / "results" / "run") == tmp_path / "results" / ".run.odin-ocp.lock"


def test_second_command_into_a_locked_directory_is_refused_and_writes_nothing(tmp_path):
    out = tmp_path / "shared"
    held = _hold(lock_path(out))
    try:
        blocked = _odin("examples", str(out), cwd=tmp_path)
    finally:
        os.close(held)
    assert blocked.returncode == 1
    lines = blocked.stderr.strip().splitlines()
    assert len(lines) == 1
    assert f"{out}: another odin-ocp command is writing it" in lines[0]
    assert not out.exists() and "wrote" not in blocked.stdout
    # Once the first command is done the same command goes through, and takes its lock file away.
    done = _odin("examples", str(out), cwd=tmp_path)
    assert done.returncode == 0, done.stderr
    assert (out / "surge_pure_4m.yaml").is_file()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["shared"]


def test_a_locked_existing_directory_keeps_its_files(tmp_path):
    out = tmp_path / "shared"
    assert main(["examples", str(out)]) == 0
    (out / "surge_pure_4m.yaml").write_text("kind: problem  # a user's edit\n")
    before = {p.name: p.read_bytes() for p in out.iterdir()}
    held = _hold(lock_path(out))
    try:
        blocked = _odin("examples", str(out), cwd=tmp_path)
    finally:
        os.close(held)
    assert blocked.returncode == 1 and "another odin-ocp command is writing it" in blocked.stderr
    assert {p.name: p.read_bytes() for p in out.iterdir()} == before


def test_lock_files_never_count_as_a_users_file(tmp_path, monkeypatch):
    """A lock left by a killed command (no process holds it) beside or inside a directory."""
    out = tmp_path / "shared"
    assert main(["examples", str(out)]) == 0
    (out / ".inner.odin-ocp.lock").write_text("")     # a killed `--out shared/inner`
    lock_path(out).write_text("")                      # a killed `--out shared`
    assert main(["examples", str(out)]) == 0
    assert (out / ".inner.odin-ocp.lock").exists()     # another directory's: left alone


def test_a_waiting_command_gets_the_lock_when_the_holder_finishes(tmp_path):
    out = tmp_path / "shared"
    path = lock_path(out)
    held = _hold(path)
    released = threading.Event()

    def finish():
        # As output_lock's holder does: remove the file, then unlock.
        path.unlink()
        os.close(held)
        released.set()

    timer = threading.Timer(0.2, finish)
    timer.start()
    try:
        with output_lock(out, wait=120):
            assert released.is_set()
            assert path.exists()   # a fresh lock file, held by this block
    finally:
        timer.join()
    assert not path.exists()


def test_the_refusal_names_the_directory(tmp_path, monkeypatch):
    monkeypatch.setattr(locks, "LOCK_WAIT", 0.0)
    out = tmp_path / "a" / "b"
    held = _hold(lock_path(out))
    try:
        with pytest.raises(OutputError, match=r"b: another odin-ocp command is writing it \(waited 0 s\)"):
            with output_lock(out):
                pass
    finally:
        os.close(held)


def test_a_command_takes_its_own_lock_again_without_waiting(tmp_path):
    out = tmp_path / "new" / "deeper"
    with output_lock(out, wait=0):
        with output_lock(out, wait=0):
            pass
        assert lock_path(out).exists()
    # The directories made only for the lock file are gone with it.
    assert not (tmp_path / "new").exists()
