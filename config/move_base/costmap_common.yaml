# Loaded into both costmaps (global_costmap/, local_costmap/).
robot_radius: 0.2
transform_tolerance: 0.5
inflation_layer:
  inflation_radius: 0.4
  cost_scaling_factor: 5.0
static_layer:
  map_topic: /map
  subscribe_to_updates: false
