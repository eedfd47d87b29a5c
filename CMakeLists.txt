cmake_minimum_required(VERSION 3.0.2)
project(polytope_planner)

find_package(catkin REQUIRED COMPONENTS
  message_generation
  std_msgs
  geometry_msgs
  nav_msgs
)

catkin_python_setup()

add_message_files(FILES
  Polytope.msg
  Portal.msg
  PolytopeMap.msg
)
add_service_files(FILES
  PlanPath.srv
)
generate_messages(DEPENDENCIES std_msgs geometry_msgs nav_msgs)

catkin_package(
  CATKIN_DEPENDS message_runtime std_msgs geometry_msgs nav_msgs
)

# >>> C++ move_base bridge (owned by the bridge work; see src/cpp) >>>
# <<< C++ move_base bridge <<<

#############
## Install ##
#############
catkin_install_python(PROGRAMS
  scripts/poly_map_construct
  scripts/bspline_path_planner_node
  scripts/map_yaml_publisher
  scripts/polytope-plan
  scripts/static_tf_publisher
  DESTINATION ${CATKIN_PACKAGE_BIN_DESTINATION}
)
install(DIRECTORY launch config
  DESTINATION ${CATKIN_PACKAGE_SHARE_DESTINATION}
)

#############
## Testing ##
#############
if(CATKIN_ENABLE_TESTING)
  find_package(rostest REQUIRED)
  add_rostest(test/rostest/planner_nodes.test)
endif()
