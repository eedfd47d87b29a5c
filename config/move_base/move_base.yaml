# move_base with polytope_planner's B-spline paths as its global plans.
# In an existing robot's move_base configuration, this line is the one to set:
base_global_planner: polytope_planner/PolytopeGlobalPlanner
base_local_planner: dwa_local_planner/DWAPlannerROS

planner_frequency: 1.0     # Hz: replan while driving, so that new obstacles on the costmap are avoided
planner_patience: 10.0     # s; more than PolytopeGlobalPlanner/timeout
controller_frequency: 5.0
controller_patience: 5.0
max_planning_retries: 1
oscillation_timeout: 0.0
recovery_behavior_enabled: true
clearing_rotation_allowed: false
shutdown_costmaps: false
# the recoveries clear the lidar's layer (costmap_common.yaml names it obstacle_layer)
conservative_reset:
  layer_names: [obstacle_layer]
aggressive_reset:
  layer_names: [obstacle_layer]

# The plugin's parameters (private namespace ~/PolytopeGlobalPlanner/, read once at start-up).
PolytopeGlobalPlanner:
  service_type: plan_path          # plan_path (status + message on failure) | make_plan
  # service_name: default /bspline_path_planner_node/<service_type>
  timeout: 5.0                     # s for one plan request (above the node's costmap_timeout)
  tolerance: 0.0                   # m the node may move the start or goal (plan_path: else the plan
                                   # fails, also for a goal in another region; make_plan: its tolerance)
  publish_costmap: true            # the costmap of each makePlan on ~costmap(_updates), its stamp sent
  safety_offset: -1.0              # m sent with plan_path; < 0: the costmap's inscribed radius + safety_margin
  safety_margin: 0.15              # m; a local planner checks its footprint against cells and needs
                                   # room to follow a plan (0: the plan may pass at the inscribed radius)
  start_tolerance: -1.0            # m the start may be moved; < 0: the safety offset (the robot drifted
                                   # within it of an obstacle: plan from the nearest free point)
  check_frames: true               # start, goal and plan in the global costmap's frame
  method: ""                       # "": the node's default
  use_start_heading: false
  use_goal_heading: false
  keep_goal_orientation: true      # the last pose takes the goal's orientation

# The local planner: DWA (dwa_local_planner), tuned for the fake robot of launch/move_base.launch
# (a unicycle that follows /cmd_vel exactly); tune the limits for a real robot.
DWAPlannerROS:
  max_vel_x: 0.4
  min_vel_x: 0.0
  max_vel_y: 0.0
  min_vel_y: 0.0
  max_vel_trans: 0.4
  min_vel_trans: 0.05
  max_vel_theta: 1.0
  min_vel_theta: 0.3
  acc_lim_x: 1.0
  acc_lim_y: 0.0
  acc_lim_theta: 2.0
  xy_goal_tolerance: 0.15
  yaw_goal_tolerance: 0.2
  sim_time: 1.5
  vx_samples: 10
  vy_samples: 1
  vth_samples: 20
  path_distance_bias: 32.0     # follow the global plan closely: it is the certified one
  goal_distance_bias: 16.0
  occdist_scale: 0.05
  forward_point_distance: 0.2
  oscillation_reset_dist: 0.05
