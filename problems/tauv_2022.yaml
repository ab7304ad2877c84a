# Tartan AUV "Kingfisher" (Carnegie Mellon University, 2022): eight thrusters, four vectored
# horizontal and four vertical. The parameter set the team had in use on the test day of its
# 2022-12-01 pool runs (github.com/Tartan-AUV/TAUV-Playground, commit d9405b8c, model-identification/data/bags-12-01-22/; problems/tauv_2022_map.yaml; docs/tutorial.md chapter 5).
#
# Sources
#   Dynamics: the team's controller.yaml, `dynamics:` block, repository
#     github.com/Tartan-AUV/TAUV-Packages, commit 43787b56 (43787b56dd94fe64b679ed3da773c2835d07918b,
#     2022-11-30), src/packages/tauv_config/kingfisher_description/controller.yaml:
#     mass 30 kg, volume 31 at water_density 1.0 (31 kg of displaced water: net weight -9.81 N),
#     centre of gravity = centre of buoyancy = (0, 0, 0), moments Ixx Iyy Izz 10 60 60 kg m^2,
#     linear damping 10 10 10 0 0 0, quadratic damping 0, added mass 10 10 10 0 0 0.
#   Thrusters: TAM.yaml of the same commit (identical at every later commit up to the HEAD
#     92eaeab5): the thruster allocation
#     matrix, rows x y z roll pitch yaw of the body frame (x forward, y starboard, z down, as
#     odin_ocp's), one column per thruster. Thrusters 2, 3, 6, 7 are the vertical ones, 1, 4, 5, 8
#     the horizontal ones at 45 deg (their lines of action pass 0.330 m from the origin).
#   Limits: the team's thrust polynomial (thrusters.yaml of the same commit, thrust in N against
#     supply voltage and PWM) at its default_battery_voltage 16 V and the full 1900 / 1100 us:
#     48.76 N forward, 37.96 N reverse (the driver's own clamps, 60 / 45 N, lie beyond them).
#   The state estimator's DVL offset (state_estimation.yaml of the same commit), for a model of the
#     DVL's velocity: (-0.16256, 0, 0.110236) m from the origin; not a field of this file.
# Neither the run data nor the team's repository states a
# licence: this file stays in odin_ocp's repository and is not shipped in the package (setup.py).
#
# ASSUMED (the team's set does not say):
#   - the body frame's origin, where TAM.yaml's moments are taken, is the centre of gravity
#     (the set puts the CG and the CB there);
#   - the moments of inertia are the total (rigid body and added) ones: the set's rotational added
#     masses are 0, so added_inertia is 0.
# What the set gives and a model may find unphysical, kept as published: no rotational damping
# (linear and quadratic 0) and no righting moment (the CB at the CG): rotation driven by the
# commanded torques alone is undamped. The team's three later sets (commits c5e3ae5a, 9d08b1fb,
# 92eaeab5 of TAUV-Packages) are not files here.
name: TAUV Kingfisher 2022
description: >-
  Tartan AUV's Kingfisher (CMU, 2022): eight thrusters, four vectored horizontal (1, 4, 5, 8)
  and four vertical (2, 3, 6, 7). The team's dynamics parameters in use on 2022-11-30.
source: github.com/Tartan-AUV/TAUV-Packages @ 43787b56 (2022-11-30), kingfisher_description controller.yaml (dynamics), TAM.yaml, thrusters.yaml

mass: 30.0                    # kg
buoyancy_force: 304.11        # N: 31 kg of displaced water * 9.81 m/s^2 (net weight -9.81 N: floats up)
cb_offset: {z: 0.0}           # m: the set puts the CB at the CG
added_mass: {surge: 10.0, sway: 10.0, heave: 10.0}      # kg
inertia: {roll: 10.0, pitch: 60.0, yaw: 60.0}            # kg m^2 (the set's moments Ixx Iyy Izz)
added_inertia: {roll: 0.0, pitch: 0.0, yaw: 0.0}         # kg m^2
drag:
  linear:      # N s/m (surge, sway, heave), N m s/rad (roll, pitch, yaw)
    {surge: 10.0, sway: 10.0, heave: 10.0, roll: 0.0, pitch: 0.0, yaw: 0.0}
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
