"""A user effect (docs/spec.md section 11): buoyancy that falls as the vehicle dives.

Foam and air in the hull compress with depth, so the vehicle, trimmed where the pool
runs start (1.5 m), loses k newtons of buoyancy per metre it goes deeper.
"""
import casadi as ca

from odin_ocp import Effect, Parameter, rotation


class CompressibleHull(Effect):
    name = "compressible_hull"
    parameters = {"k": Parameter(neutral=0.0, lower=-20.0, upper=20.0, unit="N/m")}

    def wrench(self, x, thrust, p):
        down = p["k"] * (x[2] - 1.5)  # earth frame, z down: lost buoyancy pushes down
        force = rotation(x[3], x[4], x[5]).T @ ca.vertcat(0, 0, down)
        return ca.vertcat(force, 0, 0, 0)
