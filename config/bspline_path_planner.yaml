# bspline_path_planner_node: documented defaults (metres, seconds).
# Loaded by launch/bspline_path_planner.launch.
# --- polytope map, when the node builds its own (see config/poly_map_construct.yaml)
safety_offset: 0.2
min_obstacle_area: 0.0
unknown_as_obstacle: true
decomposition: hm
join_style: mitre
quad_segs: 4
# --- polytope sequence (polytope_planner.sequence.SequenceOptions)
max_move: 1.0               # furthest a start/goal is moved onto the free space, m
goal_other_region: move     # move | error: a goal in a region the start cannot reach
rule: shortest              # shortest (exact corridor) | midpoint (the seed's rule)
move_margin: 1.0e-06        # a moved point ends this far inside its polytope, m
zone_tol: 1.0e-09           # point-in-polytope tolerance, m
# --- B-spline path (polytope_planner.path_planner.PathOptions)
degree: 3                   # 1..5
method: bezier_guarantee    # bezier_guarantee | bezier_min | bspline_guarantee
solver: ipopt               # ipopt | ipm | highs | pyomo_ipopt | pyomo_highs
sample_spacing: 0.05        # spacing of the path poses, m
time_limit: 1.0             # s; beyond it the algebraic feasible path is returned
tol: 1.0e-09                # solver tolerance
margin: 1.0e-07             # half-spaces tightened by this, m (round-off stays inside)
intervals: paper            # paper | length (extra intervals where the corridor is long)
heading_min_length: 0.25    # leg along a start/goal heading, m (about the turning radius)
smoothing: 0.1              # corner rounding scale of the int |z''|^2 regulariser, m (0: off)
# --- node
global_frame: map
robot_base_frame: base_link
tf_timeout: 0.2             # s
use_polytope_map_topic: false   # true: take poly_map_construct's map instead of building
polytope_map_topic: poly_map_construct/polytope_map
polytope_map_timeout: 3.0       # s; without that polytope map by then, build our own
replan_on_map_change: false     # re-plan the last goal when a new map arrives
use_start_heading: false        # leave along the robot's yaw
use_goal_heading: false         # arrive along the goal's yaw
