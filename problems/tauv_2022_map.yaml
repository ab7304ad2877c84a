kind: log_map
name: tauv_2022
topics:
  navigation_state: {time: header.stamp}
  wrench: {rate: 50}
columns:
  F1:   {topic: wrench, field: force.x, unit: N}
  F2:   {topic: wrench, field: force.y, unit: N}
  F3:   {topic: wrench, field: force.z, unit: N}
  tau1: {topic: wrench, field: torque.x, unit: N m}
  tau2: {topic: wrench, field: torque.y, unit: N m}
  tau3: {topic: wrench, field: torque.z, unit: N m}
  x:     {topic: navigation_state, field: position.x, unit: m}
  y:     {topic: navigation_state, field: position.y, unit: m}
  z:     {topic: navigation_state, field: position.z, unit: m}
  phi:   {topic: navigation_state, field: orientation.x, unit: rad}
  theta: {topic: navigation_state, field: orientation.y, unit: rad}
  psi:   {topic: navigation_state, field: orientation.z, unit: rad}
  u:     {topic: navigation_state, field: velocity.x, unit: m/s, changes_only: true}
  v:     {topic: navigation_state, field: velocity.y, unit: m/s, changes_only: true}
  w:     {topic: navigation_state, field: velocity.z, unit: m/s, changes_only: true}
