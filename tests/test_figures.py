"""Figures that tell the truth: no round-off drawn as steps, no hidden lines, no empty panels."""

import numpy as np
import pytest

from odin_ocp.common.plots import Series, plt, states_figure, thrusts_figure, xy_figure


def _states(n):
    states = np.zeros((n, 12))
    states[:, 0] = np.linspace(0.0, 4.0, n)
    return states


def test_round_off_in_the_torque_panel_is_drawn_flat():
    time = np.linspace(0.0, 30.0, 61)
    wrench = np.zeros((61, 6))
    wrench[:30, 0] = 15.0
    wrench[:, 2] = 6.5445
    wrench[:, 3:] = np.random.default_rng(1).normal(0.0, 1e-17, (61, 3))  # allocation round-off
    fig = states_figure([Series("surge", time, _states(61))], time, wrench)
    axes = fig.axes
    torque, force, y_panel = axes[7], axes[6], axes[1]
    assert torque.get_ylim() == pytest.approx((-0.5, 0.5))
    assert y_panel.get_ylim() == pytest.approx((-0.5, 0.5))  # y stays exactly 0
    low, high = force.get_ylim()
    assert low <= 0.0 and high >= 15.0  # a real step is still scaled to its data
    plt.close(fig)


def test_a_constant_but_non_zero_channel_is_centred_on_its_value():
    time = np.linspace(0.0, 10.0, 11)
    thrusts = np.zeros((11, 8))
    thrusts[:, 4:] = -1.6361 + np.random.default_rng(2).normal(0.0, 1e-15, (11, 4))
    fig = thrusts_figure(time, thrusts)
    low, high = fig.axes[1].get_ylim()
    assert low == pytest.approx(-2.1361) and high == pytest.approx(-1.1361)
    plt.close(fig)


def test_every_overlapping_thruster_stays_visible():
    time = np.linspace(0.0, 10.0, 11)
    thrusts = np.zeros((11, 8))
    thrusts[:, [1, 2]] = 5.0  # thrusters 2 and 3 on the same line
    fig = thrusts_figure(time, thrusts)
    lines = [line for line in fig.axes[0].get_lines() if line.get_label().startswith("γ")]
    widths = [line.get_linewidth() for line in lines]
    styles = [line.get_linestyle() for line in lines]
    # Drawn in order, each narrower than the one below it; the ones on top dashed, so the
    # widest line shows through their gaps.
    assert widths == sorted(widths, reverse=True) and len(set(widths)) == 4
    assert styles == ["-", "--", "--", "--"]
    plt.close(fig)


@pytest.mark.parametrize("figure", ["states", "xy"])
def test_a_single_sample_is_drawn_as_a_marker(figure):
    series = [Series("one row", np.array([0.0]), _states(1))]
    fig = states_figure(series) if figure == "states" else xy_figure(series)
    line = fig.axes[0].get_lines()[0]
    assert line.get_marker() == "o" and len(line.get_xdata()) == 1
    plt.close(fig)


@pytest.mark.parametrize("vehicle_file, panels", [
    (None, {"horizontal thrusters 1-4": [1, 2, 3, 4], "vertical thrusters 5-8": [5, 6, 7, 8]}),
    # TAM.yaml's heave row is -1 in columns 2, 3, 6 and 7, 0 in the vectored 1, 4, 5 and 8.
    ("tauv_2022.yaml", {"horizontal thrusters 1, 4, 5, 8": [1, 4, 5, 8], "vertical thrusters 2, 3, 6, 7": [2, 3, 6, 7]}),
], ids=["odin", "tauv_2022"])
def test_the_thrust_panels_hold_what_each_thruster_pushes(vehicle_file, panels):
    from pathlib import Path

    from odin_ocp.model.thrusters import thruster_groups
    from odin_ocp.model.vehicle import load_vehicle

    path = Path(__file__).resolve().parents[1] / "problems" / vehicle_file if vehicle_file else None
    vehicle = load_vehicle(path) if path else load_vehicle()
    time = np.linspace(0.0, 10.0, 11)
    fig = thrusts_figure(time, np.zeros((11, 8)), groups=thruster_groups(vehicle))
    drawn = {ax.get_title(): [int(line.get_label()[1:]) for line in ax.get_lines() if line.get_label().startswith("γ")]
             for ax in fig.axes}
    assert drawn == panels
    plt.close(fig)
