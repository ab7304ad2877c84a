kind: problem
name: surge_pure_4m_thrusters
description: >-
  Pure surge 4 m with the eight thrusters (vehicle limits) as controls: the
  thrusters must also hold every other degree of freedom at zero. The 6-DOF surge
  (surge_6dof_4m) is compared with this one.
final: {x: 4}
pure: surge
controls: {type: thrusters}
transcription: {intervals: 100, substeps: 1}
