"""Local sensitivities of the minimum time (NLP multipliers) on the pure surge problem.

Checked two ways: against central differences of re-solved problems, and against
the exact 1-DOF optimum T*(D1, D2) (two-arc bang-bang, computed by quadrature and
a root find, independent of the direct solver) differentiated numerically.
"""

import json

import pytest

from odin_ocp.cli import main
from odin_ocp.design.direct.transcription import DirectTranscription
from odin_ocp.model.dynamics import OdinModel
from odin_ocp.design.problem import load_problem
from odin_ocp.studies.sensitivity import local_sensitivity, one_dof_min_time
from odin_ocp.model.simulate import simulate

from .conftest import PROBLEMS

PROBLEM = PROBLEMS / "surge_pure_4m.yaml"
MASS, D1, D2, LIMIT, DISTANCE = 126.55 + 70.0, 35.789, 36.836, 15.0, 4.0
CHECKED = ("drag.linear.surge", "drag.quadratic.surge", "drag.surge", "added_mass.surge")


@pytest.fixture(scope="module")
def study():
    problem = load_problem(PROBLEM)
    transcription = DirectTranscription(problem, OdinModel(problem.vehicle))
    return local_sensitivity(problem, parameters=list(CHECKED) + ["drag.linear.sway", "current.cx"],
                             transcription=transcription, check=True, check_step=1e-3)


def _exact_derivatives():
    """dT*/dp of the exact optimum by central differences of the high-accuracy T*."""
    def t_star(mass=MASS, d1=D1, d2=D2):
        return one_dof_min_time(mass, d1, d2, LIMIT, DISTANCE)[0]

    h = 1e-4
    d_d1 = (t_star(d1=D1 * (1 + h)) - t_star(d1=D1 * (1 - h))) / (2 * h * D1)
    d_d2 = (t_star(d2=D2 * (1 + h)) - t_star(d2=D2 * (1 - h))) / (2 * h * D2)
    d_mass = (t_star(mass=MASS * (1 + h)) - t_star(mass=MASS * (1 - h))) / (2 * h * MASS)
    return {"drag.linear.surge": d_d1, "drag.quadratic.surge": d_d2,
            # The factor scales both coefficients: chain rule.
            "drag.surge": D1 * d_d1 + D2 * d_d2, "added_mass.surge": d_mass}


@pytest.mark.parametrize("name", CHECKED)
def test_multiplier_sensitivity_matches_resolved_central_difference(study, name):
    j = study.parameters.index(name)
    assert study.finite_difference[j] != 0
    assert study.d_final_time[j] == pytest.approx(study.finite_difference[j], rel=1e-2)
    # In fact they agree far better than the 1 % asked for.
    assert study.d_final_time[j] == pytest.approx(study.finite_difference[j], rel=1e-5)


@pytest.mark.parametrize("name", CHECKED)
def test_multiplier_sensitivity_matches_exact_optimum(study, name):
    exact = _exact_derivatives()[name]
    j = study.parameters.index(name)
    # N = 100 places the switch within half an interval: about 0.9 % on the derivative.
    assert study.d_final_time[j] == pytest.approx(exact, rel=1e-2)


def test_exact_optimum_and_signs(study):
    assert study.final_time == pytest.approx(17.957813, rel=2e-4)
    d = dict(zip(study.parameters, study.d_final_time))
    assert d["drag.linear.surge"] > 0 and d["drag.quadratic.surge"] > 0   # more drag, slower
    assert abs(d["drag.linear.sway"]) < 1e-12                            # pure surge: sway plays no role
    assert d["current.cx"] < 0                                           # a following current helps
    assert study.order()[0] == study.parameters.index("drag.surge")      # most influential first


def test_final_state_derivative_of_nominal_schedule(study):
    """d x_final / d drag.surge of the nominal schedule against central differences of the simulator."""
    assert study.schedule_source == "switching"      # two arcs: bang-bang
    schedule = study.schedule
    assert len(schedule.arcs) == 2
    j = study.parameters.index("drag.surge")
    h = 1e-4
    model = OdinModel()
    finals = [simulate(model, schedule, p=model.parameters({"drag.surge": 1 + s}),
                       dt=schedule.total_duration).final_state[0] for s in (h, -h)]
    assert study.final_state.jacobian[0, j] == pytest.approx((finals[0] - finals[1]) / (2 * h), rel=1e-4)
    # More drag: the nominal schedule falls short of the target.
    assert study.final_state.jacobian[0, j] < -1.0


def test_local_json_report_is_spec_section_10(tmp_path, capsys):
    assert main(["sensitivity", str(PROBLEM), "--local", "--json", "--out", str(tmp_path / "s"),
                 "--no-figures"]) == 0
    report = json.loads(capsys.readouterr().out)
    assert set(report) == {"final_time", "d_final_time", "schedule"}
    for dof in ("surge", "sway", "heave", "roll", "pitch", "yaw"):
        assert f"drag.linear.{dof}" in report["d_final_time"]
        assert f"drag.quadratic.{dof}" in report["d_final_time"]
    # The exact optimum's derivative (independent of the NLP), within the N = 100 discretisation.
    assert report["d_final_time"]["drag.linear.surge"] == pytest.approx(
        _exact_derivatives()["drag.linear.surge"], rel=1e-2)
    assert (tmp_path / "s" / "sensitivity.json").exists()


def test_local_table_and_tornado(tmp_path, capsys):
    assert main(["sensitivity", str(PROBLEM), "--local", "--param", "current.cx",
                 "--out", str(tmp_path / "t")]) == 0
    out = capsys.readouterr().out
    first_row = out.splitlines()[2]
    assert first_row.startswith("current.cx") or first_row.startswith("drag.surge")
    assert (tmp_path / "t" / "tornado.png").stat().st_size > 5000


def test_unknown_parameter_exits_1(capsys):
    assert main(["sensitivity", str(PROBLEM), "--local", "--param", "drag.surg"]) == 1
    assert "unknown parameter 'drag.surg'" in capsys.readouterr().err


@pytest.mark.slow
def test_six_dof_multipliers_match_large_step_central_difference():
    """surge_6dof_4m (all eight thrusters): its neighbouring local optima make small-step
    differences noise, so the check uses a 1 % step (about a minute on this machine).

    Measured at the optimum 10.460450 s: dT*/d drag.surge 1.8941 against 1.8822, 1.8801 and
    1.8797 for steps of 0.5, 1 and 2 %; dT*/d drag.pitch 0.3730 against 0.3541, 0.3634 and
    0.3684. The pitch difference moves with the step by 4 %, so it is held to 3 %."""
    problem = load_problem(PROBLEMS / "surge_6dof_4m.yaml")
    study = local_sensitivity(problem, parameters=["drag.surge", "drag.pitch"], use_switching=False,
                              check=True, check_step=1e-2)
    assert study.final_time == pytest.approx(10.46, abs=0.02)
    for j, (name, tolerance) in enumerate(zip(study.parameters, (1e-2, 3e-2))):
        assert study.d_final_time[j] == pytest.approx(study.finite_difference[j], rel=tolerance), name


def test_csv_holds_plain_numbers_that_match_the_exact_optimum(study):
    """Other tools read sensitivity.csv: every cell a number; dT*/dp as the exact optimum says."""
    import csv
    import io

    rows = list(csv.DictReader(io.StringIO(study.to_csv())))
    assert [r["parameter"] for r in rows] == [study.parameters[i] for i in study.order()]
    by_name = {r["parameter"]: {k: float(v) for k, v in r.items() if k != "parameter"} for r in rows}
    for name, exact in _exact_derivatives().items():
        assert by_name[name]["d_final_time"] == pytest.approx(exact, rel=1e-2)
        assert by_name[name]["finite_difference"] == pytest.approx(exact, rel=1e-2)
