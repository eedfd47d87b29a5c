# move_base with polytope_planner's B-spline paths as its global plans.
# In an existing robot's move_base configuration, this line is the one to set:
base_global_planner: polytope_planner/PolytopeGlobalPlanner
base_local_planner: base_local_planner/TrajectoryPlannerROS

planner_frequency: 0.0     # plan once per goal (and again when the controller gives up)
planner_patience: 10.0     # s; more than PolytopeGlobalPlanner/timeout
controller_frequency: 5.0
controller_patience: 5.0
max_planning_retries: 1
oscillation_timeout: 0.0
recovery_behavior_enabled: true
clearing_rotation_allowed: false
shutdown_costmaps: false

# The plugin's parameters (private namespace ~/PolytopeGlobalPlanner/, read once at start-up).
PolytopeGlobalPlanner:
  service_type: plan_path          # plan_path (status + message on failure) | make_plan
  # service_name: default /bspline_path_planner_node/<service_type>
  timeout: 5.0                     # s for one plan request
  tolerance: 0.0                   # m, sent with make_plan only (plan_path: the node's max_move)
  check_frames: true               # start, goal and plan in the global costmap's frame
  method: ""                       # "": the node's default
  use_start_heading: false
  use_goal_heading: false
  keep_goal_orientation: true      # the last pose takes the goal's orientation

# The local planner that ships with move_base; tune for the robot.
TrajectoryPlannerROS:
  max_vel_x: 0.4
  min_vel_x: 0.1
  max_vel_theta: 1.0
  min_in_place_vel_theta: 0.4
  acc_lim_x: 1.0
  acc_lim_theta: 2.0
  holonomic_robot: false
  xy_goal_tolerance: 0.15
  yaw_goal_tolerance: 0.2
  sim_time: 1.5
  meter_scoring: true
  path_distance_bias: 0.8
  goal_distance_bias: 0.6
  occdist_scale: 0.01
