kind: problem
name: bluerov_2016_yaw_180
description: >-
  2016 BlueROV: pure yaw by 180 deg in minimum time, rest to rest, with the six thrusters as
  controls. Only the horizontal pair turns the vehicle without surge (f3 = -f4, since
  X = f3 + f4 must stay 0), so the reverse limit of 40.078 N bounds both: the exact optimum
  is the 1-DOF bang-bang motion of C_r = 1.125 kg m^2 against 1.028 r + 1.0249 r|r| N m with
  N = +-0.22 * 40.078 = +-8.817 N m.
vehicle: bluerov_2016.yaml
final: {psi: 180}
pure: yaw
controls: {type: thrusters}
transcription: {intervals: 100, substeps: 1}
# The braking arc lasts 0.24 s (the damping helps brake): the default minimum dwell of
# 0.3 s would merge it away.
schedule: {min_dwell: 0.1}
