<launch>
  <!-- Demo: a map (default: the package's own generated demo map), both nodes, a static robot
       pose in tf, rviz. Click "2D Pose Estimate" to move the start, "2D Nav Goal" to plan. -->
  <arg name="map" default="" doc="map_server yaml; empty: the package's generated demo map"/>
  <arg name="rviz" default="true"/>
  <arg name="robot_x" default="0.6"/>
  <arg name="robot_y" default="3.6"/>
  <arg name="robot_yaw" default="0.0"/>
  <arg name="publish_robot_tf" default="true"/>

  <node pkg="polytope_planner" type="map_yaml_publisher" name="map_server" output="screen">
    <param name="map_file" value="$(arg map)"/>
  </node>
  <node if="$(arg publish_robot_tf)" pkg="polytope_planner" type="static_tf_publisher"
        name="robot_pose_tf" args="$(arg robot_x) $(arg robot_y) $(arg robot_yaw) map base_link"/>

  <include file="$(find polytope_planner)/launch/poly_map_construct.launch"/>
  <include file="$(find polytope_planner)/launch/bspline_path_planner.launch">
    <arg name="use_polytope_map_topic" value="true"/>
  </include>

  <node if="$(arg rviz)" pkg="rviz" type="rviz" name="rviz"
        args="-d $(find polytope_planner)/config/polytope_planner.rviz"/>
</launch>
