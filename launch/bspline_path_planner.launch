<launch>
  <!-- B-spline path planner: goals from rviz (/move_base_simple/goal), services make_plan and
       plan_path. With use_polytope_map_topic it reuses poly_map_construct's polytope map. -->
  <arg name="map_topic" default="/map"/>
  <arg name="config" default="$(find polytope_planner)/config/bspline_path_planner.yaml"/>
  <arg name="use_polytope_map_topic" default="false"/>
  <node pkg="polytope_planner" type="bspline_path_planner_node" name="bspline_path_planner_node"
        output="screen">
    <remap from="map" to="$(arg map_topic)"/>
    <rosparam command="load" file="$(arg config)"/>
    <param name="use_polytope_map_topic" value="$(arg use_polytope_map_topic)"/>
  </node>
</launch>
