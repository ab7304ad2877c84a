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
transcription: {intervals: 150, substeps: 1}
# The BlueROV2 turns fast (0.37 kg m^2 of pitch inertia against 6 N m from the vertical
# thrusters): the optimum tilts the vehicle against its attitude bounds to add the vertical
# thrusters' push, in arcs shorter than the default minimum dwell of 0.3 s.
schedule: {min_dwell: 0.05}
