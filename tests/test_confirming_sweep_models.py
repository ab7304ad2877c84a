"""The confirming sweep of issue 27, beyond import: run files, compare, fit, sensor checks, solve.
Each input here was silently wrong, misleading or slow before its fix."""

from __future__ import annotations

import pytest

from odin_ocp.cli import main
from odin_ocp.common.errors import LogFileError, OdinError, ProblemFileError, RunFileError, SizeError
from odin_ocp.design.problem import load_problem
from odin_ocp.validation.comparison.sensor_checks import check_sensors
from odin_ocp.validation.runs.run_file import read_run

from .conftest import PROBLEMS


def _table(path):
    lines = path.read_text().splitlines()
    k = next(i for i, line in enumerate(lines) if not line.startswith("#"))
    return lines[:k], lines[k].split(","), [row.split(",") for row in lines[k + 1:]]


def _write(path, meta, header, rows):
    path.write_text("\n".join([*meta, ",".join(header), *(",".join(r) for r in rows)]) + "\n")
    return path


@pytest.fixture(scope="module")
def surge_run(tmp_path_factory):
    """A synthetic ODIN surge run with 40 % more surge drag (odin-ocp synth, seed 0)."""
    out = tmp_path_factory.mktemp("surge")
    assert main(["synth", str(PROBLEMS / "surge_15N.yaml"), "--effect", "drag:surge=1.4", "--out",
                 str(out / "surge")]) == 0
    return out / "surge" / "run.csv"


# ---------------------------------------------------------------- a commanded wrench without its torques
def test_a_run_commanded_by_a_wrench_without_its_torques_is_refused(tmp_path):
    meta = ["# name: w", "# command: wrench"]
    header = ["t", "z", "F1", "F2", "F3"]
    rows = [[f"{0.1 * k:.1f}", "1.5", "1", "0", "0"] for k in range(10)]
    # Before: read, and simulated with tau1..tau3 = 0 where the vehicle's controller commanded torques.
    with pytest.raises(RunFileError, match=r"line 3: '# command: wrench' needs all of F1\.\.tau3, and column "
                                           r"'tau1' is missing"):
        read_run(_write(tmp_path / "w.csv", meta, header, rows))
    rows = [r + ["0", "0", "0"] for r in rows]
    run = read_run(_write(tmp_path / "w6.csv", meta, header + ["tau1", "tau2", "tau3"], rows))
    assert run.commanded_by_wrench and run.wrench.shape == (10, 6)


# ---------------------------------------------------------------- compare warns of impossible inputs
def test_compare_warns_of_thrusts_beyond_the_vehicles_limits(surge_run, tmp_path, capsys):
    meta, header, rows = _table(surge_run)
    rows[50][header.index("thrust_1")] = "1e5"
    run = _write(tmp_path / "run.csv", meta, header, rows)
    # Before: compared without a word (fit and diagnose warned of the same run).
    assert main(["compare", str(run), "--no-figures", "--no-signatures", "--out", str(tmp_path / "c")]) == 0
    err = capsys.readouterr().err
    assert ("warning: run 'surge' commands thruster 1 up to 1e+05 N, beyond its 12 N forward limit "
            "(1 of 301 samples)") in err


# ---------------------------------------------------------------- a run given twice is fitted once
def test_fit_uses_a_run_given_twice_once(surge_run, tmp_path, capsys):
    # Before: "fitting drag to 2 run(s)", the run's noise counted twice and its free run listed twice.
    assert main(["fit", str(surge_run), str(surge_run), "--effect", "drag", "--out", str(tmp_path / "f")]) == 0
    captured = capsys.readouterr()
    assert "warning: run 'surge' holds the same samples as run 'surge': used once" in captured.err
    assert "fitting drag to 1 run(s)" in captured.err


# ---------------------------------------------------------------- t in ms
def test_a_run_whose_time_is_in_ms_is_said_to_be(surge_run, tmp_path):
    meta, header, rows = _table(surge_run)
    for row in rows:
        row[0] = repr(float(row[0]) * 1000)
    run = read_run(_write(tmp_path / "ms.csv", meta, header, rows))
    from odin_ocp.validation.runs.checks import run_segments

    # Before: "no part between its pauses holds 5 samples", and no word of the unit.
    with pytest.raises(OdinError, match=r"no part between its pauses holds 5 samples \(its samples lie a median "
                                        r"100 s apart, more than the 10 s a run may pause: is t in s \(not ms\)\?\)"):
        run_segments(run)


# ---------------------------------------------------------------- the gyro checked on a real run
def test_a_gyro_unit_or_sign_mistake_is_found_where_the_fused_attitude_drifts_of_its_own(shared_data, tmp_path):
    pytest.importorskip("rosbags")
    from odin_ocp.validation.runs.logs import import_log

    bag = shared_data / "bluerov-2016" / "yaw_2_2016-04-18-13-46-47.bag"
    imported = import_log([bag], PROBLEMS / "bluerov_2016_map.yaml").write(tmp_path / "yaw_2.csv")
    meta, header, rows = _table(imported)
    for channel, change in (("r", lambda v: v / 57.29578), ("p", lambda v: -v)):
        j = header.index(channel)
        changed = [list(row) for row in rows]
        for row in changed:
            row[j] = repr(change(float(row[j]))) if row[j] else ""
        checks = check_sensors(read_run(_write(tmp_path / f"{channel}.csv", meta, header, changed)))
        attitude = next(c for c in checks.checks if c.check == "attitude vs rates")
        # Before: "phi, theta, psi: the fused attitude drifts ...; the gyro's rates are trusted", the
        # good channels blamed (yaw_2's attitude drifts 2.9, 1.4, 1.0 deg per 2 s of its own).
        assert attitude.extra["rate_mistake"]["channel"] == channel
        assert attitude.distrusted[0] == channel
        assert attitude.words.startswith(f"{channel}: the gyro's rate disagrees with the fused attitude")
        assert "phi, theta, psi, which drift 2.9, 1.4, 1.0 deg per window of their own" in attitude.words
    untouched = check_sensors(read_run(imported))
    assert "rate_mistake" not in next(c for c in untouched.checks if c.check == "attitude vs rates").extra


# ---------------------------------------------------------------- a solve that would never end
def test_a_transcription_beyond_its_limit_is_refused_at_once(tmp_path, capsys):
    # Before: --intervals 1000000000 ran past any timeout building its NLP.
    assert main(["solve", str(PROBLEMS / "heave_pure_2p3m.yaml"), "--intervals", "1000000000"]) == 2
    assert ("argument --intervals: must be an integer from 2 to 10,000 (a solve of more intervals takes hours), "
            "got 1,000,000,000") in capsys.readouterr().err
    text = (PROBLEMS / "heave_pure_2p3m.yaml").read_text().replace("intervals: 100, substeps: 1",
                                                                    "intervals: 5000, substeps: 4")
    (tmp_path / "p.yaml").write_text(text)
    with pytest.raises(ProblemFileError, match=r"p\.yaml: field 'transcription': 5000 intervals of 4 substep\(s\) "
                                               r"make 20,000 RK4 steps, more than the 10,000 a solve takes"):
        load_problem(tmp_path / "p.yaml")
    with pytest.raises(SizeError, match=r"problem 'heave_pure_2p3m': 10,000 intervals of 2 substep\(s\)"):
        load_problem(PROBLEMS / "heave_pure_2p3m.yaml").with_intervals(10_000, 2)


# ---------------------------------------------------------------- the verdict's words
def test_an_rmse_equal_as_printed_stays_rather_than_rising():
    from odin_ocp.validation.diagnosis.verdict import _moves

    shown = lambda v: f"{v:.2f} deg/s"  # noqa: E731
    # Before: "the q RMSE rises from 24.78 deg/s to 24.78 deg/s" (24.778 -> 24.780).
    assert _moves("the q RMSE", 24.778, 24.780, shown) == "the q RMSE stays at 24.78 deg/s"
    assert _moves("the q RMSE", 24.778, 21.129, shown) == "the q RMSE falls from 24.78 deg/s to 21.13 deg/s"


# ---------------------------------------------------------------- a dataflash log cut in a header
def test_a_dataflash_log_cut_inside_a_record_header_is_truncated(shared_data, tmp_path):
    pytest.importorskip("pymavlink")
    from odin_ocp.validation.runs.logs import import_log

    data = (shared_data / "ardusub-logs" / "small.BIN").read_bytes()
    cut = data.rfind(b"\xa3\x95") + 1  # the file ends one byte into its last record's header
    (tmp_path / "cut.BIN").write_bytes(data[:cut])
    # Before: imported without a word (the byte was taken as padding).
    with pytest.raises(LogFileError, match=rf"cut\.BIN: truncated: the last record \(header at byte {cut - 1}\) "
                                           r"stops after 1 of its 3 bytes \(--allow-truncated"):
        import_log([tmp_path / "cut.BIN"])
    run = import_log([tmp_path / "cut.BIN"], allow_truncated=True)
    assert run.metadata["truncated"] == f"the last record (header at byte {cut - 1}) was cut off and is left out"


# ---------------------------------------------------------------- an effect refined by default
def test_a_diagnosis_names_the_asked_effect_not_one_refined_by_default(shared_data, tmp_path):
    pytest.importorskip("rosbags")
    from odin_ocp.model.vehicle import load_vehicle
    from odin_ocp.validation.diagnosis.diagnose import diagnose
    from odin_ocp.validation.runs.logs import import_log

    bag = shared_data / "bluerov-2016" / "yaw_2_2016-04-18-13-46-47.bag"
    imported = import_log([bag], PROBLEMS / "bluerov_2016_map.yaml").write(tmp_path / "yaw_2.csv")
    meta, header, rows = _table(imported)
    tiny = read_run(_write(tmp_path / "tiny.csv", meta, header, rows[1000:1012]))  # 12 rows, 47 ms
    # Before: "effect 'reverse_gain' cannot be identified" (refined by default, never asked for).
    with pytest.raises(OdinError, match=r"effect 'yaw_moment' cannot be identified from run\(s\) 'yaw_2[^']*': the "
                                        r"measured channels fix yaw_moment\.n only to"):
        diagnose([tiny], load_vehicle(PROBLEMS / "bluerov_2016.yaml"), effects=["yaw_moment"])
