kind: problem
name: tauv_2022_surge_4m
description: >-
  Tartan AUV Kingfisher (2022): pure surge 4 m, rest to rest, with the wrench box |F1| <= 30 N
  (the 2022 controller's max_wrench); the other wrench components hold every other degree of
  freedom at zero. With the team's test-day parameters (tauv_2022.yaml: 40 kg against 10 N s/m)
  the vehicle reaches 1.6 m/s; a vehicle fitted to the pool runs (docs/tutorial.md, "The
  translation of a real vehicle") takes about three times as long.
vehicle: tauv_2022.yaml
final: {x: 4}
pure: surge
controls:
  type: wrench
  box: {F1: [-30, 30]}
transcription: {intervals: 100, substeps: 1}
schedule: {min_dwell: 0.05}
