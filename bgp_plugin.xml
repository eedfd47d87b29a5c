<library path="lib/libpolytope_global_planner">
  <class name="polytope_planner/PolytopeGlobalPlanner" type="polytope_planner::PolytopeGlobalPlanner"
         base_class_type="nav_core::BaseGlobalPlanner">
    <description>
      Global planner that forwards move_base's requests to bspline_path_planner_node
      (service plan_path or make_plan) and returns its B-spline path, which stays inside
      convex polytopes of the free space; it publishes the global costmap as of each request
      (full grid or changed window) for the node to plan on.
    </description>
  </class>
</library>
