"""Run files (docs/spec.md section 5): reading, writing, bad input, and the round trip."""

import tempfile
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

from odin_ocp.common.errors import RunFileError
from odin_ocp.validation.runs.run_file import MEASURED_CHANNELS, POSE_CHANNELS, Run, read_run, write_run

GOOD = """# name: pool_run_3
# date: 2007-03-02
# note: video at 2 Hz
t,x,y,z,phi,theta,psi [deg],thrust_1,thrust_2,thrust_3,thrust_4,thrust_5,thrust_6,thrust_7,thrust_8,F1,F3,comment
0.0,0.10,0.20,1.50,0.1,-0.2,5.0,1,2,3,4,-1.6,-1.6,-1.6,-1.6,13,6.5445,start
0.1,,,1.51,0.2,-0.1,5.1,,,,,,,,,,,
0.2,,,1.52,0.3,0.0,5.2,2,2,2,2,-1.7,-1.7,-1.7,-1.7,,,
0.5,0.15,0.25,1.53,0.4,0.1,5.3,,,,,,,,,0,,end
"""


def write(tmp_path, text, name="run.csv"):
    path = tmp_path / name
    path.write_text(text)
    return path


def test_reads_metadata_blanks_and_held_inputs(tmp_path):
    run = read_run(write(tmp_path, GOOD))
    assert run.name == "pool_run_3"
    assert run.metadata == {"date": "2007-03-02", "note": "video at 2 Hz"}
    np.testing.assert_array_equal(run.time, [0.0, 0.1, 0.2, 0.5])
    # Video x at a lower rate: blank cells are missing samples, not zeros.
    assert np.isnan(run.measured["x"][1]) and np.isnan(run.measured["x"][2])
    assert run.measured["x"][3] == 0.15
    # Angles in degrees in the file, radians in the run.
    assert run.measured["psi"][0] == pytest.approx(np.radians(5.0), abs=1e-15)
    # Inputs hold their value until the next sample.
    np.testing.assert_array_equal(run.thrusts[:, 0], [1, 1, 2, 2])
    np.testing.assert_array_equal(run.thrusts[:, 7], [-1.6, -1.6, -1.7, -1.7])
    # A wrench family may name only some components; the others are zero.
    np.testing.assert_array_equal(run.wrench[:, 0], [13, 13, 13, 0])
    np.testing.assert_array_equal(run.wrench[:, 2], [6.5445] * 4)
    np.testing.assert_array_equal(run.wrench[:, 5], [0] * 4)
    assert run.volts is None
    # Unknown columns are kept, and ignored.
    assert list(run.extra) == ["comment"] and run.extra["comment"][0] == "start"
    assert run.channels == POSE_CHANNELS


def test_header_units_are_converted(tmp_path):
    text = "t (s),x [cm],psi [rad],volt_1,volt_2,volt_3,volt_4,volt_5,volt_6,volt_7,volt_8\n" \
           "0,150,0.5,0,0,0,0,0,0,0,0\n1,160,0.6,1,1,1,1,1,1,1,1\n2,170,0.7,1,1,1,1,1,1,1,1\n"
    run = read_run(write(tmp_path, text))
    np.testing.assert_allclose(run.measured["x"], [1.5, 1.6, 1.7])
    np.testing.assert_allclose(run.measured["psi"], [0.5, 0.6, 0.7], rtol=1e-14)
    np.testing.assert_array_equal(run.volts[1], np.ones(8))


HEADER = "t,x,z,psi,F1,F2,F3,tau1,tau2,tau3"
BAD = [
    ("missing_t", "x,z,F1\n0,1,2\n", r"run\.csv: line 1: column 't' \(time, s\) is missing"),
    ("time_not_increasing", f"{HEADER}\n0,0,0,0,1,0,0,0,0,0\n1,0,0,0,1,0,0,0,0,0\n1,0,0,0,1,0,0,0,0,0\n",
     r"run\.csv: line 4, column 1 \('t'\): time 1 s does not increase"),
    ("time_decreasing", f"# a: b\n{HEADER}\n0,0,0,0,1,0,0,0,0,0\n-1,0,0,0,1,0,0,0,0,0\n",
     r"run\.csv: line 4, column 1 \('t'\): time -1 s does not increase"),
    ("blank_time", f"{HEADER}\n0,0,0,0,1,0,0,0,0,0\n,0,0,0,1,0,0,0,0,0\n",
     r"line 3, column 1 \('t'\): time is blank"),
    ("no_state", "t,F1,F3\n0,1,6.5\n", r"line 1: no measured state column"),
    ("no_state_only_voltage", "t,voltage,pwm_1\n0,16,1500\n", r"line 1: no measured state column"),
    ("no_input_rates_only", "t,p,q,r,voltage\n0,1,2,3,16\n", r"line 1: no input columns"),
    ("no_input", "t,x,z\n0,1,2\n", r"line 1: no input columns"),
    ("non_numeric", f"{HEADER}\n0,0,0,0,1,0,0,0,0,0\n1,0,abc,0,1,0,0,0,0,0\n",
     r"line 3, column 3 \('z'\): not a number \('abc'\)"),
    ("unknown_unit", "t,x [furlong],F1\n0,1,2\n", r"line 1, column 2 \('x'\): unknown unit 'furlong'"),
    ("angle_in_metres", "t,psi (m),F1\n0,1,2\n", r"line 1, column 2 \('psi'\): unknown unit 'm'"),
    ("thruster_gap", "t,x,thrust_1,thrust_3\n0,1,2,3\n",
     r"line 1: thruster columns thrust_1..thrust_3 have a gap: column 'thrust_2' is missing "
     r"\(found thrust_1, thrust_3\)"),
    ("families_disagree", "t,p,thrust_1,thrust_2,pwm_1\n0,1,2,3,1500\n",
     r"line 1: input families name different numbers of thrusters \(thrust_1..thrust_2, pwm_1..pwm_1\)"),
    ("pwm_not_a_pulse", "t,r,pwm_1\n0,1,1500\n1,1,0\n2,1,1500\n",
     r"line 3, column 3 \('pwm_1'\): 0 us is not a servo pulse width"),
    ("empty_state", "t,x,F1\n0,,1\n1,,1\n", r"line 1: the measured state columns hold no samples"),
    ("no_rows", f"{HEADER}\n", r"line 1: no samples after the header"),
    ("short_row", f"{HEADER}\n0,0,0,0,1,0,0,0,0,0\n1,0,0\n2,0,0,0,1,0,0,0,0,0\n",
     r"run\.csv: line 3: 3 cells, the header names 10 columns \(a row cut short, or cells lost\)"),
    ("cut_in_a_row", f"{HEADER}\n0,0,0,0,1,0,0,0,0,0\n1,0.2,-40.",
     r"run\.csv: line 3: 3 cells, the header names 10 columns"),
]


@pytest.mark.parametrize("text, message", [b[1:] for b in BAD], ids=[b[0] for b in BAD])
def test_bad_run_files_name_file_line_and_column(tmp_path, text, message):
    with pytest.raises(RunFileError, match=message):
        read_run(write(tmp_path, text))


def test_missing_file_is_a_run_file_error(tmp_path):
    with pytest.raises(RunFileError, match=r"nope\.csv: cannot read run file"):
        read_run(tmp_path / "nope.csv")


# ------------------------------------------------------------------ round trip
finite = st.floats(min_value=-1e6, max_value=1e6, allow_nan=False, allow_infinity=False)
text = st.from_regex(r"[A-Za-z0-9_.,;()=+-]{1,12}( [A-Za-z0-9_.]{1,8}){0,3}", fullmatch=True)


@st.composite
def runs(draw):
    n = draw(st.integers(min_value=3, max_value=25))
    steps = draw(st.lists(st.floats(min_value=1e-3, max_value=10.0), min_size=n, max_size=n))
    time = np.round(draw(st.floats(min_value=-100, max_value=100)) + np.cumsum(steps), 6)
    time = np.unique(time)
    assume(len(time) >= 3)
    n = len(time)
    channels = draw(st.lists(st.sampled_from(MEASURED_CHANNELS), min_size=1, max_size=12, unique=True))
    measured = {}
    for channel in channels:
        plausible = {"x": 1e5, "y": 1e5, "z": 1e5, "u": 99.0, "v": 99.0, "w": 99.0}.get(channel, 359.0)
        values = np.array(draw(st.lists(st.floats(-plausible, plausible), min_size=n, max_size=n)))
        blanks = np.array(draw(st.lists(st.booleans(), min_size=n, max_size=n)))
        blanks[draw(st.integers(0, n - 1))] = False  # at least one sample
        values[blanks] = np.nan
        if channel in ("phi", "theta", "psi", "p", "q", "r"):
            values = np.radians(values)
        measured[channel] = values
    families = draw(st.lists(st.sampled_from(["thrusts", "volts", "pwm", "wrench"]), min_size=1, max_size=4,
                             unique=True))
    k = draw(st.integers(min_value=1, max_value=10))  # thrusters
    pulse = st.floats(min_value=500.0, max_value=2500.0)
    inputs = {f: np.array(draw(st.lists(st.lists(pulse if f == "pwm" else finite, min_size=k if f != "wrench" else 6,
                                                  max_size=k if f != "wrench" else 6),
                                         min_size=n, max_size=n))) for f in families}
    metadata = draw(st.dictionaries(st.from_regex(r"[a-z][a-z0-9_]{0,10}", fullmatch=True).filter(
        lambda k: k != "name"), text, max_size=4))
    extra = {}
    if draw(st.booleans()):
        extra["extra_temperature"] = np.array(draw(st.lists(finite, min_size=n, max_size=n)))
    name = draw(st.from_regex(r"[A-Za-z][A-Za-z0-9_]{0,15}", fullmatch=True))
    return Run(name=name, time=time, measured=measured, thrusts=inputs.get("thrusts"),
               volts=inputs.get("volts"), wrench=inputs.get("wrench"), metadata=metadata, extra=extra,
               pwm=inputs.get("pwm"))


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(runs())
def test_written_run_reads_back_identically(run):
    with tempfile.TemporaryDirectory() as directory:
        path = Path(directory) / "run.csv"
        write_run(run, path)
        back = read_run(path)
    assert back.name == run.name and back.metadata == run.metadata
    np.testing.assert_array_equal(back.time, run.time)
    assert back.channels == run.channels
    for channel in run.channels:
        # Degrees in the file: radians come back to the last bit or two.
        np.testing.assert_allclose(back.measured[channel], run.measured[channel], rtol=1e-14, atol=0)
        np.testing.assert_array_equal(np.isnan(back.measured[channel]), np.isnan(run.measured[channel]))
        if channel in ("x", "y", "z", "u", "v", "w"):
            np.testing.assert_array_equal(back.measured[channel], run.measured[channel])
    for family in ("thrusts", "volts", "pwm", "wrench"):
        original, read = getattr(run, family), getattr(back, family)
        assert (original is None) == (read is None)
        if original is not None:
            np.testing.assert_array_equal(read, original)
    assert set(back.extra) == set(run.extra)
    for key in run.extra:
        np.testing.assert_array_equal(back.extra[key], run.extra[key])


def test_write_is_atomic_and_leaves_no_temporary(tmp_path):
    run = read_run(write(tmp_path, GOOD))
    out = tmp_path / "out" / "copy.csv"
    write_run(run, out)
    assert [p.name for p in out.parent.iterdir()] == ["copy.csv"]
    again = read_run(out)
    np.testing.assert_array_equal(again.thrusts, run.thrusts)


# ------------------------------------------------------------------ runs as real vehicles write them
REAL = """# name: gyro_run
# voltage: 16
t,p,q,r [rad/s],z,psi,u,pwm_1,pwm_2,pwm_3,note
0.000,1.0,2.0,0.1,,179.0,0.2,1500,1500,1600,a
0.005,1.5,2.5,0.2,,,,,,,
0.010,2.0,3.0,0.3,1.20,-179.0,,1700,1500,1600,
0.015,2.5,3.5,0.4,,,0.3,,,,b
"""


def test_real_run_channels_at_their_own_times_and_pwm_held(tmp_path):
    run = read_run(write(tmp_path, REAL))
    assert run.channels == ("z", "psi", "u", "p", "q", "r")
    # Rates in deg/s in the file (or a header unit), rad/s in the run.
    np.testing.assert_allclose(run.measured["p"], np.radians([1.0, 1.5, 2.0, 2.5]), rtol=1e-15)
    np.testing.assert_allclose(run.measured["r"], [0.1, 0.2, 0.3, 0.4], rtol=1e-15)
    # Each channel keeps its own samples: depth once, heading twice, u twice.
    assert np.isfinite(run.measured["z"]).sum() == 1 and run.measured["z"][2] == 1.2
    np.testing.assert_array_equal(np.isfinite(run.measured["u"]), [True, False, False, True])
    # Commands hold until their next sample; the raw pulse widths are kept.
    np.testing.assert_array_equal(run.pwm[:, 0], [1500, 1500, 1700, 1700])
    assert run.n_thrusters == 3 and run.thrusts is None and run.voltage is None
    np.testing.assert_array_equal(run.supply_voltage(), [16.0] * 4)
    assert list(run.extra) == ["note"]


def test_pwm_through_the_t200_table_at_the_run_voltage(tmp_path):
    from odin_ocp.model.vehicle import load_vehicle

    heavy = load_vehicle(Path(__file__).resolve().parents[1] / "problems" / "bluerov2_heavy.yaml")
    header = "t,r," + ",".join(f"pwm_{i}" for i in range(1, 9)) + ",voltage\n"
    rows = "".join(f"{t},0,1900,1100,1500,1500,1500,1500,1500,1500,{v}\n"
                   for t, v in ((0, 16), (1, 16), (2, 12), (3, 14)))
    run = read_run(write(tmp_path, header + rows))
    thrusts = run.inputs(heavy, "applied")
    # The shipped T200 table at 16 V: 5.245 kgf forward at 1900 us, 4.069 kgf reverse at 1100 us
    # (problems/bluerov2_heavy.yaml), no thrust at 1500 us.
    assert thrusts[0, 0] == pytest.approx(5.245 * 9.80665, rel=2e-3)
    assert thrusts[0, 1] == pytest.approx(-4.069 * 9.80665, rel=2e-3)
    assert np.all(thrusts[:, 2:] == 0)
    # A lower supply voltage gives less thrust at the same pulse width.
    assert thrusts[2, 0] < thrusts[3, 0] < thrusts[0, 0]
    from odin_ocp.model.thrusters import pwm_to_thrust

    for k, volts in enumerate((16.0, 16.0, 12.0, 14.0)):
        np.testing.assert_allclose(thrusts[k], pwm_to_thrust(heavy, run.pwm[k], volts), rtol=1e-12)


def test_pwm_needs_a_voltage_and_a_vehicle_with_tables(tmp_path, vehicle):
    from odin_ocp.model.vehicle import load_vehicle

    heavy = load_vehicle(Path(__file__).resolve().parents[1] / "problems" / "bluerov2_heavy.yaml")
    header = "t,r," + ",".join(f"pwm_{i}" for i in range(1, 9)) + "\n"
    run = read_run(write(tmp_path, header + "".join(f"{t},0" + ",1500" * 8 + "\n" for t in range(3))))
    with pytest.raises(RunFileError, match=r"run 'run' gives pwm_1..pwm_n without a supply voltage: add "
                                           r"'# voltage: V' or a 'voltage' column \(vehicle .* 10..20 V\)"):
        run.inputs(heavy)
    with pytest.raises(RunFileError, match=r"has no PWM command tables"):
        run.inputs(vehicle)


def test_more_thruster_columns_than_the_vehicle_has(tmp_path, vehicle):
    header = "t,z," + ",".join(f"thrust_{i}" for i in range(1, 10)) + "\n"
    run = read_run(write(tmp_path, header + "".join(f"{t},1" + ",0" * 9 + "\n" for t in range(3))))
    assert run.n_thrusters == 9
    with pytest.raises(RunFileError, match=r"run 'run': columns thrust_1..thrust_9 name 9 thrusters, but "
                                           r"vehicle ODIN.* has 8"):
        run.inputs(vehicle)


def test_angles_are_compared_as_angles():
    from odin_ocp.validation.runs.run_file import channel_difference

    # psi logged through +-180 deg against a model that turns on: 2 deg off, not 358.
    logged = np.radians([170.0, 179.0, -179.0, -170.0])
    model = np.radians([170.0, 179.0, 179.0, 190.0])
    np.testing.assert_allclose(np.degrees(channel_difference(logged, model, "psi")), [0, 0, 2, 0], atol=1e-12)
    # A model started a turn away is on the measurement's turn; one that turns a full turn too
    # far is a full turn off (a pointwise wrap would call it right).
    np.testing.assert_allclose(np.degrees(channel_difference(np.radians([10.0, 20.0]), np.radians([370.0, 380.0]),
                                                              "phi")), [0, 0], atol=1e-12)
    spinning = channel_difference(np.radians([0.0, 90.0, 180.0]), np.radians([0.0, 180.0, 540.0]), "psi")
    np.testing.assert_allclose(np.degrees(spinning), [0, -90, -360], atol=1e-12)
    # Not an angle: no unwrapping.
    assert channel_difference(np.array([7.0]), np.array([0.0]), "z")[0] == 7.0


def test_a_last_row_without_a_line_end_is_read_with_a_warning(tmp_path):
    """A file cut while it was written ends without a line end; a whole last row cut in its
    last cell cannot be told from a whole one, so it is read and named."""
    import warnings

    from odin_ocp.common.errors import OdinWarning

    path = write(tmp_path, f"{HEADER}\n0,0,0,0,1,0,0,0,0,0\n1,0,0,0,1,0,0,0,0,0\n2,0,0,0,1,0,0,0,0,-4")
    with pytest.warns(OdinWarning, match=r"run\.csv: line 4, the last, has no line end: if the file was cut "):
        run = read_run(path)
    assert len(run.time) == 3
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        read_run(write(tmp_path, f"{HEADER}\n0,0,0,0,1,0,0,0,0,0\n1,0,0,0,1,0,0,0,0,0\n2,0,0,0,1,0,0,0,0,-4\n",
                           name="whole.csv"))
