"""A fast log is fitted on a grid no finer than MIN_STEP (issue 25 item 9: the chain's time).

The 2016 BlueROV logs sample at about 270 Hz; the fits integrated one step per sample. Their
sample intervals are now joined between the nodes a fit needs (each channel's first sample in
every 20 ms, and the commands' changes): the joined interval gets the duration-weighted mean
command, so every thruster's impulse is kept, and the residuals are taken at the nodes.
"""

from __future__ import annotations

import numpy as np
import pytest

from odin_ocp.model.dynamics import OdinModel
from odin_ocp.validation.comparison.simulation import simulate_run
from odin_ocp.validation.comparison.stepping import integration_grid, on_nodes, thinned_nodes
from odin_ocp.validation.fitting import sensitivities
from odin_ocp.validation.fitting.effect_fitter import EffectFitter
from odin_ocp.validation.runs.run_file import Run

RATE = 250.0
STATE_CHANNELS = ("x", "y", "z", "phi", "theta", "psi", "u", "v", "w", "p", "q", "r")


def _fast_log(seed: int, n: int = 2000):
    """Jittered 250-Hz times, commands that change every few samples, a channel on every
    sample and one on every third."""
    rng = np.random.default_rng(seed)
    time = np.cumsum(rng.uniform(0.6, 1.4, n) / RATE)
    time -= time[0]
    changes = rng.random(n) < 0.3
    thrusts = np.cumsum(changes[:, None] * rng.normal(0, 2.0, (n, 8)), axis=0)
    every = np.ones(n, bool)
    third = np.zeros(n, bool)
    third[1::3] = True
    return time, thrusts, [every, third]


@pytest.mark.parametrize("seed", [1, 2, 3], ids=lambda s: f"seed{s}")
def test_joined_intervals_keep_every_impulse_and_every_channel_each_min_step(seed):
    time, thrusts, sampled = _fast_log(seed)
    nodes = thinned_nodes(time, thrusts, sampled, 0.02)
    grid = integration_grid(time, thrusts, 0.1, nodes)
    plain = integration_grid(time, thrusts, 0.1)
    # Every thruster's impulse over the run, to rounding.
    assert np.allclose(grid.commands.T @ grid.steps, plain.commands.T @ plain.steps, rtol=0, atol=1e-9)
    assert len(grid.steps) < len(plain.steps) / 2
    at_node = on_nodes(grid, time)
    assert at_node[0] and at_node[-1] and at_node.sum() == len(nodes)
    bins = np.floor(time / 0.02 + 1e-9)
    for mask in sampled:
        # In every 20 ms where a channel has samples, one of them is at a node.
        assert set(bins[mask]) == set(bins[mask & at_node])
    # A sample inside a joined interval gets the nearer end's state: at most half the interval off.
    node_times = np.concatenate([[0.0], np.cumsum(grid.steps)])
    longest = np.max(np.diff(time[nodes]))
    assert np.max(np.abs(node_times[grid.sample_step] - time)) <= longest / 2 + 1e-12


@pytest.mark.parametrize("rate", [20.0, 50.0, 100.0], ids=lambda r: f"{r:g}Hz")
def test_a_log_less_than_three_times_faster_than_the_grid_keeps_its_grid(rate):
    """The TAUV runs (50 Hz) and the synthetic 100-Hz ones are fitted on every sample, as before."""
    time = np.arange(0.0, 10.0, 1.0 / rate)
    thrusts = np.random.default_rng(4).normal(size=(len(time), 8))
    assert thinned_nodes(time, thrusts, [np.ones(len(time), bool)], 0.02) is None


def _lagged_run(vehicle, seed: int) -> tuple[Run, float]:
    """A 30-s wrench run at 250 Hz (body rates and velocities, depth and attitude) of ODIN with a
    hidden 0.25-s thruster lag, the commands stepping every 0.5-1.5 s; small sensor noise."""
    model = OdinModel(vehicle)
    truth = model.p_nominal.copy()
    truth[model.index["thruster_lag.tau"]] = 0.25
    rng = np.random.default_rng(seed)
    time = np.arange(0.0, 30.0, 1.0 / RATE)
    switch = np.cumsum(rng.uniform(0.5, 1.5, 60))
    levels = rng.uniform(-1, 1, (61, 6)) * [15.0, 15.0, 6.0, 1.0, 1.0, 1.5]
    wrench = levels[np.searchsorted(switch, time)]
    wrench[:, 2] += 6.5445  # ODIN's net weight
    blank = Run(f"lagged_{seed}", time, {"z": np.zeros(len(time))}, wrench=wrench)
    states = simulate_run(blank, vehicle, "wrench", p=truth, method="rk4")
    noise = {"u": 0.003, "v": 0.003, "w": 0.003, "p": 0.002, "q": 0.002, "r": 0.002, "z": 0.002,
             "phi": 0.002, "theta": 0.002, "psi": 0.002}
    measured = {c: states[:, STATE_CHANNELS.index(c)] + rng.normal(0, s, len(time)) for c, s in noise.items()}
    return Run(f"lagged_{seed}", time, measured, wrench=wrench), 0.25


@pytest.mark.parametrize("seed", [11, 12], ids=lambda s: f"seed{s}")
def test_a_hidden_lag_is_recovered_from_a_fast_log_on_the_joined_grid(vehicle, seed, monkeypatch):
    """The joined grid (a fifth of the steps) gives back a hidden lag as the sample grid does."""
    run, tau = _lagged_run(vehicle, seed)
    joined = EffectFitter([run], vehicle).fit(["thruster_lag"])
    assert joined.success
    assert joined.params["thruster_lag"]["tau"] == pytest.approx(tau, rel=0.02)
    prepared = sensitivities.prepare_run(run, vehicle)
    assert len(prepared.grid.steps) < len(run.time) / 4
    monkeypatch.setattr(sensitivities, "MIN_STEP", 0.0)
    every = EffectFitter([run], vehicle).fit(["thruster_lag"])
    assert abs(joined.params["thruster_lag"]["tau"] - every.params["thruster_lag"]["tau"]) < 0.005
