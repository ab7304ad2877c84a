name: rectangle_adhoc
description: >-
  Seed's ad hoc rectangle (Fig. 4): F1 = 13 N 15 s, F2 = 13 N 12 s, F1 = -13 N 15 s,
  F2 = -13 N 12 s, with 3 s of no applied force after each leg; depth held.
kind: schedule
arcs:
  - {duration: 15, wrench: {F1: 13, F3: 6.5445}}
  - {duration: 3, wrench: {F3: 6.5445}}
  - {duration: 12, wrench: {F2: 13, F3: 6.5445}}
  - {duration: 3, wrench: {F3: 6.5445}}
  - {duration: 15, wrench: {F1: -13, F3: 6.5445}}
  - {duration: 3, wrench: {F3: 6.5445}}
  - {duration: 12, wrench: {F2: -13, F3: 6.5445}}
  - {duration: 3, wrench: {F3: 6.5445}}
