kind: problem
name: bench_surge_6dof
description: >-
  Benchmark (benchmarks/solve.py): rest-to-rest 4 m surge, every thruster
  |gamma_i| <= 5 N, |phi|, |theta| <= 1.2 rad, N = 100, one RK4 step per interval,
  final state exact.
final: {x: 4}
controls: {type: thrusters, limit: 5}
attitude_bounds: {phi: 1.2 rad, theta: 1.2 rad}
transcription: {intervals: 100, substeps: 1}
