# bspline_path_planner_node under move_base (launch/move_base.launch loads this after
# config/bspline_path_planner.yaml): plan on the global costmap exactly as PolytopeGlobalPlanner
# publishes it in each makePlan, not on /map, so obstacle and keep-out layers count.
map_source: costmap
# the plugin's private namespace (move_base's node name / the plugin's name); for rviz goals
# without the plugin, remap to costmap_2d's own publisher: /move_base/global_costmap/costmap
costmap_topic: /move_base/PolytopeGlobalPlanner/costmap
# lethal cells only: the node erodes the free space by the safety offset itself (the plugin
# sends the costmap's inscribed radius), so the robot is not inflated twice
obstacle_cost: 254
costmap_timeout: 2.0       # s; keep PolytopeGlobalPlanner/timeout above it plus a plan
# the incremental map of the changing costmap is built in full in the background (and swapped
# in if no newer costmap came meanwhile) after this many versions or seconds: resets the drift
full_rebuild_updates: 100
full_rebuild_period: 60.0  # s
# rviz goals go to move_base only (a parameter, not a remap: a node restarted with rosrun keeps it)
goal_topic: ""
