kind: problem
name: bluerov2_surge_6dof
description: >-
  BlueROV2 Heavy: full 6-DOF surge 4 m, rest to rest, all eight T200 thrusters within
  their range at 16 V (51.43 N forward, 39.9 N reverse), every state free to move
  between the rest endpoints, |phi|, |theta| <= 60 deg.
vehicle: bluerov2_heavy.yaml
final: {x: 4}
controls: {type: thrusters}
attitude_bounds: {phi: 60, theta: 60}
transcription: {intervals: 100, substeps: 1}
