"""``odin-ocp fit``: fitted effects written into a vehicle file other commands accept."""

from __future__ import annotations

import pytest

from odin_ocp.cli import main
from odin_ocp.validation.runs.run_file import write_run
from odin_ocp.validation.runs.synthetic import synthesize
from odin_ocp.model.vehicle import load_vehicle


@pytest.fixture(scope="module")
def current_and_drag_run(tmp_path_factory):
    directory = tmp_path_factory.mktemp("fit")
    effects = {"current": {"cx": 0.015, "cy": 0.025}, "drag": {"surge": 1.3, "sway": 1.3}}
    run, _ = synthesize("problems/rectangle_adhoc.yaml", effects=effects, seed=31, name="pool_run")
    return write_run(run, directory / "pool_run.csv"), directory


def test_fit_writes_a_vehicle_with_the_effects(current_and_drag_run, capsys):
    run_path, directory = current_and_drag_run
    out = directory / "fitted" / "fitted_vehicle.yaml"
    assert main(["fit", str(run_path), "--effect", "current", "--effect", "drag", "--out", str(out.parent)]) == 0
    printed = capsys.readouterr().out
    assert "water current" in printed and f"wrote {out}" in printed
    vehicle = load_vehicle(out)
    assert vehicle.effects["current"]["cx"] == pytest.approx(0.015, abs=0.005)
    assert vehicle.effects["current"]["cy"] == pytest.approx(0.025, abs=0.005)
    assert vehicle.effects["drag"]["surge"] == pytest.approx(1.3, rel=0.1)
    assert vehicle.effects["drag"]["sway"] == pytest.approx(1.3, rel=0.1)
    fitted = vehicle.document["fitted"][-1]
    assert set(fitted["values"]) == {"current.cx", "current.cy", "drag.surge", "drag.sway"}
    assert all(v > 0 for v in fitted["stderr"].values())
    assert fitted["runs"] == ["pool_run"]

    # The fitted vehicle explains the run: a diagnosis with it selects nothing.
    assert main(["diagnose", str(run_path), "--vehicle", str(out), "--effects", "current,drag,buoyancy",
                 "--no-figures", "--out", str(directory / "diag")]) == 0
    assert "nothing selected" in capsys.readouterr().out
    # And the simulator takes it too.
    assert main(["simulate", "problems/surge_15N.yaml", "--vehicle", str(out), "--no-figures",
                 "--out", str(directory / "sim")]) == 0


def test_fit_unknown_effect_is_a_one_line_error(current_and_drag_run, capsys):
    run_path, directory = current_and_drag_run
    code = main(["fit", str(run_path), "--effect", "wind", "--out", str(directory / "x")])
    assert code == 1
    err = capsys.readouterr().err
    assert "unknown effect 'wind'" in err and len(err.strip().splitlines()) == 1
    assert not (directory / "x").exists()


def test_fit_unidentifiable_effect_is_refused(tmp_path, capsys):
    run, _ = synthesize("problems/heave_30N.yaml", effects={"thruster_lag": {"tau": 0.4}}, seed=32, name="heave_run")
    path = write_run(run, tmp_path / "heave_run.csv")
    code = main(["fit", str(path), "--effect", "thruster_lag", "--out", str(tmp_path / "v")])
    # Heave steps excite the vertical thrusters: a lag is identifiable; a yaw moment with psi removed is not.
    assert code == 0
    run.measured.pop("psi")
    path = write_run(run, tmp_path / "no_psi.csv")
    code = main(["fit", str(path), "--effect", "yaw_moment", "--out", str(tmp_path / "w")])
    assert code == 1
    assert "cannot be identified" in capsys.readouterr().err
    assert not (tmp_path / "w").exists()
