kind: problem
name: bluerov2_surge_pure_4m
description: >-
  BlueROV2 Heavy: pure surge 4 m, rest to rest, with the wrench box |F1| <= 40 N; the
  other wrench components hold every other degree of freedom at zero (F3 = -0.981 N
  against the net weight). The exact optimum is the 1-DOF bang-bang motion of
  (13.5 + 6.36) kg against 13.7 u + 141 u|u| N: push 40 N, then brake 40 N.
vehicle: bluerov2_heavy.yaml
final: {x: 4}
pure: surge
controls:
  type: wrench
  box: {F1: [-40, 40]}
transcription: {intervals: 100, substeps: 1}
# The braking arc lasts under 0.1 s (the drag alone decelerates the vehicle at 2 m/s^2 at its
# 0.49 m/s terminal speed): the default minimum dwell of 0.3 s would merge it away.
schedule: {min_dwell: 0.05}
