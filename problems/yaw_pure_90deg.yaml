kind: problem
name: yaw_pure_90deg
description: Pure yaw by 90 deg, rest to rest, |tau3| <= 2 N m.
final: {psi: 90}
pure: yaw
controls:
  type: wrench
  box: {tau3: [-2, 2]}
transcription: {intervals: 100, substeps: 1}
