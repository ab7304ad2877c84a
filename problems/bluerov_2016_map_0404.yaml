# Log map for the 2016 BlueROV pool runs of 2016-04-04 (test1_t3_t4_..., test1_roll_pitch_...,
# test1_all_...).
#
# Source: the bags of E. Ekelund and A. Aili's master's thesis (Linköping University, 2016),
#   github.com/MrEkelund/ExjobbROV, commit 3c48eba7, simulink/Estimation/bag/ (not shipped: no
#   licence is stated for the data). The day's layout, decoded from every message
#   (docs/import.md, "The 2016 BlueROV bags"): /rovio/thrusters PWM (us) of thrusters 1..6, about
#   4.9 messages a second, held; /sensor_fusion/states in radians: roll, pitch, yaw, p, q, r (rad/s),
#   depth (m, down, element 6 on this day, not 9), three accelerations. No pressure topic.
# Every column is stamped with the bag's receive time. Usage:
#   odin-ocp import test1_t3_t4_2016-04-04-14-57-52.bag --map problems/bluerov_2016_map_0404.yaml \
#       --vehicle problems/bluerov_2016.yaml --out runs/t3_t4
kind: log_map
name: bluerov_2016_0404
description: "2016 BlueROV pool runs of 04-04: PWM commands, fused attitude (rad), gyro rates (rad/s), depth (element 6)"
columns:
  pwm_1: {topic: /rovio/thrusters, field: data, index: 0, unit: us}
  pwm_2: {topic: /rovio/thrusters, field: data, index: 1, unit: us}
  pwm_3: {topic: /rovio/thrusters, field: data, index: 2, unit: us}
  pwm_4: {topic: /rovio/thrusters, field: data, index: 3, unit: us}
  pwm_5: {topic: /rovio/thrusters, field: data, index: 4, unit: us}
  pwm_6: {topic: /rovio/thrusters, field: data, index: 5, unit: us}
  phi:   {topic: /sensor_fusion/states, field: data, index: 0, unit: rad}
  theta: {topic: /sensor_fusion/states, field: data, index: 1, unit: rad}
  psi:   {topic: /sensor_fusion/states, field: data, index: 2, unit: rad}
  p:     {topic: /sensor_fusion/states, field: data, index: 3, unit: rad/s}
  q:     {topic: /sensor_fusion/states, field: data, index: 4, unit: rad/s}
  r:     {topic: /sensor_fusion/states, field: data, index: 5, unit: rad/s}
  z:     {topic: /sensor_fusion/states, field: data, index: 6, unit: m}
