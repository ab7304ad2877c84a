kind: problem
name: sway_pure_4m
description: >-
  Pure sway 4 m, rest to rest, |F2| <= 15 N; every other degree of freedom held at zero.
final: {y: 4}
pure: sway
controls:
  type: wrench
  box: {F2: [-15, 15]}
transcription: {intervals: 100, substeps: 1}
