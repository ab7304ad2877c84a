kind: problem
name: surge_6dof_4m
description: >-
  Full 6-DOF surge 4 m, rest to rest: all eight thrusters within the vehicle's
  limits (12 N forward, 10 N reverse, assumed), every state free to move between the
  rest endpoints, |phi|, |theta| <= 60 deg.
final: {x: 4}
controls: {type: thrusters}
attitude_bounds: {phi: 60, theta: 60}
transcription: {intervals: 100, substeps: 1}
