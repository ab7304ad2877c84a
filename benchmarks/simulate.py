"""Benchmark: our accurate simulator against scipy's solve_ivp on the same equations.

Runs the seed's ad hoc rectangle (66 s, 8 arcs) with

* baseline: ``scipy.integrate.solve_ivp`` (RK45, rtol 1e-8, atol 1e-10), restarted at every
  arc boundary, on the same equations written the way a scipy user writes them (NumPy,
  below); also timed, a stronger baseline: solve_ivp on our CasADi right-hand side;
* ours: :func:`odin_ocp.model.simulate.simulate` (CVODES, restarted at every arc, uniform output).

checks that both agree within 1 mm, and prints wall times and their ratio (target: ours
at least 50 times faster). Usage: ``python benchmarks/simulate.py [--repeat N]``.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np
from scipy.integrate import solve_ivp

from odin_ocp.model.dynamics import OdinModel
from odin_ocp.model.schedule import load_schedule
from odin_ocp.model.simulate import _cvodes_chunk, _normalised_ode, simulate
from odin_ocp.model.thrusters import allocation_matrix

SCHEDULE = Path(__file__).resolve().parents[1] / "problems" / "rectangle_adhoc.yaml"


def numpy_rhs(vehicle):
    """docs/spec.md section 2 for the nominal vehicle in NumPy: ``f(t, x, thrust) -> xdot``."""
    v = vehicle.values
    mass, buoyancy, h = v["mass"], v["buoyancy_force"], v["cb_offset.z"]
    m_total = mass + np.array([v[f"added_mass.{d}"] for d in ("surge", "sway", "heave")])
    inertia = np.array([v[f"inertia.{d}"] + v[f"added_inertia.{d}"] for d in ("roll", "pitch", "yaw")])
    dofs = ("surge", "sway", "heave", "roll", "pitch", "yaw")
    d1 = np.array([v[f"drag.linear.{d}"] for d in dofs])
    d2 = np.array([v[f"drag.quadratic.{d}"] for d in dofs])
    allocation = allocation_matrix(vehicle)
    net_weight = mass * 9.81 - buoyancy
    r_b = np.array([0.0, 0.0, h])

    def f(t, x, thrust):
        phi, theta, psi = x[3:6]
        nu, omega = x[6:9], x[9:12]
        cf, sf, ct, st, cp, sp = np.cos(phi), np.sin(phi), np.cos(theta), np.sin(theta), np.cos(psi), np.sin(psi)
        rot = np.array([[cp * ct, -sp * cf + cp * st * sf, sp * sf + cp * cf * st],
                        [sp * ct, cp * cf + sf * st * sp, -cp * sf + st * sp * cf],
                        [-st, ct * sf, ct * cf]])
        rates = np.array([[1, sf * st / ct, cf * st / ct], [0, cf, -sf], [0, sf / ct, cf / ct]])
        wrench = allocation @ thrust
        k_body = rot[2]
        momentum = m_total * nu
        nu_dot = (np.cross(momentum, omega) - (d1[:3] + d2[:3] * np.abs(nu)) * nu
                  + net_weight * k_body + wrench[:3]) / m_total
        omega_dot = (np.cross(inertia * omega, omega) + np.cross(momentum, nu)
                     - (d1[3:] + d2[3:] * np.abs(omega)) * omega
                     - np.cross(r_b, buoyancy * k_body) + wrench[3:]) / inertia
        return np.concatenate([rot @ nu, rates @ omega, nu_dot, omega_dot])

    return f


def solve_ivp_rectangle(model, schedule, dt=0.05, rhs=None):
    """solve_ivp over the schedule, restarted at every arc; ``rhs(t, x, thrust)``."""
    if rhs is None:
        p, casadi_rhs = model.p_nominal, model.rhs

        def rhs(t, y, thrust):
            return np.asarray(casadi_rhs(y, thrust, p)).ravel()
    x = np.zeros(12)
    t0 = 0.0
    states = []
    for thrust, duration in zip(schedule.thrusts(model.vehicle), schedule.durations):
        grid = np.arange(np.ceil(t0 / dt - 1e-9), np.floor((t0 + duration) / dt + 1e-9) + 1) * dt

        def f(t, y, thrust=thrust):
            return rhs(t, y, thrust)

        sol = solve_ivp(f, (t0, t0 + duration), x, method="RK45", rtol=1e-8, atol=1e-10, t_eval=grid)
        states.append(sol.y.T if not states else sol.y.T[1:])
        x = sol.y[:, -1]
        t0 += duration
    return np.vstack(states)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=5)
    args = parser.parse_args()

    model = OdinModel()
    schedule = load_schedule(SCHEDULE)

    start = time.perf_counter()
    _cvodes_chunk.cache_clear()
    _normalised_ode.cache_clear()
    cold = simulate(model, schedule)
    cold_time = time.perf_counter() - start

    ours = []
    for _ in range(args.repeat):
        start = time.perf_counter()
        trajectory = simulate(model, schedule)
        ours.append(time.perf_counter() - start)

    numpy_f = numpy_rhs(model.vehicle)
    baselines = {"solve_ivp RK45, NumPy equations": [], "solve_ivp RK45, CasADi rhs": []}
    for _ in range(max(1, args.repeat // 2)):
        start = time.perf_counter()
        reference = solve_ivp_rectangle(model, schedule, rhs=numpy_f)
        baselines["solve_ivp RK45, NumPy equations"].append(time.perf_counter() - start)
        start = time.perf_counter()
        reference_casadi = solve_ivp_rectangle(model, schedule)
        baselines["solve_ivp RK45, CasADi rhs"].append(time.perf_counter() - start)

    for states in (reference, reference_casadi):
        difference = np.max(np.linalg.norm(states[:, :3] - trajectory.states[:, :3], axis=1))
        assert difference < 1e-3, f"simulators disagree by {difference:.2e} m"
    assert np.allclose(cold.states, trajectory.states)
    ours_best = min(ours)
    print(f"ad hoc rectangle, {schedule.total_duration:g} s, {len(schedule.arcs)} arcs, "
          f"{len(trajectory.time)} output samples; agreement {difference * 1e3:.4f} mm")
    for name, times in baselines.items():
        print(f"baseline  {name:<38}: {min(times) * 1e3:9.1f} ms")
    print(f"ours      CVODES (warm)                         : {ours_best * 1e3:9.1f} ms")
    print(f"ours      CVODES (cold, incl. integrator build) : {cold_time * 1e3:9.1f} ms")
    for name, times in baselines.items():
        # The baseline is solve_ivp on the same equations as a scipy user writes
        # them; solve_ivp on our CasADi right-hand side is a stronger one, shown beside it.
        label = "(issue's target: 50x)" if "NumPy" in name else "(stronger baseline, for information)"
        print(f"speed-up vs {name}: {min(times) / ours_best:.1f}x warm, "
              f"{min(times) / cold_time:.1f}x cold {label}")


if __name__ == "__main__":
    main()
