name: bluerov2_rectangle
description: >-
  A pool-test rectangle for the BlueROV2 Heavy, like the seed's ad hoc rectangle for ODIN:
  F1 = 20 N 8 s, F2 = 20 N 7 s, F1 = -20 N 8 s, F2 = -20 N 7 s, with 2 s of no applied force
  after each leg; depth held (F3 = -0.981 N against the net weight). Run it with
  --vehicle problems/bluerov2_heavy.yaml.
kind: schedule
arcs:
  - {duration: 8, wrench: {F1: 20, F3: -0.981}}
  - {duration: 2, wrench: {F3: -0.981}}
  - {duration: 7, wrench: {F2: 20, F3: -0.981}}
  - {duration: 2, wrench: {F3: -0.981}}
  - {duration: 8, wrench: {F1: -20, F3: -0.981}}
  - {duration: 2, wrench: {F3: -0.981}}
  - {duration: 7, wrench: {F2: -20, F3: -0.981}}
  - {duration: 2, wrench: {F3: -0.981}}
