<launch>
  <!-- Polytope map of the occupancy grid on $(arg map_topic). -->
  <arg name="map_topic" default="/map"/>
  <arg name="config" default="$(find polytope_planner)/config/poly_map_construct.yaml"/>
  <node pkg="polytope_planner" type="poly_map_construct" name="poly_map_construct" output="screen">
    <remap from="map" to="$(arg map_topic)"/>
    <rosparam command="load" file="$(arg config)"/>
  </node>
</launch>
