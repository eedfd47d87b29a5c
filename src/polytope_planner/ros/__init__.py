"""ROS 1 adapter of the polytope_planner core: the only subpackage that imports rospy.

The nodes (``poly_map_construct``, ``bspline_path_planner``, ``map_yaml_publisher``) are thin:
read their parameters once (:mod:`.params`), convert messages (:mod:`.conversions`), call the
core, and turn every failure into response data. :mod:`.frames` holds their tf lookups and
:mod:`.worker` the background map builder.
"""
