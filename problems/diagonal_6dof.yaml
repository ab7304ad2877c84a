kind: problem
name: diagonal_6dof
description: >-
  6-DOF diagonal move, rest to rest: 3 m in x, 2 m in y, 1 m down, all eight
  thrusters within the vehicle's limits, |phi|, |theta| <= 60 deg.
final: {x: 3, y: 2, z: 1}
controls: {type: thrusters}
attitude_bounds: {phi: 60, theta: 60}
transcription: {intervals: 100, substeps: 1}
