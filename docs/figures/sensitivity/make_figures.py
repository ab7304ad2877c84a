"""Example figures of docs/sensitivity.md (small PNGs): python docs/figures/sensitivity/make_figures.py"""
import numpy as np
import matplotlib
matplotlib.use("Agg")
import matplotlib.pyplot as plt
from odin_ocp.common.plots import save_figure
from odin_ocp.design.problem import load_problem
from odin_ocp.studies.sensitivity import local_sensitivity, tornado_figure
from odin_ocp.studies.sweep import parse_sweep, run_sweep, sample_values, sweep_figure
from odin_ocp.model.dynamics import OdinModel
from odin_ocp.model.schedule import load_schedule
from odin_ocp.model.simulate import simulate
from odin_ocp.studies.calibrate import calibrate
OUT = "docs/figures/sensitivity/"
DPI = 70
prob = load_problem("problems/surge_pure_4m.yaml")
study = local_sensitivity(prob, parameters=None)
save_figure(tornado_figure(study), OUT + "tornado_surge_pure_4m.png", dpi=DPI)
ax = [parse_sweep("drag.surge=0.5:1.5")]
r = run_sweep("problems/surge_pure_4m.yaml", ax, sample_values(ax, samples=21), workers=2, progress=False)
save_figure(sweep_figure(r), OUT + "sweep_drag_surge.png", dpi=DPI)
ax2 = [parse_sweep("drag.linear.surge=18:54"), parse_sweep("drag.quadratic.surge=18:55")]
r2 = run_sweep("problems/surge_pure_4m.yaml", ax2, sample_values(ax2, grid=7), workers=2, progress=False)
save_figure(sweep_figure(r2), OUT + "map_linear_quadratic_surge.png", dpi=DPI)
# The seed's surge question: nominal vs calibrated x(t).
m = OdinModel(); s = load_schedule("problems/surge_15N.yaml")
cal = calibrate(m, s, {"x": 4.0}, ["drag.surge"])
fig, axx = plt.subplots(figsize=(6, 3.2))
for label, p, style in (("nominal model (drag.surge = 1)", None, "--"),
                        (f"calibrated (drag.surge = {cal.value:.4f})", m.parameters({"drag.surge": cal.value}), "-")):
    tr = simulate(m, s, p=p, dt=0.1)
    axx.plot(tr.time, tr.states[:, 0], style, label=label)
axx.axhline(4.0, color="gray", lw=0.8, ls=":"); axx.axvline(15, color="gray", lw=0.8, ls=":")
axx.set_xlabel("t (s)"); axx.set_ylabel("x (m)"); axx.legend(fontsize=8); axx.grid(alpha=0.3)
axx.set_title("F1 = 15 N for 15 s, then coasting: which drag ends at 4 m?", fontsize=9)
fig.tight_layout()
save_figure(fig, OUT + "calibrate_surge_15N.png", dpi=DPI)
print(r.summary()); print(r2.summary())
