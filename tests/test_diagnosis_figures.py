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
