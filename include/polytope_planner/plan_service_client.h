// Client of bspline_path_planner_node's planning services, independent of nav_core.
//
// It needs only roscpp and the message packages, so it builds (and is tested) where the
// navigation stack is not installed; the nav_core plugin PolytopeGlobalPlanner is a thin
// adapter on top of it.
#ifndef POLYTOPE_PLANNER_PLAN_SERVICE_CLIENT_H
#define POLYTOPE_PLANNER_PLAN_SERVICE_CLIENT_H

#include <string>
#include <vector>

#include <geometry_msgs/PoseStamped.h>
#include <ros/node_handle.h>
#include <ros/time.h>

namespace polytope_planner
{
/// Which service of bspline_path_planner_node is called.
enum class ServiceType
{
  PlanPath,  ///< polytope_planner/PlanPath: status code and message on failure
  MakePlan,  ///< nav_msgs/GetPlan: empty plan on failure, no reason given
};

/// "plan_path" or "make_plan".
std::string toString(ServiceType type);

/// Why a plan request failed.
enum class PlanFailure
{
  None,                ///< success
  InvalidRequest,      ///< start/goal frame does not match the expected frame
  ServiceUnavailable,  ///< service not advertised or its node not reachable
  Timeout,             ///< no answer within the timeout
  CallFailed,          ///< connection lost or the service handler raised
  PlannerStatus,       ///< plan_path answered with a non-zero status
  EmptyPlan,           ///< the service answered with no poses
  InvalidPlan,         ///< the returned path is in another frame than expected
  PointMoved,          ///< plan_path moved the start or the goal by more than the tolerance
  GoalOtherRegion,     ///< plan_path: the goal is in a region the start cannot reach
};

/// Short name of a failure ("timeout", "service_unavailable", ...).
std::string toString(PlanFailure failure);

/// How to reach the planner; read once from parameters by loadPlanServiceConfig().
struct PlanServiceConfig
{
  ServiceType type = ServiceType::PlanPath;
  /// resolved service name
  std::string service_name = "/bspline_path_planner_node/plan_path";
  /// seconds to wait for the answer, > 0
  double timeout = 5.0;
  /// how far (m) the node may move the goal (make_plan: sent as its tolerance) or the start
  /// or the goal (plan_path: a larger start_moved / goal_moved fails; sent as max_move when
  /// > 0, else the node's max_move bounds its search)
  double tolerance = 0.0;
  /// plan_path only: how far (m) the node may move the start, if more than `tolerance`: a robot
  /// whose centre drifted within the safety offset of an obstacle is not inside it, and the
  /// plan from the nearest free point is what it needs (global_planner plans from such a start
  /// too: it clears the robot's cell); the nav_core adapter sets the safety offset here
  double start_tolerance = 0.0;
  /// plan_path only: clearance (m) the node keeps from obstacles; 0 = the node's
  /// safety_offset (the nav_core adapter puts the costmap's inscribed radius here)
  double safety_offset = 0.0;
  /// expected frame of start, goal and plan; "" = no check
  std::string frame_id;
  /// plan_path only: "" = the node's default method
  std::string method;
  /// plan_path only: leave along the start's yaw / arrive along the goal's yaw
  bool use_start_heading = false;
  bool use_goal_heading = false;
  /// the last pose takes the goal's orientation (as navfn and global_planner do)
  bool keep_goal_orientation = true;
};

/// Reads a PlanServiceConfig from the private namespace `nh` (see README):
/// service_type (plan_path | make_plan), service_name (default
/// /bspline_path_planner_node/<service_type>; relative names resolve in the node's namespace),
/// timeout, tolerance, method, use_start_heading, use_goal_heading, keep_goal_orientation. frame_id is left empty (the
/// nav_core adapter sets it to the costmap's global frame when check_frames is true), so is safety_offset (the
/// adapter's parameter of that name: the costmap's inscribed radius by default).
/// Throws std::invalid_argument naming the parameter and the bad value.
PlanServiceConfig loadPlanServiceConfig(const ros::NodeHandle& nh);

/// Outcome of one request; the reason is kept, not just a bool.
struct PlanResult
{
  bool ok = false;
  PlanFailure failure = PlanFailure::None;
  std::string reason;  ///< human-readable, names the service; empty when ok
  int status = -1;     ///< plan_path status (0 = OK); -1 when no status was received
  std::vector<geometry_msgs::PoseStamped> plan;
  double length = 0.0;   ///< metres along the plan's positions
  double elapsed = 0.0;  ///< wall seconds spent in the request
  ros::Time map_stamp;   ///< plan_path: stamp of the map version the plan was made on
  double start_moved = 0.0;  ///< plan_path: metres the node moved the start (0: not moved)
  double goal_moved = 0.0;   ///< plan_path: metres the node moved the goal
  bool goal_other_region = false;  ///< plan_path: the goal is not reachable from the start
};

/// Calls the planner service with a timeout. Stateless between calls: each request opens a
/// fresh connection, so a restarted planner node is picked up without reconnect logic. On
/// timeout the connection is dropped, which releases the waiting thread (the Python handler
/// itself runs to completion and its answer is discarded).
class PlanServiceClient
{
public:
  explicit PlanServiceClient(PlanServiceConfig config);

  const PlanServiceConfig& config() const { return config_; }

  /// Plans from start to goal. Checks that both are in config().frame_id (when set), fills
  /// empty frame ids of the returned poses with the path's frame, replaces invalid (zero)
  /// orientations by the direction of travel and, with keep_goal_orientation, gives the last
  /// pose the goal's orientation. plan_path: `costmap_stamp` (non-zero) asks the node for the
  /// costmap version of that stamp or later; a start or goal moved by more than
  /// config().tolerance, or a goal in another region, is a failure.
  PlanResult plan(const geometry_msgs::PoseStamped& start, const geometry_msgs::PoseStamped& goal,
                  const ros::Time& costmap_stamp = ros::Time()) const;

  /// Is the service advertised right now? (no waiting)
  bool serviceExists() const;

private:
  PlanResult callPlanPath(const geometry_msgs::PoseStamped& start, const geometry_msgs::PoseStamped& goal,
                          const ros::Time& costmap_stamp) const;
  PlanResult callMakePlan(const geometry_msgs::PoseStamped& start, const geometry_msgs::PoseStamped& goal) const;
  void finishPlan(PlanResult& result, const std::string& path_frame, const geometry_msgs::PoseStamped& goal) const;

  PlanServiceConfig config_;
};

/// Frame ids compare equal ignoring a leading '/' (tf2 style).
bool sameFrame(const std::string& a, const std::string& b);

/// Sum of the distances between consecutive positions (x, y, z).
double pathLength(const std::vector<geometry_msgs::PoseStamped>& plan);

}  // namespace polytope_planner

#endif  // POLYTOPE_PLANNER_PLAN_SERVICE_CLIENT_H
