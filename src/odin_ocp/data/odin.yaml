# ODIN, the University of Hawaii's spherical AUV (Chyba et al., OMAE2007-29061).
# Hydrodynamic values: the seed's Table 1, SI units. Frames and thruster numbering:
# shared docs/spec.md sections 1-3 (thrusters 1-4 horizontal, 5-8 vertical).
name: ODIN
description: >-
  Spherical AUV, 65 cm hull, eight thrusters (four horizontal, four vertical).
  Model of OMAE2007-29061 eqs. 1-2 with the net weight made explicit.
source: OMAE2007-29061, Table 1 and eqs. 3-4

mass: 126.55                  # kg
buoyancy_force: 1248.0        # rho g V, N (net weight -6.5445 N: positively buoyant)
cb_offset: {z: -0.01}         # m, CG -> CB in the body frame: CB 1 cm above CG
added_mass: {surge: 70.0, sway: 70.0, heave: 70.0}          # kg
inertia: {roll: 5.46, pitch: 5.29, yaw: 5.72}               # kg m^2
added_inertia: {roll: 0.0, pitch: 0.0, yaw: 0.0}            # kg m^2
drag:
  linear:      # N s/m (surge, sway, heave), N m s (roll, pitch, yaw)
    {surge: 35.789, sway: 35.7953, heave: 31.1602, roll: 18.9379, pitch: 18.9379, yaw: 16.8545}
  quadratic:   # N s^2/m^2, N m s^2
    {surge: 36.836, sway: 36.8312, heave: 34.8251, roll: 35.4235, pitch: 34.4235, yaw: 31.5264}

thrusters:
  # Thruster configuration matrix (docs/spec.md section 3): wrench = configuration @ thrusts,
  # rows F1 F2 F3 tau1 tau2 tau3, one column per thruster (1-4 horizontal, 5-8 vertical).
  # It holds the seed's two thrust control matrices: TCM_h in rows F1, F2, tau3 of
  # columns 1-4, TCM_v in rows F3, tau1, tau2 of columns 5-8.
  configuration:
    - [-0.707,  0.707,   0.707, -0.707,   0.0,      0.0,      0.0,      0.0]      # F1
    - [ 0.707,  0.707,  -0.707, -0.707,   0.0,      0.0,      0.0,      0.0]      # F2
    - [ 0.0,    0.0,     0.0,    0.0,    -1.0,     -1.0,     -1.0,     -1.0]      # F3
    - [ 0.0,    0.0,     0.0,    0.0,    -0.26989, -0.26989,  0.26989,  0.26989]  # tau1
    - [ 0.0,    0.0,     0.0,    0.0,     0.26989, -0.26989, -0.26989,  0.26989]  # tau2
    - [ 0.4816, -0.4816, 0.4816, -0.4816, 0.0,      0.0,      0.0,      0.0]      # tau3
  allocation: minimum_norm      # the pseudo-inverse of each TCM (docs/spec.md section 3)
  limits:
    assumption: >-
      ASSUMED, not from the seed (which gives no thrust limits): every thruster
      delivers up to 12 N forward and 10 N reverse. This makes the seed's runs
      feasible: 30 N of heave needs 7.5 N reverse on each vertical thruster,
      15 N of surge 5.3 N on each horizontal one.
    forward: [12.0, 12.0, 12.0, 12.0, 12.0, 12.0, 12.0, 12.0]   # N
    reverse: [10.0, 10.0, 10.0, 10.0, 10.0, 10.0, 10.0, 10.0]   # N (magnitude)
  model:
    assumption: >-
      ASSUMED, not measured: the seed says each thruster's voltage-to-thrust map
      is piecewise linear and unique, but does not publish it. These tables have
      the usual shape of a brushed thruster (a near dead band around 0 V, a
      stronger forward than reverse branch) and span the thrust limits above.
      Replace them with your bench-test tables.
    tables:
      - &thruster_table
        volts:  [-5.0, -4.0, -3.0, -2.0, -1.0, -0.4, 0.0, 0.4, 1.0, 2.0, 3.0, 4.0, 5.0]
        thrust: [-10.0, -7.6, -5.1, -2.7, -0.8, -0.1, 0.0, 0.1, 0.9, 3.2, 6.2, 9.0, 12.0]
      - *thruster_table
      - *thruster_table
      - *thruster_table
      - *thruster_table
      - *thruster_table
      - *thruster_table
      - *thruster_table

# Effects the model includes (docs/spec.md section 6). The nominal ODIN has none.
effects: {}
