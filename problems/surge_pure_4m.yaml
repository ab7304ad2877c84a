kind: problem
name: surge_pure_4m
description: >-
  Pure surge 4 m, rest to rest, with the wrench box |F1| <= 15 N; the other wrench
  components hold every other degree of freedom at zero (F3 = net buoyancy).
  Exact optimum (SPEC section 4): T* = 17.957813 s, switch at 15.030366 s.
final: {x: 4}
pure: surge
controls:
  type: wrench
  box: {F1: [-15, 15]}
transcription: {intervals: 100, substeps: 1}
