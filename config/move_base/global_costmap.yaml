# The global costmap: PolytopeGlobalPlanner plans on it (static map + the lidar's obstacles +
# inflation) as it stands when move_base calls makePlan; its global_frame is the frame of
# start, goal and plan. Cells at lethal cost are the obstacles the polytope map keeps the
# safety offset (by default the inscribed radius, robot_radius) from; the inflation layer's
# lower costs are for the local planner.
global_costmap:
  global_frame: map
  robot_base_frame: base_link
  update_frequency: 5.0
  publish_frequency: 1.0       # for rviz only: the plugin sends the costmap itself
  plugins:
    - {name: static_layer, type: "costmap_2d::StaticLayer"}
    - {name: obstacle_layer, type: "costmap_2d::ObstacleLayer"}
    - {name: inflation_layer, type: "costmap_2d::InflationLayer"}
