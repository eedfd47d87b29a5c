<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>polytope_planner</name>
  <version>0.1.0</version>
  <description>
    Global path planner for mobile robots: builds a map of convex polytopes from an occupancy
    grid, finds the shortest corridor of connected polytopes and plans a clamped B-spline whose
    equivalent Bezier control points are kept inside the polytopes (Nguyen et al., "Navigation
    with polytopes and B-spline path planner"). Includes ROS nodes and a nav_core plugin.
  </description>
  <maintainer email="dev@polytope-planner.invalid">polytope_planner developers</maintainer>
  <license>BSD-3-Clause</license>

  <buildtool_depend>catkin</buildtool_depend>
  <buildtool_depend condition="$ROS_PYTHON_VERSION == 3">python3-setuptools</buildtool_depend>

  <build_depend>message_generation</build_depend>
  <depend>std_msgs</depend>
  <depend>geometry_msgs</depend>
  <depend>nav_msgs</depend>
  <!-- OccupancyGridUpdate: the costmap's window updates (node and plugin) -->
  <depend>map_msgs</depend>
  <depend>roscpp</depend>
  <depend>pluginlib</depend>
  <depend>nav_core</depend>
  <depend>costmap_2d</depend>
  <depend>tf2_ros</depend>

  <exec_depend>message_runtime</exec_depend>
  <exec_depend>rospy</exec_depend>
  <exec_depend>visualization_msgs</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>jsk_recognition_msgs</exec_depend>
  <exec_depend>map_server</exec_depend>
  <exec_depend>move_base</exec_depend>
  <exec_depend>dwa_local_planner</exec_depend>
  <exec_depend>rviz</exec_depend>
  <!-- apt on Noetic, held at Ubuntu 20.04's versions (numpy 1.17.4, OpenCV 4.2.0, scipy 1.3.3,
       PyYAML 5.3.1, matplotlib 3.1.2) -->
  <exec_depend condition="$ROS_PYTHON_VERSION == 3">python3-numpy</exec_depend>
  <exec_depend condition="$ROS_PYTHON_VERSION == 3">python3-opencv</exec_depend>
  <exec_depend condition="$ROS_PYTHON_VERSION == 3">python3-scipy</exec_depend>
  <exec_depend condition="$ROS_PYTHON_VERSION == 3">python3-yaml</exec_depend>
  <exec_depend condition="$ROS_PYTHON_VERSION == 3">python3-matplotlib</exec_depend>
  <!-- pip keys (rosdep/polytope_planner.yaml; mapbox-earcut's is rosdistro's). Their versions are
       pinned in requirements-noetic.txt (rosdep pip keys cannot carry versions): on Noetic,
       `rosdep install` skips these four keys and the README's pip step installs them. shapely
       >= 2.0 (2.0.7), pyomo 6.8.2, cyipopt 1.2.0, mapbox-earcut 1.0.1. -->
  <exec_depend condition="$ROS_PYTHON_VERSION == 3">python3-shapely-pip</exec_depend>
  <exec_depend condition="$ROS_PYTHON_VERSION == 3">python3-pyomo-pip</exec_depend>
  <exec_depend condition="$ROS_PYTHON_VERSION == 3">python3-cyipopt-pip</exec_depend>
  <exec_depend condition="$ROS_PYTHON_VERSION == 3">python3-mapbox-earcut-pip</exec_depend>
  <!-- cyipopt has no wheel: the pip step compiles it against IPOPT with Cython < 3 (focal's
       cython3 is 0.29.14), a C compiler, the Python headers and pkg-config -->
  <depend>coinor-libipopt-dev</depend>
  <build_depend>build-essential</build_depend>
  <build_depend>pkg-config</build_depend>
  <build_depend condition="$ROS_PYTHON_VERSION == 3">python3-dev</build_depend>
  <build_depend condition="$ROS_PYTHON_VERSION == 3">cython3</build_depend>
  <build_depend condition="$ROS_PYTHON_VERSION == 3">python3-pip</build_depend>
  <build_depend condition="$ROS_PYTHON_VERSION == 3">python3-wheel</build_depend>

  <test_depend>rostest</test_depend>
  <!-- test_move_base_plan.cpp cancels move_base goals -->
  <test_depend>actionlib_msgs</test_depend>
  <test_depend>rosunit</test_depend>
  <test_depend condition="$ROS_PYTHON_VERSION == 3">python3-pytest</test_depend>
  <test_depend condition="$ROS_PYTHON_VERSION == 3">python3-hypothesis</test_depend>

  <export>
    <nav_core plugin="${prefix}/bgp_plugin.xml"/>
  </export>
</package>
