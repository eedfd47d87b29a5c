<launch>
  <!-- move_base with polytope_planner's B-spline paths as global plans, runnable without a robot:
         roslaunch polytope_planner move_base.launch [map:=/path/map.yaml] [rviz:=true]
       then send a goal (rviz "2D Nav Goal", or /move_base_simple/goal, or the move_base action).
       The plan appears on /move_base/PolytopeGlobalPlanner/plan.
       Parts: a map (map_yaml_publisher, or map_server with use_map_server:=true), a fake robot
       (scripts/fake_localization_tf: map -> odom -> base_link from robot_x, robot_y, robot_yaw
       and /cmd_vel; fake_localization:=false on a real robot) with a simulated lidar
       (scripts/fake_laser_scan), bspline_path_planner_node, and
       move_base with base_global_planner polytope_planner/PolytopeGlobalPlanner
       (parameters in config/move_base/*.yaml). The planner node plans on the global costmap as
       the plugin publishes it in each makePlan (map_source costmap), so obstacle layers count. -->
  <arg name="map" default="" doc="map_server yaml; empty: the package's generated demo map"/>
  <arg name="use_map_server" default="false" doc="map_server (navigation) instead of map_yaml_publisher"/>
  <arg name="fake_localization" default="true"/>
  <arg name="robot_x" default="2.0"/>
  <arg name="robot_y" default="2.0"/>
  <arg name="robot_yaw" default="0.0"/>
  <arg name="robot_moves" default="true" doc="fake robot follows /cmd_vel"/>
  <arg name="fake_scan" default="$(arg fake_localization)" doc="simulated lidar on /scan"/>
  <arg name="planner_config" default="$(find polytope_planner)/config/bspline_path_planner.yaml"/>
  <arg name="config_dir" default="$(find polytope_planner)/config/move_base"/>
  <arg name="rviz" default="false"/>

  <!-- map on /map (latched) -->
  <node unless="$(arg use_map_server)" pkg="polytope_planner" type="map_yaml_publisher"
        name="map_server" output="screen">
    <param name="map_file" value="$(arg map)"/>
  </node>
  <node if="$(arg use_map_server)" pkg="map_server" type="map_server" name="map_server"
        args="$(arg map)" output="screen"/>

  <!-- no robot: fake localisation (map -> odom) and odometry (odom -> base_link) integrating
       /cmd_vel, starting at (robot_x, robot_y, robot_yaw); robot_moves:=false keeps it still -->
  <node if="$(arg fake_localization)" pkg="polytope_planner" type="fake_localization_tf"
        name="fake_localization_tf">
    <param name="x" value="$(arg robot_x)"/>
    <param name="y" value="$(arg robot_y)"/>
    <param name="yaw" value="$(arg robot_yaw)"/>
    <param name="simulate" value="$(arg robot_moves)"/>
  </node>

  <!-- a simulated lidar on the fake robot (/scan from the map's walls and the virtual
       obstacles on /fake_obstacles, jsk_recognition_msgs/PolygonArray) for the costmaps'
       obstacle layers; fake_scan:=false on a robot with a real lidar on /scan -->
  <node if="$(arg fake_scan)" pkg="polytope_planner" type="fake_laser_scan" name="fake_laser_scan"/>

  <!-- the planner move_base's plugin calls, on the costmap the plugin publishes
       (config/move_base/bspline_path_planner.yaml: map_source costmap); goals go to move_base only -->
  <node pkg="polytope_planner" type="bspline_path_planner_node" name="bspline_path_planner_node"
        output="screen">
    <rosparam command="load" file="$(arg planner_config)"/>
    <rosparam command="load" file="$(arg config_dir)/bspline_path_planner.yaml"/>
  </node>

  <node pkg="move_base" type="move_base" name="move_base" respawn="false" output="screen">
    <rosparam command="load" file="$(arg config_dir)/move_base.yaml"/>
    <rosparam command="load" file="$(arg config_dir)/costmap_common.yaml" ns="global_costmap"/>
    <rosparam command="load" file="$(arg config_dir)/costmap_common.yaml" ns="local_costmap"/>
    <rosparam command="load" file="$(arg config_dir)/global_costmap.yaml"/>
    <rosparam command="load" file="$(arg config_dir)/local_costmap.yaml"/>
  </node>

  <node if="$(arg rviz)" pkg="rviz" type="rviz" name="rviz"
        args="-d $(find polytope_planner)/config/polytope_planner.rviz"/>
</launch>
