name: surge_15N
description: >-
  Seed's surge experience: F1 = 15 N for 15 s ("ODIN moves about 4 m"), then 15 s
  of coasting, depth held throughout (F3 = 6.5445 N).
kind: schedule
arcs:
  - {duration: 15, wrench: {F1: 15, F3: 6.5445}}
  - {duration: 15, wrench: {F3: 6.5445}}
