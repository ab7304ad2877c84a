# Log map for the pool runs of the 2016 BlueROV (six T200 thrusters), Linköping University.
#
# Source: E. Ekelund and A. Aili, "Modelling and control of a BlueROV", master's thesis,
#   Linköping University, 2016; bags from the public repository MrEkelund/ExjobbROV on GitHub,
#   commit 3c48eba7 (2016-06-09), simulink/Estimation/bag/*.bag. The bags are NOT shipped with
#   odin_ocp (no licence is stated for the data): fetch them from that repository.
# What the topics hold (decoded from every message; docs/import.md):
#   /rovio/thrusters            std_msgs/UInt16MultiArray, PWM (us) of thrusters 1..6 as sent to the
#                               ESCs, about 4.5 messages a second: held until the next message
#   /sensor_fusion/states       std_msgs/Float64MultiArray at about 210 Hz: roll, pitch, yaw (rad),
#                               p, q, r (rad/s, bias-corrected gyro), three gyro biases, depth (m, down)
#   /rovio/water_pressure/data  std_msgs/Float32, gauge pressure (Pa), about 11 Hz
# The same map reads the bags of 2016-05-25 (the same layout; their topics are written without the
# leading slash, rovio/thrusters, which is the same topic). The other days have their own maps:
# bluerov_2016_map_0321.yaml, bluerov_2016_map_0404.yaml.
# Every column is stamped with the bag's receive time. Usage:
#   odin-ocp import yaw_2_2016-04-18-13-46-47.bag --map problems/bluerov_2016_map.yaml --out runs/yaw_2
kind: log_map
name: bluerov_2016
description: "2016 BlueROV pool runs (ExjobbROV bags): PWM commands, fused attitude, gyro rates, depth"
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
  z:     {topic: /sensor_fusion/states, field: data, index: 9, unit: m}
  # The pressure sensor's own depth, kept beside the fused z under its own name (a column the
  # run format does not know is kept and ignored): gauge pressure / (rho g), the thesis's g.
  depth_pressure: {topic: /rovio/water_pressure/data, field: data, unit: Pa, rho: 1000, g: 9.82}
