# Tartan AUV "Kingfisher": one of the team's LATER dynamics parameter sets, the 2023-02-27 one, for
# judging a fit of the 2022-12-01 pool runs (docs/tutorial.md chapter 5, benchmarks/tauv.py) against
# every set the team published. The vehicle, its thrusters and its limits are problems/tauv_2022.yaml's
# (the same name: the runs imported with that file are this vehicle's); only the dynamics differ.
#
# Source: the `dynamics:` block of the team's controller.yaml, github.com/Tartan-AUV/TAUV-Packages,
#   commit c5e3ae5a (2023-02-27), src/packages/tauv_config/kingfisher_description/controller.yaml, as
#   ../shared/data/tauv-2022/README.md tabulates it: mass 30 kg, net weight -8.24 N (so
#   buoyancy_force = 30 * 9.81 + 8.24 = 302.54 N), added mass 0, linear drag surge / sway /
#   heave 62.3844 / 83.1339 / 44.2445 N s/m. Everything else (inertia, rotational damping, no quadratic
#   drag, the CB at the CG) as in problems/tauv_2022.yaml, which the set does not change as far as
#   the README says. No licence is stated: this file stays in odin_ocp's repository and is not
#   shipped in the package (setup.py).
name: TAUV Kingfisher 2022
description: >-
  Tartan AUV's Kingfisher (CMU, 2022): eight thrusters, four vectored horizontal (1, 4, 5, 8)
  and four vertical (2, 3, 6, 7). The team's dynamics parameters of 2023-02-27.
source: github.com/Tartan-AUV/TAUV-Packages @ c5e3ae5a (2023-02-27), kingfisher_description controller.yaml (dynamics); thrusters as problems/tauv_2022.yaml

mass: 30.0                    # kg
buoyancy_force: 302.54        # N: net weight -8.24 N (floats up)
cb_offset: {z: 0.0}           # m: the set puts the CB at the CG
added_mass: {surge: 0.0, sway: 0.0, heave: 0.0}         # kg
inertia: {roll: 10.0, pitch: 60.0, yaw: 60.0}            # kg m^2 (the set's moments Ixx Iyy Izz)
added_inertia: {roll: 0.0, pitch: 0.0, yaw: 0.0}         # kg m^2
drag:
  linear:      # N s/m (surge, sway, heave), N m s/rad (roll, pitch, yaw)
    {surge: 62.3844, sway: 83.1339, heave: 44.2445, roll: 0.0, pitch: 0.0, yaw: 0.0}
  quadratic:   # N s^2/m^2, N m s^2/rad^2
    {surge: 0.0, sway: 0.0, heave: 0.0, roll: 0.0, pitch: 0.0, yaw: 0.0}

thrusters:
  # TAM.yaml as the team wrote it (rows F1 F2 F3 tau1 tau2 tau3, columns thrusters 1..8).
  configuration:
    - [ 0.7071067811865398,  0.0,                  0.0,                  -0.7071067811865376,  0.707106781186547,   0.0,                  0.0,                  -0.7071067811865438]   # F1
    - [-0.7071067811865552,  0.0,                  0.0,                  -0.707106781186558,   0.707106781186548,   0.0,                  0.0,                   0.7071067811865509]   # F2
    - [ 0.0,                -1.0000000000000002,  -1.0000000000000002,    0.0,                 0.0,                -1.0,                 -1.0,                   0.0]                  # F3
    - [ 0.0,                -0.21308000000000005, -0.21308000000000005,   0.0,                 0.0,                 0.213083,             0.21308299999999997,   0.0]                  # tau1
    - [ 0.0,                 0.23876000000000003, -0.23876000000000008,   0.0,                 0.0,                 0.23875999999999994, -0.23876000000000003,   0.0]                  # tau2
    - [-0.46630156685347046, 0.0,                  0.0,                   0.4663015668534712,  0.4663015668534689,  0.0,                  0.0,                  -0.46630156685346946]  # tau3
  allocation: minimum_norm      # the pseudo-inverse of TAM, as the team's thruster manager allocates
  limits:
    source: >-
      The team's thrust polynomial (thrusters.yaml @ 43787b56) at 16 V, 1900 and 1100 us,
      rounded down: 48.76 N forward, 37.96 N reverse.
    forward: [48.76, 48.76, 48.76, 48.76, 48.76, 48.76, 48.76, 48.76]   # N
    reverse: [37.96, 37.96, 37.96, 37.96, 37.96, 37.96, 37.96, 37.96]   # N (magnitude)

# Effects the model includes (docs/spec.md section 6). The team's set has none.
effects: {}
