// nav_core::BaseGlobalPlanner plugin "polytope_planner/PolytopeGlobalPlanner": forwards move_base's
// planning requests to bspline_path_planner_node (see PlanServiceClient), with the costmap they
// are made on (see CostmapDiffPublisher).
//
// Parameters (read once in initialize(), private namespace ~/<name>/, e.g.
// /move_base/PolytopeGlobalPlanner/):
//   service_type (string, "plan_path"): plan_path (status + message on failure) or make_plan
//   service_name (string, "/bspline_path_planner_node/<service_type>")
//   timeout (double, 5.0 s): how long one request may take
//   tolerance (double, 0.0 m): how far the node may move the start or the goal (plan_path:
//       a larger start_moved / goal_moved, or a goal in another region, fails; make_plan:
//       sent as its goal tolerance), as global_planner's default_tolerance
//   publish_costmap (bool, true): publish the costmap in makePlan (the node needs map_source
//       costmap) and send its stamp (plan_path only: make_plan plans on the node's latest version)
//   safety_offset (double, -1 m): clearance sent with plan_path; < 0: the costmap's inscribed
//       radius plus safety_margin, 0: the node's own safety_offset
//   safety_margin (double, 0 m): added to the inscribed radius when safety_offset < 0
//   start_tolerance (double, -1 m): how far the node may move the start (if more than
//       tolerance); < 0: the safety offset (a robot that drifted within the offset of an
//       obstacle, not into it, gets the plan from the nearest free point, as global_planner
//       plans from such a start too)
//   check_frames (bool, true): start, goal and plan must be in the costmap's global frame
//   method (string, ""), use_start_heading (bool, false), use_goal_heading (bool, false):
//       passed to plan_path
//   keep_goal_orientation (bool, true): the last pose takes the goal's orientation
// Topics: ~<name>/plan (nav_msgs/Path): each plan, or an empty path after a failure;
//   ~<name>/costmap (nav_msgs/OccupancyGrid; a new subscriber gets the last version) and ~<name>/costmap_updates
//   (map_msgs/OccupancyGridUpdate): the costmap as of each makePlan, costmap_2d's values.
#ifndef POLYTOPE_PLANNER_POLYTOPE_GLOBAL_PLANNER_H
#define POLYTOPE_PLANNER_POLYTOPE_GLOBAL_PLANNER_H

#include <memory>
#include <string>
#include <vector>

#include <costmap_2d/costmap_2d_ros.h>
#include <geometry_msgs/PoseStamped.h>
#include <nav_core/base_global_planner.h>
#include <ros/ros.h>

#include "polytope_planner/costmap_publisher.h"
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
  costmap_2d::Costmap2DROS* costmap_ros_ = nullptr;
  std::unique_ptr<CostmapDiffPublisher> costmap_pub_;  ///< null: publish_costmap false
  std::unique_ptr<PlanServiceClient> client_;
  std::string init_error_;  ///< why initialize() failed, reported by makePlan()
  ros::Publisher plan_pub_;
  PlanResult last_result_;
};

}  // namespace polytope_planner

#endif  // POLYTOPE_PLANNER_POLYTOPE_GLOBAL_PLANNER_H
