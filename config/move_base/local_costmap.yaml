# A small rolling costmap for the local planner. Add an obstacle layer with the robot's sensors.
local_costmap:
  global_frame: odom
  robot_base_frame: base_link
  update_frequency: 5.0
  publish_frequency: 2.0
  rolling_window: true
  width: 4.0
  height: 4.0
  resolution: 0.05
  plugins:
    - {name: inflation_layer, type: "costmap_2d::InflationLayer"}
