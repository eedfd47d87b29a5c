# bspline_path_planner_node: its parameters with their defaults (metres, seconds).
# Generated from the option tables (polytope_planner/options.py and
# polytope_planner/ros/params.py): edit those, then run
#   python -m polytope_planner.ros.params config
# --- polytope map, when the node builds its own (MapBuildOptions)
safety_offset: 0.2          # clearance o_p kept from every obstacle, m
# rdp_outer:                # RDP tolerance of the workspace boundary (None: half a cell), m
# rdp_inner:                # RDP tolerance of the obstacle boundaries (None: half a cell), m
min_obstacle_area: 0.0      # obstacle components smaller than this are ignored (0: none; unsafe near them), m^2
# min_region_area:          # eroded free regions smaller than this are dropped (None: 4 cells), m^2
unknown_as_obstacle: true   # unknown cells are obstacles
decomposition: hm           # convex partition: CDT + Hertel-Mehlhorn, or its triangles (hm | triangles)
free_space: exact           # free space: cell-centre contours offset by o_p + half a cell, or every obstacle cell square grown by exactly o_p (conservative) (contours | exact)
arc_tolerance: 0.004        # free_space exact: arcs around obstacle corners are approximated from outside, at most this far, m
join_style: mitre           # joins of the offset (mitre | round)
quad_segs: 4                # segments per quarter circle of round joins
# --- polytope sequence (SequenceOptions)
max_move: 1.0               # furthest a start or goal may be moved onto the polytope map (inf: no bound), m
goal_other_region: move     # a goal in another region: moved into the start's region, or an error (move | error)
rule: shortest              # the corridor holding the shortest path, or the portal-midpoint rule (shortest | midpoint)
move_margin: 1.0e-06        # how far inside its polytope a moved point is put, m
zone_tol: 1.0e-09           # a point this close to a polytope's half-spaces is inside it, m
# --- B-spline path (PathOptions)
degree: 3                   # B-spline degree d
method: bezier_guarantee    # how the control points are kept in the polytopes (bezier_guarantee | bezier_min | bspline_guarantee)
solver: ipopt               # QP back-end (ipopt | ipm | highs | piqp | pyomo_ipopt | pyomo_highs)
sample_spacing: 0.05        # spacing of the returned path points along the curve, m
time_limit: 1.0             # solver time limit; beyond it the algebraic feasible point is returned, s
tol: 1.0e-09                # solver tolerance (IPOPT tol)
margin: 1.0e-07             # half-spaces tightened by this against solver round-off, m
heading_min_length: 0.25    # length of the first / last leg along a heading (about the turning radius), m
intervals: length           # Bezier intervals: a fixed number per polytope, or in proportion to length (paper | length)
weighting: route            # int |z'|^2 per interval weighted by the inverse of its share of the route (closer to the shortest path), or uniform (the paper's objective) (route | uniform)
smoothing: 0.1              # curvature regulariser length l (0: the paper's objective), m
# max_curvature:            # curvature bound, 1 / turning radius (None: 1 / safety_offset; inf: no bound), 1/m
curvature_solver: auto      # QP back-end of the curvature attempts (repairs without a known feasible point, graded intervals; auto: piqp where it is installed, else ipm) (auto | ipopt | ipm | highs | piqp | pyomo_ipopt | pyomo_highs)
curvature_budget: 3.0       # curvature attempts after the first repair stop once the query has taken (1 + this) times as long as before them (inf: every attempt)
# --- node
global_frame: map           # frame of the published maps and plans when the grid has none
robot_base_frame: base_link # the robot's frame in tf
tf_timeout: 0.2             # longest wait for a tf lookup, s
map_source: map             # plan on the latched /map, or follow a costmap on costmap_topic and its _updates (move_base: costmap) (map | costmap)
costmap_topic: costmap      # map_source costmap: its full grids (nav_msgs/OccupancyGrid); the window updates (map_msgs/OccupancyGridUpdate) on this name + _updates
obstacle_cost: 254          # map_source costmap: cells of at least this cost (1..254) are obstacles (254: lethal only; the node keeps safety_offset itself, so the robot is not inflated twice)
costmap_timeout: 2.0        # longest wait of plan_path for the costmap version of its costmap_stamp (then status 42), s
max_cells: 25000000         # grids (map or costmap) with more cells are refused (the last good map is kept)
full_rebuild_updates: 100   # map_source costmap: after this many incrementally updated map versions, build the current grid's map in full in the background and swap it in if no newer version came meanwhile (resets the drift of chained updates; 0: not by count)
full_rebuild_period: 60.0   # map_source costmap: the same this long after the last full build, if the map was updated since (0: not by time), s
use_polytope_map_topic: false # take poly_map_construct's polytope map instead of building one
polytope_map_topic: poly_map_construct/polytope_map # topic of that polytope map
polytope_map_timeout: 3.0   # without that polytope map of the current grid by then, build our own, s
goal_topic: /move_base_simple/goal # goals to plan to and publish (rviz 2D Nav Goal); empty: none (under move_base, which takes the rviz goals itself: a parameter, so a node restarted with rosrun keeps it)
replan_on_map_change: false # plan the last goal again when a new map is ready
use_start_heading: false    # goals and make_plan leave along the robot's yaw (plan_path: per request)
use_goal_heading: false     # goals and make_plan arrive along the goal's yaw (plan_path: per request)
