# The 2016 BlueROV (Blue Robotics' original BlueROV, 2015/16): six T200 thrusters.
#
# Sources
#   E. Ekelund and A. Aili, "Modelling and control of a BlueROV", master's thesis, Linköping
#   University, 2016; repository github.com/MrEkelund/ExjobbROV, commit 3c48eba7
#   (3c48eba7c7f54fcc96d132ab6e6dd7c66142bd83), Documents/Master/sections/model.tex (the
#   allocation equations and lever arms) and parameterEstimation.tex, table "parameterConstants"
#   (the thesis's final values). The thrust curve is the thesis's
#   Documents/Master/sections/measuredthrust.txt, embedded below (81 rows). What the thesis
#   gives: docs/vehicle.md, "The 2016 BlueROV files".
#   The thesis writes damping as negative derivatives (K_p = -0.8842 ...); their magnitudes
#   enter here, as every vehicle file's drag does (docs/spec.md section 2).
#
# ASSUMPTIONS (the thesis gives no translational model: it identifies the angular rates only,
# and the real runs check only p, q, r and depth). To make the model complete:
#   added_mass: the mean of the BlueROV2 Heavy's three (problems/bluerov2_heavy.yaml) scaled by
#     the mass ratio 6.621 / 13.5 = 0.4904 (added mass goes with the displaced volume), 5.258 kg,
#     EQUAL in every axis: the thesis's angular model has no coupling from translation, and with
#     equal added masses the Munk moment M nu x nu of docs/spec.md section 2 vanishes, so the
#     rotation follows the thesis's equations exactly. (The Heavy's unequal 3.1 / 3.5 / 9.2 kg
#     moved the all-thruster runs' pitch-rate fit 3-6 points below the published model's.)
#   drag (surge, sway, heave): the BlueROV2 Heavy's scaled by the frontal-area ratio
#     0.4904^(2/3) = 0.6220.
# Gravity: the thesis uses g = 9.82 m/s^2, odin_ocp g = 9.81 (docs/spec.md section 2). The
#   vehicle is neutrally buoyant (the thesis assumes B = W), so buoyancy_force = m * 9.81 =
#   64.952 N; the restoring moment B z_B is then 0.1 % below the thesis's (65.018 N * |z_B|).
# Body frame at the centre of gravity, x forward, y starboard, z down (docs/spec.md section 1).
name: BlueROV 2016
description: >-
  The original Blue Robotics BlueROV (2016, Linköping University): six T200 thrusters,
  two front vertical (1, 2), one rear vertical (5), a horizontal pair (3, 4) and a lateral
  one (6). Angular model: the thesis's final parameters (table parameterConstants).
source: Ekelund and Aili (2016), "Modelling and control of a BlueROV", Linköping University; github.com/MrEkelund/ExjobbROV @ 3c48eba7, model.tex and parameterEstimation.tex

mass: 6.621                   # kg (thesis)
buoyancy_force: 64.952        # N: rho g V = m g at g = 9.81, neutrally buoyant (thesis: B = W)
cb_offset: {z: -0.042}       # m, z_B: the CB 4.2 cm above the CG (thesis)
# A_p, B_q, C_r of the thesis are the total (rigid body + added) inertia: all of it in
# 'inertia', none in 'added_inertia'.
inertia: {roll: 0.8337, pitch: 0.7987, yaw: 1.125}    # kg m^2 (A_p, B_q, C_r)
added_inertia: {roll: 0.0, pitch: 0.0, yaw: 0.0}
added_mass: {surge: 5.258, sway: 5.258, heave: 5.258}         # kg, ASSUMPTION (header): equal in every axis
drag:
  linear:      # N s/m (surge, sway, heave: ASSUMPTION, header); N m s (|K_p|, |M_q|, |N_r|, thesis)
    {surge: 8.52, sway: 0.0, heave: 20.52, roll: 0.8842, pitch: 0.8547, yaw: 1.028}
  quadratic:   # N s^2/m^2 (ASSUMPTION, header); N m s^2 (|K_p|p||, |M_q|q||, |N_r|r||, thesis)
    {surge: 87.69, sway: 134.95, heave: 118.16, roll: 0.6682, pitch: 0.3354, yaw: 1.0249}

thrusters:
  # wrench = configuration @ thrusts, columns thrusters 1..6 (thesis, model.tex):
  #   surge X = f3 + f4      sway Y = -f6     heave Z = -(f1 + f2 + f5)
  #   roll  K = ly1 f1 - ly2 f2 + lz6 f6     pitch M = lx1 f1 + lx2 f2 - lx5 f5
  #   yaw   N = ly3 f3 - ly4 f4
  # with lx1 = lx2 = 0.19 m, ly1 = ly2 = ly3 = ly4 = 0.11 m, lx5 = 0.17 m, lz6 = 0 m. (The
  # matrix printed in model.tex has inconsistent signs; these equations agree with the runs.)
  configuration:
    #  f1      f2      f3      f4      f5      f6
    - [ 0.0,    0.0,    1.0,    1.0,    0.0,    0.0 ]   # F1 (X)
    - [ 0.0,    0.0,    0.0,    0.0,    0.0,   -1.0 ]   # F2 (Y)
    - [-1.0,   -1.0,    0.0,    0.0,   -1.0,    0.0 ]   # F3 (Z)
    - [ 0.11,  -0.11,   0.0,    0.0,    0.0,    0.0 ]   # tau1 (K): ly1, -ly2; lz6 = 0
    - [ 0.19,   0.19,   0.0,    0.0,   -0.17,   0.0 ]   # tau2 (M): lx1, lx2, -lx5
    - [ 0.0,    0.0,    0.11,  -0.11,   0.0,    0.0 ]   # tau3 (N): ly3, -ly4
  allocation: minimum_norm
  limits:
    source: >-
      The measured curve's ends: 49.9531 N forward at u = +1 (1900 us) and 40.0788 N reverse
      at u = -1 (1100 us), rounded down.
    forward: [49.953, 49.953, 49.953, 49.953, 49.953, 49.953]   # N
    reverse: [40.078, 40.078, 40.078, 40.078, 40.078, 40.078]   # N (magnitude)
  commands:
    # One measured curve for every thruster: thrust (N) against the normalised command
    # u = (PWM - 1500) / 400, dead band |u| <= 0.05 (exactly 0 N), asymmetric. The battery
    # voltage was not logged: no 'voltage', and export needs (and takes) no --voltage.
    tables:
      - &measured
        command: normalised
        source: Ekelund and Aili (2016), measuredthrust.txt (ExjobbROV @ 3c48eba7)
        curve:   # [u, thrust N]
          - [-1.0000, -40.0788]
          - [-0.9750, -40.0788]
          - [-0.9500, -40.0337]
          - [-0.9250, -37.5428]
          - [-0.9000, -36.6092]
          - [-0.8750, -35.4971]
          - [-0.8500, -33.7623]
          - [-0.8250, -32.3835]
          - [-0.8000, -31.2263]
          - [-0.7750, -29.9809]
          - [-0.7500, -28.5128]
          - [-0.7250, -27.6234]
          - [-0.7000, -26.5554]
          - [-0.6750, -24.7765]
          - [-0.6500, -23.1751]
          - [-0.6250, -22.1522]
          - [-0.6000, -21.3510]
          - [-0.5750, -19.5280]
          - [-0.5500, -18.4600]
          - [-0.5250, -17.3480]
          - [-0.5000, -16.1025]
          - [-0.4750, -14.6345]
          - [-0.4500, -13.0781]
          - [-0.4250, -12.1877]
          - [-0.4000, -10.9874]
          - [-0.3750, -10.0528]
          - [-0.3500,  -8.8966]
          - [-0.3250,  -7.7404]
          - [-0.3000,  -6.8058]
          - [-0.2750,  -6.0497]
          - [-0.2500,  -5.1151]
          - [-0.2250,  -4.2698]
          - [-0.2000,  -3.4696]
          - [-0.1750,  -2.7135]
          - [-0.1500,  -1.8682]
          - [-0.1250,  -1.1121]
          - [-0.1000,  -0.5335]
          - [-0.0750,  -0.2667]
          - [-0.0500,   0.0000]
          - [-0.0250,   0.0000]
          - [ 0.0000,   0.0000]
          - [ 0.0250,   0.0000]
          - [ 0.0500,   0.0000]
          - [ 0.0750,   0.5786]
          - [ 0.1000,   1.1121]
          - [ 0.1250,   1.8240]
          - [ 0.1500,   2.5801]
          - [ 0.1750,   3.4255]
          - [ 0.2000,   4.0923]
          - [ 0.2250,   5.1151]
          - [ 0.2500,   6.2272]
          - [ 0.2750,   7.0284]
          - [ 0.3000,   8.2739]
          - [ 0.3250,   9.2526]
          - [ 0.3500,  10.8089]
          - [ 0.3750,  12.2328]
          - [ 0.4000,  13.6558]
          - [ 0.4250,  14.9904]
          - [ 0.4500,  16.4585]
          - [ 0.4750,  17.7039]
          - [ 0.5000,  19.2161]
          - [ 0.5250,  20.5508]
          - [ 0.5500,  21.7521]
          - [ 0.5750,  23.6644]
          - [ 0.6000,  24.7324]
          - [ 0.6250,  26.4221]
          - [ 0.6500,  27.7126]
          - [ 0.6750,  29.6249]
          - [ 0.7000,  31.3156]
          - [ 0.7250,  32.8729]
          - [ 0.7500,  33.8065]
          - [ 0.7750,  34.2517]
          - [ 0.8000,  37.0534]
          - [ 0.8250,  38.6549]
          - [ 0.8500,  39.2776]
          - [ 0.8750,  41.1458]
          - [ 0.9000,  42.9257]
          - [ 0.9250,  44.7938]
          - [ 0.9500,  47.1062]
          - [ 0.9750,  48.0408]
          - [ 1.0000,  49.9531]
      - *measured
      - *measured
      - *measured
      - *measured
      - *measured

effects: {}
