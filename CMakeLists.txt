cmake_minimum_required(VERSION 3.0.2)
project(polytope_planner)

find_package(catkin REQUIRED COMPONENTS
  message_generation
  std_msgs
  geometry_msgs
  nav_msgs
  map_msgs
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
  CATKIN_DEPENDS message_runtime std_msgs geometry_msgs nav_msgs map_msgs
)

# >>> C++ move_base bridge (owned by the bridge work; see src/cpp) >>>
# The service client (PlanServiceClient) needs only roscpp and the messages and is always
# built and tested. The move_base plugin (PolytopeGlobalPlanner) is built only when nav_core,
# costmap_2d and pluginlib are found (ROS Noetic, or a navigation source workspace underlay).
find_package(roscpp REQUIRED)
set(POLYTOPE_BRIDGE_WARNINGS -Wall -Wextra)

add_library(${PROJECT_NAME}_client src/cpp/plan_service_client.cpp src/cpp/costmap_publisher.cpp)
set_target_properties(${PROJECT_NAME}_client PROPERTIES CXX_STANDARD 14 CXX_STANDARD_REQUIRED ON)
target_compile_options(${PROJECT_NAME}_client PRIVATE ${POLYTOPE_BRIDGE_WARNINGS})
set(POLYTOPE_BRIDGE_INCLUDES include ${catkin_INCLUDE_DIRS} ${roscpp_INCLUDE_DIRS})
target_include_directories(${PROJECT_NAME}_client PRIVATE ${POLYTOPE_BRIDGE_INCLUDES})
target_link_libraries(${PROJECT_NAME}_client ${catkin_LIBRARIES} ${roscpp_LIBRARIES})
add_dependencies(${PROJECT_NAME}_client ${PROJECT_NAME}_generate_messages_cpp
  ${catkin_EXPORTED_TARGETS})

find_package(nav_core QUIET)
find_package(costmap_2d QUIET)
find_package(pluginlib QUIET)
if(nav_core_FOUND AND costmap_2d_FOUND AND pluginlib_FOUND)
  message(STATUS "polytope_planner: building the move_base plugin PolytopeGlobalPlanner "
    "(nav_core ${nav_core_VERSION})")
  add_library(polytope_global_planner src/cpp/polytope_global_planner.cpp)
  set_target_properties(polytope_global_planner PROPERTIES CXX_STANDARD 14 CXX_STANDARD_REQUIRED ON)
  target_compile_options(polytope_global_planner PRIVATE ${POLYTOPE_BRIDGE_WARNINGS})
  target_include_directories(polytope_global_planner PRIVATE ${POLYTOPE_BRIDGE_INCLUDES})
  # SYSTEM: -Wall -Wextra for our code, not for warnings inside the navigation headers
  target_include_directories(polytope_global_planner SYSTEM PRIVATE ${nav_core_INCLUDE_DIRS}
    ${costmap_2d_INCLUDE_DIRS} ${pluginlib_INCLUDE_DIRS})
  target_link_libraries(polytope_global_planner ${PROJECT_NAME}_client ${nav_core_LIBRARIES}
    ${costmap_2d_LIBRARIES} ${pluginlib_LIBRARIES})
  install(TARGETS polytope_global_planner
    ARCHIVE DESTINATION ${CATKIN_PACKAGE_LIB_DESTINATION}
    LIBRARY DESTINATION ${CATKIN_PACKAGE_LIB_DESTINATION}
    RUNTIME DESTINATION ${CATKIN_GLOBAL_BIN_DESTINATION})
else()
  message(STATUS "polytope_planner: nav_core/costmap_2d/pluginlib not found: the move_base plugin "
    "PolytopeGlobalPlanner is NOT built (only the nav_core-free service client is)")
endif()
install(TARGETS ${PROJECT_NAME}_client
  ARCHIVE DESTINATION ${CATKIN_PACKAGE_LIB_DESTINATION}
  LIBRARY DESTINATION ${CATKIN_PACKAGE_LIB_DESTINATION}
  RUNTIME DESTINATION ${CATKIN_GLOBAL_BIN_DESTINATION})
install(DIRECTORY include/${PROJECT_NAME}/
  DESTINATION ${CATKIN_PACKAGE_INCLUDE_DESTINATION})
install(FILES bgp_plugin.xml DESTINATION ${CATKIN_PACKAGE_SHARE_DESTINATION})
# robot stand-ins for launch/move_base.launch (fake localisation + integrated cmd_vel, lidar)
catkin_install_python(PROGRAMS scripts/fake_localization_tf scripts/fake_laser_scan
  DESTINATION ${CATKIN_PACKAGE_BIN_DESTINATION})

if(CATKIN_ENABLE_TESTING)
  find_package(rostest REQUIRED)
  # the client against an in-process mock service: success, status, timeout, down, raise
  add_rostest_gtest(test_bridge_client_mock test/rostest/bridge_client_mock.test
    test/cpp/test_plan_service_client_mock.cpp)
  # the client against the real bspline_path_planner_node
  add_rostest_gtest(test_bridge_client_node test/rostest/bridge_client_node.test
    test/cpp/test_plan_service_client_node.cpp)
  foreach(t test_bridge_client_mock test_bridge_client_node)
    set_target_properties(${t} PROPERTIES CXX_STANDARD 14 CXX_STANDARD_REQUIRED ON)
    target_compile_options(${t} PRIVATE ${POLYTOPE_BRIDGE_WARNINGS})
    target_include_directories(${t} PRIVATE ${POLYTOPE_BRIDGE_INCLUDES})
    target_link_libraries(${t} ${PROJECT_NAME}_client)
  endforeach()
  # the real move_base with the plugin: only where move_base is installed
  find_package(move_base QUIET)
  find_package(dwa_local_planner QUIET)  # the local planner of config/move_base/move_base.yaml
  if(TARGET polytope_global_planner AND move_base_FOUND AND dwa_local_planner_FOUND)
    add_rostest_gtest(test_bridge_move_base test/rostest/bridge_move_base.test
      test/cpp/test_move_base_plan.cpp)
    set_target_properties(test_bridge_move_base PROPERTIES CXX_STANDARD 14 CXX_STANDARD_REQUIRED ON)
    target_compile_options(test_bridge_move_base PRIVATE ${POLYTOPE_BRIDGE_WARNINGS})
    target_include_directories(test_bridge_move_base PRIVATE ${POLYTOPE_BRIDGE_INCLUDES})
    target_link_libraries(test_bridge_move_base ${PROJECT_NAME}_client)
    add_dependencies(test_bridge_move_base polytope_global_planner)
    # the live costmap: a box seen by the simulated lidar is avoided, then forgotten
    add_rostest(test/rostest/move_base_box.test DEPENDENCIES polytope_global_planner)
  else()
    message(STATUS "polytope_planner: move_base, dwa_local_planner or the plugin not available: rostest "
      "test/rostest/bridge_move_base.test and move_base_box.test are skipped")
  endif()
endif()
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
  # rostest is found by the bridge block above
  add_rostest(test/rostest/planner_nodes.test)
  add_rostest(test/rostest/planner_stress_short.test)
  add_rostest(test/rostest/planner_bad_input.test)
  add_rostest(test/rostest/planner_own_map.test)
  add_rostest(test/rostest/planner_costmap.test)
endif()
