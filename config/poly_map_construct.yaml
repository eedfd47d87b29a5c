# poly_map_construct: its parameters with their defaults (metres, seconds).
# Generated from the option tables (polytope_planner/options.py and
# polytope_planner/ros/params.py): edit those, then run
#   python -m polytope_planner.ros.params config
# --- polytope map (MapBuildOptions)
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
# --- node
global_frame: map           # frame of the published maps and plans when the grid has none
robot_base_frame: base_link # the robot's frame in tf
tf_timeout: 0.2             # longest wait for a tf lookup, s
robot_pose_source: tf       # source of the robot's position, whose region is the primary one (none: the largest) (tf | none)
