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
  /// goal tolerance (m), sent with make_plan only
  double tolerance = 0.0;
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
/// nav_core adapter sets it to the costmap's global frame when check_frames is true).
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
  /// pose the goal's orientation.
  PlanResult plan(const geometry_msgs::PoseStamped& start, const geometry_msgs::PoseStamped& goal) const;

  /// Is the service advertised right now? (no waiting)
  bool serviceExists() const;

private:
  PlanResult callPlanPath(const geometry_msgs::PoseStamped& start, const geometry_msgs::PoseStamped& goal) const;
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
