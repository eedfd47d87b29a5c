# The global costmap (static map + the lidar's obstacles + inflation): its global_frame is the
# frame of start, goal and plan. PolytopeGlobalPlanner publishes this costmap in each makePlan
# and bspline_path_planner_node plans on its lethal cells (map_source costmap), eroded by the
# safety offset (by default the inscribed radius, robot_radius); the inflation layer's lower
# costs are for the local planner. publish_frequency does not matter to the planner.
global_costmap:
  global_frame: map
  robot_base_frame: base_link
  update_frequency: 5.0
  publish_frequency: 1.0       # for rviz only: the plugin sends the costmap itself
  track_unknown_space: true    # the map's unknown cells stay unknown (255), as on /map: the node
                               # takes them for obstacles (unknown_as_obstacle) instead of free space
  plugins:
    - {name: static_layer, type: "costmap_2d::StaticLayer"}
    - {name: obstacle_layer, type: "costmap_2d::ObstacleLayer"}
    - {name: inflation_layer, type: "costmap_2d::InflationLayer"}
