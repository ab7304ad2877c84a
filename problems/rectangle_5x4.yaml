kind: problem
name: rectangle_5x4
description: >-
  The seed's "calculated rectangle": 5 m of surge, 4 m of sway, 5 m back, 4 m back,
  each leg a minimum-time pure motion with |F1|, |F2| <= 13 N (the ad hoc
  rectangle's force), at rest at every corner with 3 s of hold between legs.
rest: 3
controls:
  type: wrench
  box: {F1: 13, F2: 13}
transcription: {intervals: 100, substeps: 1}
legs:
  - {pure: surge, final: {x: 5}}
  - {pure: sway, final: {x: 5, y: 4}}
  - {pure: surge, final: {x: 0, y: 4}}
  - {pure: sway, final: {x: 0, y: 0}}
