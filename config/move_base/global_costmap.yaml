# The global costmap: its global_frame is the frame the plugin checks start, goal and plan
# against. PolytopeGlobalPlanner plans on bspline_path_planner_node's polytope map (built from
# /map), not on this costmap's cells.
global_costmap:
  global_frame: map
  robot_base_frame: base_link
  update_frequency: 1.0
  publish_frequency: 0.5
  plugins:
    - {name: static_layer, type: "costmap_2d::StaticLayer"}
    - {name: inflation_layer, type: "costmap_2d::InflationLayer"}
