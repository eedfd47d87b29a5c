# Loaded into both costmaps (global_costmap/, local_costmap/).
robot_radius: 0.2              # the inscribed radius: PolytopeGlobalPlanner's default safety offset
transform_tolerance: 0.5
static_layer:
  map_topic: /map
  subscribe_to_updates: false
# the robot's lidar (scripts/fake_laser_scan on the fake robot; a real LaserScan on a robot)
obstacle_layer:
  observation_sources: scan
  scan:
    data_type: LaserScan
    topic: /scan
    sensor_frame: base_link
    marking: true
    clearing: true
    inf_is_valid: true         # "no return" beams clear the cells they cross
    obstacle_range: 2.5        # m: returns nearer than this mark obstacles
    raytrace_range: 3.0        # m: beams clear free space up to this
    min_obstacle_height: -0.1
    max_obstacle_height: 2.0
inflation_layer:
  inflation_radius: 0.4
  cost_scaling_factor: 5.0
