name: bluerov2_heave
description: >-
  A dive for the BlueROV2 Heavy, like ODIN's heave_30N: F3 = 40 N (down) for 4 s, then
  16 s of depth hold (F3 = -0.981 N against the net weight). About 1.3 m deep. Run it with
  --vehicle problems/bluerov2_heavy.yaml.
kind: schedule
arcs:
  - {duration: 4, wrench: {F3: 40}}
  - {duration: 16, wrench: {F3: -0.981}}
