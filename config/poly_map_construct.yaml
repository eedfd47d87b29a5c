# poly_map_construct: documented defaults (metres). Loaded by launch/poly_map_construct.launch.
# --- polytope map (polytope_planner.map_builder.MapBuildOptions)
safety_offset: 0.2          # o_p: clearance kept from every obstacle, m
# rdp_outer: 0.025          # RDP tolerance of the workspace boundary, m (unset: half a cell)
# rdp_inner: 0.025          # RDP tolerance of the obstacles, m (unset: half a cell)
min_obstacle_area: 0.0      # obstacles enclosing less area are ignored, m^2
# min_region_area: 0.01     # free regions smaller than this are dropped, m^2 (unset: 4 cells)
unknown_as_obstacle: true   # unknown cells (-1) are obstacles
decomposition: hm           # hm (triangulation + Hertel-Mehlhorn) | triangles
join_style: mitre           # offset joins: mitre | round
quad_segs: 4                # segments per quarter circle of round joins
# --- node
robot_pose_source: tf       # tf: the robot's region is the primary one | none: the largest
global_frame: map
robot_base_frame: base_link
tf_timeout: 0.2             # s
