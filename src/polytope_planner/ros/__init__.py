"""ROS 1 adapters of the polytope_planner core: message conversions and thin nodes.

This subpackage is the only one that imports rospy.
"""
