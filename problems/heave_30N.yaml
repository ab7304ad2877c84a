name: heave_30N
description: >-
  Seed's pure heave (Fig. 2): F3 = 30 N for 5 s, then depth hold (F3 = 6.5445 N,
  the net buoyancy) for 20 s. Open loop, from rest.
kind: schedule
arcs:
  - {duration: 5, wrench: {F3: 30}}
  - {duration: 20, wrench: {F3: 6.5445}}
