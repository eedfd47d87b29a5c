<?xml version="1.0"?>
<package format="3">
  <name>jsk_recognition_msgs</name>
  <version>1.2.17</version>
  <description>
    Wire-compatible subset of jsk_recognition_msgs (PolygonArray only), used by
    polytope_planner's set-up where the upstream package is not installed. Same definition,
    same md5sum as upstream's.
  </description>
  <maintainer email="dev@polytope-planner.invalid">polytope_planner developers</maintainer>
  <license>BSD</license>
  <buildtool_depend>catkin</buildtool_depend>
  <build_depend>message_generation</build_depend>
  <depend>std_msgs</depend>
  <depend>geometry_msgs</depend>
  <exec_depend>message_runtime</exec_depend>
</package>
