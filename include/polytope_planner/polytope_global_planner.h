// nav_core::BaseGlobalPlanner plugin "polytope_planner/PolytopeGlobalPlanner": forwards move_base's
// planning requests to bspline_path_planner_node (see PlanServiceClient).
//
// Parameters (read once in initialize(), private namespace ~/<name>/, e.g.
// /move_base/PolytopeGlobalPlanner/):
//   service_type (string, "plan_path"): plan_path (status + message on failure) or make_plan
//   service_name (string, "/bspline_path_planner_node/<service_type>")
//   timeout (double, 5.0 s): how long one request may take
//   tolerance (double, 0.0 m): goal tolerance, sent with make_plan only
//   check_frames (bool, true): start, goal and plan must be in the costmap's global frame
//   method (string, ""), use_start_heading (bool, false), use_goal_heading (bool, false):
//       passed to plan_path
//   keep_goal_orientation (bool, true): the last pose takes the goal's orientation
// Topics: ~<name>/plan (nav_msgs/Path): each plan, or an empty path after a failure.
#ifndef POLYTOPE_PLANNER_POLYTOPE_GLOBAL_PLANNER_H
#define POLYTOPE_PLANNER_POLYTOPE_GLOBAL_PLANNER_H

#include <memory>
#include <string>
#include <vector>

#include <costmap_2d/costmap_2d_ros.h>
#include <geometry_msgs/PoseStamped.h>
#include <nav_core/base_global_planner.h>
#include <ros/ros.h>

#include "polytope_planner/plan_service_client.h"

namespace polytope_planner
{
class PolytopeGlobalPlanner : public nav_core::BaseGlobalPlanner
{
public:
  PolytopeGlobalPlanner() = default;
  PolytopeGlobalPlanner(const std::string& name, costmap_2d::Costmap2DROS* costmap_ros);

  void initialize(std::string name, costmap_2d::Costmap2DROS* costmap_ros) override;

  bool makePlan(const geometry_msgs::PoseStamped& start, const geometry_msgs::PoseStamped& goal,
                std::vector<geometry_msgs::PoseStamped>& plan) override;

  /// cost: length of the plan in metres.
  bool makePlan(const geometry_msgs::PoseStamped& start, const geometry_msgs::PoseStamped& goal,
                std::vector<geometry_msgs::PoseStamped>& plan, double& cost) override;

  /// The outcome of the latest makePlan() (reason kept for callers and tests).
  const PlanResult& lastResult() const { return last_result_; }

private:
  void publishPlan(const std::vector<geometry_msgs::PoseStamped>& plan);

  std::string name_;
  std::string log_name_ = "PolytopeGlobalPlanner";  ///< private namespace, prefixes messages
  std::string global_frame_;
  std::unique_ptr<PlanServiceClient> client_;
  std::string init_error_;  ///< why initialize() failed, reported by makePlan()
  ros::Publisher plan_pub_;
  PlanResult last_result_;
};

}  // namespace polytope_planner

#endif  // POLYTOPE_PLANNER_POLYTOPE_GLOBAL_PLANNER_H
