"""The diagnosis figures say what the diagnosis did (issue 27 item 23): refined parameters are one
model fitted together, not a stepwise step each, and the legend covers no panel."""

from __future__ import annotations

import numpy as np
import pytest

from odin_ocp.model.vehicle import load_vehicle
from odin_ocp.validation.diagnosis.diagnose import diagnose
from odin_ocp.validation.diagnosis.figures import rmse_figure
from odin_ocp.validation.runs.synthetic import synthesize

from .conftest import PROBLEMS

REFINED = ["drag", "current", "reverse_gain", "thruster_lag"]


@pytest.fixture(scope="module")
def refined_diagnosis():
    vehicle = load_vehicle()
    run, _ = synthesize(PROBLEMS / "rectangle_adhoc.yaml", vehicle, effects={"buoyancy": {"delta": 3.0},
                                                                         "drag": {"surge": 1.2}}, seed=2)
    return diagnose([run], vehicle, effects=["buoyancy", "yaw_moment"], refine=REFINED, holdout=False)


def test_the_refined_parameters_are_one_model_in_the_trajectory_legend(refined_diagnosis):
    from odin_ocp.validation.diagnosis.figures import _model_label

    d = refined_diagnosis
    assert d.selected[:len(REFINED)] == REFINED and d.selected[len(REFINED):] == ["buoyancy"]
    assert _model_label(d) == "4 refined parameters + buoyancy"


def test_the_error_figures_legend_sits_below_the_panels(refined_diagnosis):
    from odin_ocp.common.plots import plt

    fig = rmse_figure(refined_diagnosis)
    fig.canvas.draw()
    (legend,) = fig.legends
    assert not any(ax.get_legend() for ax in fig.axes)
    box = legend.get_window_extent()
    assert all(box.y1 <= ax.get_window_extent().y0 + 1 for ax in fig.axes)  # below every panel
    # nominal, the refined model, + buoyancy: three entries, not one per refined name.
    assert [t.get_text() for t in legend.get_texts()] == ["nominal", "+ 4 refined", "+ buoyancy"]
    assert np.isfinite([t.get_position()[0] for t in legend.get_texts()]).all()
    plt.close(fig)


def test_a_long_model_name_and_the_left_out_bands_fit_in_the_spare_panel():
    """A logged run's channel panels leave a cell empty: the legend goes there, wrapped, with the
    left-out stretches named beside the lines (issue 25 item 6: the legend squeezed the panels)."""
    from types import SimpleNamespace

    from odin_ocp.common.plots import Series, plt
    from odin_ocp.validation.comparison.panels import LEGEND_WIDTH, channels_figure
    from odin_ocp.validation.diagnosis.figures import _shade_left_out
    from odin_ocp.validation.fitting.stretches import LeftOut

    t = np.linspace(0.0, 20.0, 201)
    states = np.zeros((len(t), 12))
    states[:, 2] = 1.0 - 0.03 * t
    states[:, 9:] = np.sin(t)[:, None]
    name = "with 7 refined parameters + yaw_moment + buoyancy + drag + thruster_delay + thruster_position"
    fig = channels_figure([Series("measured", t, states, style="-", marker="."),
                           Series(name, t, 1.1 * states, style="--")], ("z", "phi", "theta", "psi", "p", "q", "r"))
    window = SimpleNamespace(left_out=[LeftOut(0.0, 3.0, "", "lead-in"), LeftOut(17.0, 20.0, "", "surface")])
    _shade_left_out(fig, window, 0.0)
    fig.canvas.draw()
    legends = [ax.get_legend() for ax in fig.axes if ax.get_legend() is not None]
    assert len(legends) == 1 and not legends[0].axes.axison  # in a hidden cell, not over a panel
    texts = [t.get_text() for t in legends[0].get_texts()]
    assert texts[0] == "measured" and texts[-1] == "left out (lead-in, surface)" and len(texts) == 3
    assert all(len(line) <= LEGEND_WIDTH for text in texts for line in text.splitlines())
    box = legends[0].get_window_extent()
    for ax in fig.axes:
        if ax.axison:
            panel = ax.get_window_extent()
            assert box.x1 <= panel.x0 or box.x0 >= panel.x1 or box.y1 <= panel.y0 or box.y0 >= panel.y1
    plt.close(fig)
