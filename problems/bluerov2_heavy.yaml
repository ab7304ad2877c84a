# BlueROV2 Heavy (Blue Robotics): eight T200 thrusters in the "vectored 6DOF" Heavy frame.
#
# Sources
#   Rigid body and hydrodynamics: M. von Benzon, F. Sorensen, E. Uth, J. Jouffroy, J. Liniger,
#     S. Pedersen, "An Open-Source Benchmark Simulator: Control of a BlueROV2 Underwater Robot",
#     J. Mar. Sci. Eng. 10(12), 1898 (2022), Appendix Table A1 (CC BY 4.0). The table gives the
#     added-mass and damping derivatives as negative numbers; their magnitudes enter here,
#     exactly as ODIN's M_f, D1 and D2 do (docs/spec.md section 2).
#   Thruster configuration: the ArduSub "vectored 6DOF" Heavy frame matrix as used by
#     ArduSub-based controllers (e.g. after Wu 2018).
#   Thrust against PWM: Blue Robotics, "T200 Public Performance Data 10-20V September 2019"
#     workbook, one sheet per supply voltage, shipped with odin_ocp unchanged (data/t200/).
#   Limits: the T200 table at 16 V (the "14.8 V" 4S battery under load), see thrusters.limits.
# Body frame at the centre of gravity, x forward, y starboard, z down (docs/spec.md section 1).
# docs/vehicle.md walks through this file field by field.
name: BlueROV2 Heavy
description: >-
  Blue Robotics BlueROV2 with the Heavy configuration kit: 8 T200 thrusters, four
  vectored horizontal and four vertical. Parameters from von Benzon et al. (2022), Table A1.
source: von Benzon et al. (2022), J. Mar. Sci. Eng. 10, 1898, Table A1; ArduSub Heavy frame; Blue Robotics T200 data

mass: 13.5                    # kg
buoyancy_force: 131.454       # rho g V = 1000 kg/m^3 * 9.81 m/s^2 * 0.0134 m^3, N (net weight +0.981 N: sinks slowly)
cb_offset: {z: -0.01}         # m, CG -> CB (r_B = (0, 0, -0.01) m): CB 1 cm above CG
added_mass: {surge: 6.36, sway: 7.12, heave: 18.68}           # kg (|X_udot|, |Y_vdot|, |Z_wdot|)
inertia: {roll: 0.26, pitch: 0.23, yaw: 0.37}                 # kg m^2 (I_x, I_y, I_z)
added_inertia: {roll: 0.189, pitch: 0.135, yaw: 0.222}        # kg m^2 (|K_pdot|, |M_qdot|, |N_rdot|)
drag:
  linear:      # N s/m (|X_u|, |Y_v|, |Z_w|), N m s/rad (|K_p|, |M_q|, |N_r|)
    {surge: 13.7, sway: 0.0, heave: 33.0, roll: 0.0, pitch: 0.8, yaw: 0.0}
  quadratic:   # N s^2/m^2 (|X_uu|, |Y_vv|, |Z_ww|), N m s^2/rad^2 (|K_pp|, |M_qq|, |N_rr|)
    {surge: 141.0, sway: 217.0, heave: 190.0, roll: 1.19, pitch: 0.47, yaw: 1.5}

thrusters:
  # wrench = configuration @ thrusts: rows F1 F2 F3 tau1 tau2 tau3, columns thrusters 1..8,
  # force (N) and moment (N m) per newton of positive (PWM above 1500 us) thrust.
  # Thrusters 1-4 are the horizontal ones at (+-0.156, +-0.111, 0.085) m, 45 deg to the
  # x axis (0.1888 = 0.707 (0.156 + 0.111)); 5-8 the vertical ones at (+-0.12, +-0.218, 0) m.
  # The published matrix neglects the 8.5 cm by which the horizontal thrusters sit below the
  # CG (it would add roll and pitch moments of 0.06 N m per newton): kept as published.
  configuration:
    - [ 0.707,   0.707,   0.707,   0.707,   0.0,      0.0,      0.0,      0.0    ]   # F1
    - [-0.707,   0.707,   0.707,  -0.707,   0.0,      0.0,      0.0,      0.0    ]   # F2
    - [ 0.0,     0.0,     0.0,     0.0,    -1.0,      1.0,      1.0,     -1.0    ]   # F3
    - [ 0.0,     0.0,     0.0,     0.0,    -0.21805, -0.21805,  0.21805,  0.21805]   # tau1
    - [ 0.0,     0.0,     0.0,     0.0,    -0.12,     0.12,    -0.12,     0.12   ]   # tau2
    - [-0.1888,  0.1888, -0.1888,  0.1888,  0.0,      0.0,      0.0,      0.0    ]   # tau3
  allocation: minimum_norm      # wrench -> thrusts by the pseudo-inverse of the matrix
  limits:
    source: >-
      The T200 table at 16 V (thrusters.commands.voltage): at most 5.245 kgf = 51.436 N
      forward (1900 us) and 4.069 kgf = 39.908 N reverse (1100 us), rounded down. At a
      lower supply voltage the thrusters give less: `odin-ocp export --voltage V` refuses
      a thrust the table cannot give at V.
    forward: [51.43, 51.43, 51.43, 51.43, 51.43, 51.43, 51.43, 51.43]   # N
    reverse: [39.9, 39.9, 39.9, 39.9, 39.9, 39.9, 39.9, 39.9]           # N (magnitude)
  commands:
    # Thrust against PWM pulse width (us) at 10, 12, ... 20 V supply (docs/spec.md section 12):
    # linear in the pulse width within one voltage's table, linear in the voltage between the
    # two nearest tables; 1500 us is zero thrust (the dead band spans about +-30 us).
    voltage: 16                 # V: the supply voltage the limits above assume
    tables:
      - &t200
        dataset: t200           # Blue Robotics' measured T200 tables, shipped with odin_ocp
      - *t200
      - *t200
      - *t200
      - *t200
      - *t200
      - *t200
      - *t200

# Effects the model includes (docs/spec.md section 6). The published model has none.
effects: {}
