kind: problem
name: heave_pure_2p3m
description: >-
  Pure heave: dive 2.3 m (z positive down), rest to rest, -30 N <= F3 <= 30 N. The
  vehicle is positively buoyant, so it pushes with 30 - 6.5445 N and brakes with 36.5445 N.
final: {z: 2.3}
pure: heave
controls:
  type: wrench
  box: {F3: [-30, 30]}
transcription: {intervals: 100, substeps: 1}
