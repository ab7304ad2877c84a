"""The diagnosis chooses its own method, folds and left-out stretches (issue 25, docs/spec.md section 7).

Synthetic runs with known answers: a lead-in whose commands the truth never executed (where it
ends is known), a depth sample no vehicle can reach, logged runs of two days, and the scores of
the cross-validation by hand.
"""

from __future__ import annotations

import argparse
import dataclasses

import numpy as np
import pytest

from odin_ocp.model.dynamics import OdinModel
from odin_ocp.model.schedule import Arc, Schedule
from odin_ocp.model.vehicle import load_vehicle
from odin_ocp.validation.fitting.stretches import (find_bad_depth, find_lead_in, find_stretches, find_surface,
                                                   find_turned_against)
from odin_ocp.validation.diagnosis.cross_validation import CV_MARGIN, SCORE_FLOOR, ScoredModel, chosen, folds, score
from odin_ocp.validation.diagnosis.method import SEGMENT_S, choose_method, run_day
from odin_ocp.validation.runs.synthetic import synthesize

SURGE = "problems/surge_15N.yaml"
RATES = ("x", "y", "z", "phi", "theta", "psi", "p", "q", "r")
#: Length of the synthetic lead-in, s.
LEAD_IN = 3.0


def _yaw_telegraph(vehicle, lead_in: float = 0.0, periods: int = 6) -> Schedule:
    """Alternating yaw moments of 40 % of the thrusters' yaw authority, 1.5 s each (after ``lead_in`` s of nothing)."""
    from odin_ocp.model.thrusters import allocation_matrix

    authority = float(np.abs(allocation_matrix(vehicle))[5] @ np.asarray(vehicle.thrust_forward, float))
    arcs = [Arc(lead_in, wrench=np.zeros(6))] if lead_in else []
    for k in range(periods):
        arcs.append(Arc(1.5, wrench=np.array([0, 0, 0, 0, 0, (0.4 if k % 2 == 0 else -0.4) * authority])))
    return Schedule(tuple(arcs), name="yaw telegraph")


def _idle_until_lead_in_ends(run):
    """``run`` as a log of disarmed thrusters records it: over the first LEAD_IN s the telegraph's
    first command is logged, whatever the truth did then."""
    first = run.thrusts[np.argmax(run.time >= LEAD_IN + 0.05)]
    thrusts = run.thrusts.copy()
    thrusts[run.time < LEAD_IN] = first
    return dataclasses.replace(run, thrusts=thrusts, wrench=None)


def _logged(run, day: str):
    """``run`` as an imported log of ``day`` records it."""
    run = dataclasses.replace(run, metadata={**run.metadata, "source_log": f"{run.name}.bag",
                                             "start_time": f"1.0 s Unix time ({day}T10:00:00Z)"})
    return run


@pytest.fixture(scope="module")
def odin():
    return load_vehicle()


@pytest.fixture(scope="module")
def lead_in_run(odin):
    """A yaw telegraph whose thrusters start only after LEAD_IN s, with the telegraph's first command
    logged over the lead-in (what a log of disarmed thrusters holds)."""
    run, _ = synthesize(_yaw_telegraph(odin, lead_in=LEAD_IN), seed=3, channels=RATES, name="lead_in")
    return _idle_until_lead_in_ends(run)


def test_commands_the_thrusters_did_not_act_on_are_found_and_end_where_the_truth_starts(lead_in_run, odin):
    stretch = find_lead_in(lead_in_run, odin)
    assert stretch is not None and stretch.kind == "lead-in"
    assert stretch.start == pytest.approx(0.0)
    # Windows of 1 s every 0.5 s: the cut lies within a window of the truth's start.
    assert LEAD_IN - 1.0 <= stretch.end <= LEAD_IN + 0.5, stretch
    window = find_stretches(lead_in_run, odin)
    assert window.window[0] == stretch.end
    assert window.run.time[0] >= stretch.end
    assert [s.to_dict()["why"].startswith("commands the thrusters did not act on") for s in window.left_out] == [True]


@pytest.mark.parametrize("seed", [1, 2, 5], ids=lambda s: f"seed{s}")
def test_runs_whose_thrusters_act_from_the_start_have_no_lead_in(odin, seed):
    run, _ = synthesize(_yaw_telegraph(odin), seed=seed, channels=RATES, name=f"acting{seed}",
                        effects={"drag": {"yaw": 1.4}, "thruster_lag": {"tau": 0.2}})
    # A model 40 % off in yaw drag, with a lag it does not have, is no reason to call thrusters idle.
    assert find_lead_in(run, odin) is None
    window = find_stretches(run, odin)
    assert window.left_out == [] and window.run is run



@pytest.mark.parametrize("seed", [1, 2, 5], ids=lambda s: f"seed{s}")
def test_thrusters_that_deliver_a_quarter_of_their_table_still_act(odin, seed):
    """A response of 0.25 of what the model predicts falls between NOT_ACTING_SHARE and ACTING_SHARE
    in every window: no evidence that the thrusters did not act, and no lead-in."""
    weak = {"thruster_gain": {f"g{i}": 0.25 for i in range(1, 9)}, "drag": {"yaw": 1.4}}
    run, _ = synthesize(_yaw_telegraph(odin), seed=seed, channels=RATES, name=f"weak{seed}", effects=weak)
    assert find_lead_in(run, odin) is None
    assert find_stretches(run, odin).left_out == []  # weak, but never turned against its commands

def test_a_lead_in_without_commands_is_no_evidence(odin):
    run, _ = synthesize(_yaw_telegraph(odin, lead_in=LEAD_IN), seed=4, channels=RATES, name="quiet start")
    assert find_lead_in(run, odin) is None


def test_a_lead_in_while_the_vehicle_swings_back_after_a_push_is_found(odin):
    """The vehicle let go with a roll push rocks on its righting moment through the lead-in: that
    motion is the vehicle's own, not a response to the logged yaw commands, which it never makes."""
    from odin_ocp.model.thrusters import allocation_matrix

    authority = float(np.abs(allocation_matrix(odin))[3] @ np.asarray(odin.thrust_forward, float))
    push = [Arc(0.5, wrench=np.array([0, 0, 0, 0.8 * authority, 0, 0])), Arc(LEAD_IN - 0.5, wrench=np.zeros(6))]
    telegraph = _yaw_telegraph(odin)
    run, _ = synthesize(Schedule(tuple(push) + telegraph.arcs, name="push"), seed=9, channels=RATES, name="pushed")
    run = _idle_until_lead_in_ends(run)
    swing = np.ptp(run.measured["p"][(run.time > 0.5) & (run.time < LEAD_IN)])
    assert swing > np.radians(10.0)  # the vehicle's own motion is large beside the rate noise
    stretch = find_lead_in(run, odin)
    assert stretch is not None and stretch.start == pytest.approx(0.0)
    assert LEAD_IN - 1.0 <= stretch.end <= LEAD_IN + 0.5, stretch

#: The synthetic vehicle turns against its logged commands from TURN s (of an 8-period telegraph, 12 s).
TURN = 8.0


def _turned_against(odin, start: float, stop: float | None = None, seed: int = 11):
    """An 8-period yaw telegraph whose logged commands are the opposite of what the vehicle did
    from ``start`` to ``stop`` s (the end when None): a hand or a taut tether turning it against them."""
    run, _ = synthesize(_yaw_telegraph(odin, periods=8), seed=seed, channels=RATES, name="held")
    inside = (run.time >= start) & (run.time < (np.inf if stop is None else stop))
    return dataclasses.replace(run, thrusts=np.where(inside[:, None], -run.thrusts, run.thrusts), wrench=None)


@pytest.mark.parametrize("seed", [11, 12], ids=lambda s: f"seed{s}")
def test_a_vehicle_turned_against_its_commands_to_the_runs_end_is_left_out_from_there(odin, seed):
    run = _turned_against(odin, TURN, seed=seed)
    window = find_stretches(run, odin)
    [stretch] = window.left_out
    assert stretch.kind == "contact" and stretch.why.startswith("turned against its commands")
    # Windows of 1 s every 0.5 s: the first wholly after TURN starts at it, one straddling it may tell.
    assert TURN - 1.0 <= stretch.start <= TURN + 0.5, stretch
    assert stretch.end == pytest.approx(float(run.time[-1]))
    assert window.window[1] == pytest.approx(stretch.start) and window.run.time[-1] <= stretch.start


@pytest.mark.parametrize("start, stop", [(4.0, 7.0), (11.6, None)], ids=["acts again after", "last 0.4 s only"])
def test_a_run_whose_thrusters_act_as_commanded_at_its_end_keeps_its_end(odin, start, stop):
    run = _turned_against(odin, start, stop)
    assert find_turned_against(run, odin, OdinModel(odin), run.inputs(odin), float(run.time[0]),
                               float(run.time[-1])) is None
    assert [s.kind for s in find_stretches(run, odin).left_out] == []


def test_depth_samples_no_vehicle_reaches_are_set_aside_alone(odin):
    run, _ = synthesize(SURGE, seed=8, name="flipped")
    z = run.measured["z"].copy()
    rows = np.flatnonzero(np.isfinite(z))
    spike, above = rows[len(rows) // 3], rows[2 * len(rows) // 3]
    z[spike] = 47.3  # a one-byte flip
    z[above] = -0.6  # above the surface
    run = dataclasses.replace(run, measured={**run.measured, "z": z})
    stretches = find_bad_depth(run)
    times = sorted(round(float(run.time[r]), 6) for r in (spike, above))
    assert sorted(round(s.start, 6) for s in stretches) == times
    assert all(s.kind == "channel" and s.channels == ("z",) for s in stretches)
    window = find_stretches(run, odin)
    assert np.isnan(window.run.measured["z"][spike]) and np.isnan(window.run.measured["z"][above])
    assert np.isfinite(window.run.measured["x"]).sum() == np.isfinite(run.measured["x"]).sum()


def _depth_profile(odin, profile, name: str):
    """A yaw telegraph whose measured depth is ``profile(t)`` (m) plus 1 mm of noise."""
    run, _ = synthesize(_yaw_telegraph(odin, periods=8), seed=9, channels=RATES, name=name)
    z = profile(run.time) + np.random.default_rng(9).normal(0.0, 0.001, len(run.time))
    return dataclasses.replace(run, measured={**run.measured, "z": np.where(np.isfinite(run.measured["z"]), z, np.nan)})


def _rise_to(floor: float, arrive: float, dive: float | None = None):
    """From 1.2 m up at 0.2 m/s to ``floor``, reached at ``arrive`` s; down again from ``dive`` s."""
    def profile(t):
        z = np.maximum(floor, floor + 0.2 * (arrive - t))
        return z if dive is None else np.where(t > dive, floor + 0.5 * (t - dive), z)
    return profile


def test_a_vehicle_floating_at_the_surface_to_the_runs_end_is_left_out_from_its_arrival(odin):
    run = _depth_profile(odin, _rise_to(0.25, 7.0), "surfaced")
    stretch = find_surface(run, 0.0)
    # The depth comes within 3 cm of 0.25 m 0.15 s before it gets there (0.2 m/s): the first depth
    # sample from 6.85 s on (to the noise).
    assert stretch is not None and stretch.kind == "surface" and "surface" in stretch.why
    sampled = run.time[np.isfinite(run.measured["z"])]
    assert 6.84 <= stretch.start <= float(sampled[sampled >= 6.85][0]) + 1e-9
    assert stretch.end == pytest.approx(float(run.time[-1]))
    window = find_stretches(run, odin)
    assert window.window[1] == pytest.approx(stretch.start) and window.run.time[-1] <= stretch.start


@pytest.mark.parametrize("profile", [
    _rise_to(0.25, 5.0, dive=8.0),                 # touched the surface and dived again
    lambda t: 0.3 + 0.05 * np.sin(t),              # held near the surface from the start
    _rise_to(0.6, 7.0),                            # rose to a depth, not the surface
    _rise_to(0.25, 11.5),                          # reached it in the run's last half second
    lambda t: 1.2 - 0.2 * t,                       # rises through z = 0: a simulation has no surface
], ids=["dives again", "never rose", "deeper than the surface", "too late", "no floor"])
def test_runs_that_do_not_end_floating_at_the_surface_keep_their_end(odin, profile):
    run = _depth_profile(odin, profile, "kept")
    assert find_surface(run, 0.0) is None
    assert find_stretches(run, odin).window[1] == pytest.approx(float(run.time[-1]))


#: The synthetic floor: a vehicle sinking at SINK m/s from 2.0 m lands on it at FLOOR m at LANDS s.
SINK, FLOOR, LANDS = 0.14, 2.9, 6.4


def _sink_to_floor(settle: float = 0.0, floor: float = FLOOR, lands: float = LANDS):
    """Sinking at SINK m/s from 2.0 m, to ``floor`` at ``lands`` s, then ``settle`` m back up over 1 s."""
    start = floor - SINK * lands

    def profile(t):
        return np.minimum(floor, start + SINK * t) - settle * np.clip(t - lands, 0.0, 1.0)
    return profile


def _heave_telegraph(odin, lift: float) -> Schedule:
    """The 8-period yaw telegraph, with a heave force of ``lift`` N upwards from LANDS s on."""
    arcs = []
    for k, arc in enumerate(_yaw_telegraph(odin, periods=8).arcs):
        end = 1.5 * (k + 1)
        if end <= LANDS or 1.5 * k >= LANDS:
            arcs.append(Arc(1.5, wrench=arc.wrench + (0 if end <= LANDS else np.array([0, 0, -lift, 0, 0, 0]))))
        else:  # the arc the vehicle lands in: split where the lift starts
            arcs += [Arc(LANDS - 1.5 * k, wrench=arc.wrench), Arc(end - LANDS, wrench=arc.wrench + np.array([0, 0, -lift, 0, 0, 0]))]
    return Schedule(tuple(arcs), name="heave telegraph")


def _stopping_force(odin) -> float:
    """What stops a descent at SINK m/s: the heave drag there times SINK, N."""
    return (odin.values["drag.linear.heave"] + 2 * odin.values["drag.quadratic.heave"] * SINK) * SINK


@pytest.mark.parametrize("settle", [0.0, 0.08], ids=["stays", "settles 8 cm up"])
def test_a_steady_descent_that_stops_at_the_runs_deepest_without_a_command_is_contact(odin, settle):
    run = _depth_profile(odin, _sink_to_floor(settle), "floor")
    window = find_stretches(run, odin)
    [stretch] = window.left_out
    assert stretch.kind == "contact" and "bottom" in stretch.why
    # The depth comes within 3 cm of its deepest 0.5-s median 0.21 s before it lands (0.14 m/s);
    # settling back up at settle m/s lowers that median by up to settle / 2.
    assert LANDS - (0.03 + settle / 2) / SINK - 0.02 <= stretch.start <= LANDS + 0.01, stretch
    assert stretch.end == pytest.approx(float(run.time[-1]))
    assert window.window[1] == pytest.approx(stretch.start) and window.run.time[-1] <= stretch.start


@pytest.mark.parametrize("share, contact", [(0.2, True), (2.0, False)], ids=["a nudge", "a lift that stops it"])
def test_a_descent_the_commands_stop_is_no_contact(odin, share, contact):
    run, _ = synthesize(_heave_telegraph(odin, share * _stopping_force(odin)), seed=9, channels=RATES, name="lifted")
    z = _sink_to_floor()(run.time) + np.random.default_rng(9).normal(0.0, 0.001, len(run.time))
    run = dataclasses.replace(run, measured={**run.measured, "z": np.where(np.isfinite(run.measured["z"]), z, np.nan)})
    kinds = [s.kind for s in find_stretches(run, odin).left_out]
    assert kinds == (["contact"] if contact else [])


@pytest.mark.parametrize("profile", [
    lambda t: 2.0 + SINK * t,                                  # still sinking at the end
    _sink_to_floor(lands=11.6),                                # landed in the last half second
    lambda t: FLOOR - 0.9 * np.exp(-t / 2.0),                  # slowed down to it: a turn, no stop
    # 0.16 m/s, then 0.06 m/s over the last 2 s before it lands (the 1.5 s before it comes within 3 cm)
    lambda t: np.minimum(FLOOR, FLOOR - 0.12 + 0.16 * np.minimum(t - 4.4, 0) + 0.06 * np.maximum(t - 4.4, 0)),
    lambda t: np.where(t < 8.0, _sink_to_floor()(t), FLOOR - 0.3 * (t - 8.0)),  # rose off it again
    lambda t: FLOOR + 0.0 * t,                                 # never moved
], ids=["still sinking", "too late", "slows to a stop", "slowed to 0.06 m/s, then stopped", "rises again",
        "never sank"])
def test_runs_that_do_not_end_resting_on_a_floor_keep_their_end(odin, profile):
    run = _depth_profile(odin, profile, "kept")
    assert [s.kind for s in find_stretches(run, odin).left_out] == []


def test_dvl_zeros_between_readings_of_a_moving_vehicle_are_set_aside(odin):
    """A DVL that loses its bottom lock at speed reads 0 on all three axes (the TAUV 2022 runs, at
    0.3-0.4 m/s of sway): those readings are set aside; a vehicle at rest reading 0 is kept."""
    from odin_ocp.validation.fitting.stretches import find_dvl_dropouts
    from odin_ocp.validation.runs.run_file import Run

    time = np.arange(0.0, 20.0, 0.2)
    v = np.where(time < 10.0, 0.0, 0.3)  # at rest, then swaying at 0.3 m/s
    measured = {"z": np.zeros(len(time)), "u": np.full(len(time), 0.02), "v": v.copy(), "w": np.zeros(len(time))}
    measured["u"][time < 10.0] = 0.0  # at rest every axis reads 0: a true 0
    lost = [60, 75, 76]  # 12.0 s, and 15.0-15.2 s
    for c in ("u", "v", "w"):
        measured[c][lost] = 0.0
    run = Run("dvl", time, measured, wrench=np.zeros((len(time), 6)))
    stretches = find_dvl_dropouts(run)
    assert [(round(s.start, 6), round(s.end, 6)) for s in stretches] == [(12.0, 12.0), (15.0, 15.2)]
    assert all(s.kind == "channel" and s.channels == ("u", "v", "w") for s in stretches)
    window = find_stretches(run, odin)
    assert np.isnan(window.run.measured["v"][lost]).all() and np.isfinite(window.run.measured["v"][:50]).all()


def test_runs_of_the_pool_sensor_model_are_fitted_whole_and_selected_by_bic(odin):
    run, _ = synthesize(SURGE, seed=1, name="surge")
    method = choose_method([run], None)
    assert (method.segments_s, method.loss, method.parameters, method.selection, method.kind) == \
        (None, "l2", [], "bic", "pool sensors")


def test_logged_runs_get_segments_huber_the_structure_and_cross_validation(odin):
    runs = [_logged(synthesize(_yaw_telegraph(odin), seed=s, channels=RATES, name=f"log{s}")[0], "2016-04-18")
            for s in (1, 2)]
    method = choose_method(runs, None)
    assert method.kind == "logged" and method.selection == "cross-validation"
    assert method.segments_s == SEGMENT_S and method.loss == "huber"
    assert {"inertia.yaw", "drag.linear.yaw", "thruster_lag", "reverse_gain"} <= set(method.parameters)
    assert "drag.linear.heave" in method.parameters  # z is measured: the heave parameters too
    assert method.overridden == []
    # An option overrides its choice and is named.
    mine = choose_method(runs, None, loss="l2", segments=0.0)
    assert (mine.loss, mine.segments_s, mine.overridden) == ("l2", 0.0, ["segments", "loss"])
    assert "set by the user: segments, loss" in mine.why
    # One logged run: nothing to cross-validate on.
    assert choose_method(runs[:1], None).selection == "bic"


def test_folds_hold_out_a_day_when_the_runs_come_from_several(odin):
    base, _ = synthesize(SURGE, seed=1, name="a")
    runs = [_logged(dataclasses.replace(base, name=n), d)
            for n, d in (("a", "2016-04-18"), ("b", "2016-03-21"), ("c", "2016-04-18"))]
    assert run_day(runs[1]) == "2016-03-21"
    assert folds(runs) == ([["b"], ["a", "c"]], "day")
    same_day = [_logged(dataclasses.replace(base, name=n), "2016-04-18") for n in "abc"]
    assert folds(same_day) == ([["a"], ["b"], ["c"]], "run")


def test_a_score_clips_a_lost_run_and_a_more_complex_model_must_gain_the_margin():
    assert score({"a": {"p": -500.0, "q": 50.0}, "b": {"r": 30.0}}) == pytest.approx((SCORE_FLOOR + 50 + 30) / 3)
    given = ScoredModel([], None, 10.0)
    slightly = ScoredModel(["trim"], None, 10.0 + CV_MARGIN / 2)
    clearly = ScoredModel(["trim", "drag"], None, 10.0 + 2 * CV_MARGIN)
    assert chosen([given, slightly]) == 0
    assert chosen([given, slightly, clearly]) == 2
    assert chosen([given, dataclasses.replace(clearly, failed=["a"])]) == 0
    # A fold fit stopped at its iteration cap still scores: the model can be kept, and says so.
    stopped = dataclasses.replace(clearly, stopped=["a"])
    assert chosen([given, stopped]) == 1 and stopped.to_dict()["stopped"] == ["a"]


def test_a_final_fit_that_stopped_is_not_written_and_the_headline_says_why(odin):
    from odin_ocp.validation.diagnosis.diagnose import diagnose

    run, _ = synthesize(SURGE, seed=5, name="sinks", effects={"buoyancy": {"delta": -2.0}})
    diagnosis = diagnose([run], odin, effects=["buoyancy"])
    assert diagnosis.selected == ["buoyancy"] and diagnosis.fitted_vehicle() is not None
    assert diagnosis.final.params["buoyancy"]["delta"] == pytest.approx(-2.0, abs=0.3)
    diagnosis.steps[-1] = dataclasses.replace(diagnosis.final, success=False, message="iteration limit reached")
    assert diagnosis.fitted_vehicle() is None
    assert "Nothing written: the final fit did not converge (iteration limit reached)" in "\n".join(
        diagnosis.headline())


def test_fit_leaves_out_the_lead_in_and_judges_the_stretch_it_fitted(odin):
    """``fit`` sets the lead-in aside as diagnose does: the hidden yaw drag comes back, and its
    free-run table is on the stretch fitted, the lead-in named (it judged the whole run before)."""
    from odin_ocp import fit
    from odin_ocp.validation.diagnosis.free_run import simulate_free

    run, _ = synthesize(_yaw_telegraph(odin, lead_in=LEAD_IN), seed=6, channels=RATES, name="idle start",
                        effects={"drag": {"yaw": 1.4}})
    run = _idle_until_lead_in_ends(run)
    result = fit([run], effects=["drag"], vehicle=odin)
    assert result.params["drag"]["yaw"] == pytest.approx(1.4, rel=0.05)
    [entry] = result.estimation
    stretch = find_lead_in(run, odin)
    assert entry["window"][0] == pytest.approx(stretch.end)
    assert LEAD_IN - 1.0 <= entry["window"][0] <= LEAD_IN + 0.5  # where the truth's thrusters start
    assert [s["why"].startswith("commands the thrusters did not act on") for s in entry["left_out"]] == [True]
    kept = find_stretches(run, odin).run
    residuals, poses = simulate_free([kept], odin, result.values())
    assert entry["final"]["fit_percent"]["r"] == pytest.approx(residuals.fit_percent(poses)["r"], abs=1e-9)


def test_the_folds_fitted_beside_each_other_score_as_one_after_another(odin):
    """``parallel``: every second fold in a forked process; each fold fits from its own fitter,
    so the held-out fit % are the same to the last digit, and the hidden drag wins on them."""
    from odin_ocp.validation.diagnosis.cross_validation import cross_validate
    from odin_ocp.validation.fitting.effect_fitter import EffectFitter

    runs = [_logged(synthesize(_yaw_telegraph(odin, periods=4), seed=s, channels=RATES, name=f"log{s}",
                               effects={"drag": {"yaw": 1.6}})[0], "2016-04-18") for s in (1, 2, 3)]
    parts = {run.name: [run] for run in runs}
    full = EffectFitter(runs, odin).fit(["drag"])
    path = [([], None), (["drag"], full)]
    serial, kind = cross_validate(path, runs, parts, odin, None, None, None, "l2")
    forked, _ = cross_validate(path, runs, parts, odin, None, None, None, "l2", parallel=True)
    assert kind == "run" and [m.to_dict() for m in forked] == [m.to_dict() for m in serial]
    assert sorted(serial[1].held_out) == ["log1", "log2", "log3"]
    assert serial[1].score > serial[0].score + 5.0


def test_compare_names_the_lead_in_diagnose_leaves_out_and_still_judges_the_whole_run(odin):
    from odin_ocp import compare

    run, _ = synthesize(_yaw_telegraph(odin, lead_in=LEAD_IN), seed=7, channels=RATES, name="idle compare")
    run = _idle_until_lead_in_ends(run)
    comparison = compare(run, odin)
    stretch = find_lead_in(run, odin)
    [named] = comparison.to_dict()["left_out"]
    assert (named["from"], named["to"]) == (pytest.approx(stretch.start), pytest.approx(stretch.end))
    assert named["from"] == 0.0 and LEAD_IN - 1.0 <= named["to"] <= LEAD_IN + 0.5
    assert f"  {stretch.start:.1f}-{stretch.end:.1f} s: commands the thrusters did not act on" in comparison.summary()
    assert comparison.time[0] == pytest.approx(0.0) and len(comparison.time) == len(run.time)
    # The figures hatch the stretch on every panel with data (states.png, residuals.png).
    from odin_ocp.validation.comparison.compare import _shaded, comparison_states_figure

    figure = _shaded(comparison_states_figure(comparison), comparison)
    bands = [patch for ax in figure.axes for patch in ax.patches if patch.get_hatch() == "//"]
    assert len(bands) == sum(1 for ax in figure.axes if ax.has_data())
    band = bands[0]  # a Rectangle (matplotlib 3.9 on) or a Polygon
    xs = [band.get_x(), band.get_x() + band.get_width()] if hasattr(band, "get_width") else band.get_xy()[:, 0]
    assert (min(xs), max(xs)) == (pytest.approx(stretch.start), pytest.approx(stretch.end))


def test_the_segments_help_names_the_lengths_the_method_chooses():
    from odin_ocp.cli import build_parser
    from odin_ocp.validation.fitting.translational import TRANSLATIONAL_SEGMENTS_S

    subparsers = next(a for a in build_parser()._actions if isinstance(a, argparse._SubParsersAction))
    for command in ("diagnose", "fit"):
        text = " ".join(subparsers.choices[command].format_help().split())
        assert f"{SEGMENT_S:g} s for logged runs, {TRANSLATIONAL_SEGMENTS_S:g} s with the attitude measured" in text
