# Log map for the 2016 BlueROV pool runs of 2016-03-21 (act_3_4_test_2_..., act_1_2_5_6_test_1_...).
#
# Source: the bags of E. Ekelund and A. Aili's master's thesis (Linköping University, 2016),
#   github.com/MrEkelund/ExjobbROV, commit 3c48eba7, simulink/Estimation/bag/ (not shipped: no
#   licence is stated for the data). The day's layout, decoded from every message
#   (docs/import.md, "The 2016 BlueROV bags"): /rovio/thrusters PWM (us) of thrusters 1..6, about
#   2.3 messages a second, held; /sensor_fusion/states in DEGREES and in the order yaw, pitch, roll,
#   p, q, r (deg/s), depth (m, down), three accelerations. No pressure topic on this day.
# Every column is stamped with the bag's receive time. Usage:
#   odin-ocp import act_3_4_test_2_2016-03-21-15-06-06.bag --map problems/bluerov_2016_map_0321.yaml \
#       --vehicle problems/bluerov_2016.yaml --out runs/act_3_4
kind: log_map
name: bluerov_2016_0321
description: "2016 BlueROV pool runs of 03-21: PWM commands, fused attitude (deg, yaw first), gyro rates (deg/s), depth"
columns:
  pwm_1: {topic: /rovio/thrusters, field: data, index: 0, unit: us}
  pwm_2: {topic: /rovio/thrusters, field: data, index: 1, unit: us}
  pwm_3: {topic: /rovio/thrusters, field: data, index: 2, unit: us}
  pwm_4: {topic: /rovio/thrusters, field: data, index: 3, unit: us}
  pwm_5: {topic: /rovio/thrusters, field: data, index: 4, unit: us}
  pwm_6: {topic: /rovio/thrusters, field: data, index: 5, unit: us}
  phi:   {topic: /sensor_fusion/states, field: data, index: 2, unit: deg}
  theta: {topic: /sensor_fusion/states, field: data, index: 1, unit: deg}
  psi:   {topic: /sensor_fusion/states, field: data, index: 0, unit: deg}
  p:     {topic: /sensor_fusion/states, field: data, index: 3, unit: deg/s}
  q:     {topic: /sensor_fusion/states, field: data, index: 4, unit: deg/s}
  r:     {topic: /sensor_fusion/states, field: data, index: 5, unit: deg/s}
  z:     {topic: /sensor_fusion/states, field: data, index: 6, unit: m}
