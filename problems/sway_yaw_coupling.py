"""A user effect (docs/spec.md section 11): a yaw moment proportional to the sway speed.

An asymmetric hull (a camera pod on one side) turns the vehicle when it moves
sideways: N = c v, with v the body sway speed.
"""
import casadi as ca

from odin_ocp import Effect, Parameter


class SwayYawCoupling(Effect):
    name = "sway_yaw_coupling"
    parameters = {"c": Parameter(neutral=0.0, lower=-10.0, upper=10.0, unit="N s")}

    def wrench(self, x, thrust, p):
        return ca.vertcat(0, 0, 0, 0, 0, p["c"] * x[7])
