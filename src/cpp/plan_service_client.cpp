// Client of bspline_path_planner_node's plan_path / make_plan services (no nav_core).
#include "polytope_planner/plan_service_client.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <future>
#include <memory>
#include <sstream>
#include <stdexcept>
#include <thread>
#include <utility>

#include <nav_msgs/GetPlan.h>
#include <ros/connection.h>
#include <ros/names.h>
#include <ros/ros.h>
#include <ros/service_manager.h>
#include <ros/service_server_link.h>

#include "polytope_planner/PlanPath.h"

namespace polytope_planner
{
namespace
{
enum class CallOutcome
{
  Ok,
  Unavailable,
  Timeout,
  Failed,
};

// One service call that gives up after `timeout` seconds. ros::ServiceClient::call() cannot
// time out, so the call runs on a worker thread over a link we own; on timeout its connection
// is dropped, which makes the blocked call return, and the worker is joined.
template <class Srv>
CallOutcome callWithTimeout(const std::string& name, const typename Srv::Request& request,
                            typename Srv::Response& response, double timeout)
{
  namespace ser = ros::serialization;
  const std::string md5 = ros::service_traits::md5sum<Srv>();
  const ros::ServiceServerLinkPtr link =
      ros::ServiceManager::instance()->createServiceServerLink(name, false, md5, md5, ros::M_string());
  if (!link)
  {
    return CallOutcome::Unavailable;
  }

  struct Buffers
  {
    ros::SerializedMessage request;
    ros::SerializedMessage response;
  };
  const auto buffers = std::make_shared<Buffers>();
  buffers->request = ser::serializeMessage(request);

  std::packaged_task<bool()> task([link, buffers]() { return link->call(buffers->request, buffers->response); });
  std::future<bool> done = task.get_future();
  std::thread worker(std::move(task));

  const auto drop = [&link]()
  {
    const ros::ConnectionPtr& connection = link->getConnection();
    if (connection && !connection->isDropped())
    {
      connection->drop(ros::Connection::Destructing);
    }
  };

  if (done.wait_for(std::chrono::duration<double>(timeout)) != std::future_status::ready)
  {
    drop();  // cancels the pending call: link->call() returns false
    if (done.wait_for(std::chrono::seconds(2)) == std::future_status::ready)
    {
      worker.join();
    }
    else
    {
      // Should not happen; the worker owns copies of everything it touches.
      ROS_WARN("polytope_planner: call to %s did not return after its connection was dropped", name.c_str());
      worker.detach();
    }
    return CallOutcome::Timeout;
  }
  worker.join();
  const bool ok = done.get();
  drop();
  if (!ok)
  {
    return CallOutcome::Failed;
  }
  try
  {
    ser::deserializeMessage(buffers->response, response);
  }
  catch (const std::exception& e)
  {
    ROS_ERROR("polytope_planner: cannot deserialize the answer of %s: %s", name.c_str(), e.what());
    return CallOutcome::Failed;
  }
  return CallOutcome::Ok;
}

PlanResult failure(PlanFailure kind, const std::string& reason, int status = -1)
{
  PlanResult result;
  result.ok = false;
  result.failure = kind;
  result.reason = reason;
  result.status = status;
  return result;
}

std::string fmt(double value)
{
  std::ostringstream out;
  out << value;
  return out.str();
}

// Failure for a call that did not give an answer, or an empty result to fill in.
PlanResult fromOutcome(CallOutcome outcome, const PlanServiceConfig& config)
{
  const std::string& name = config.service_name;
  switch (outcome)
  {
    case CallOutcome::Unavailable:
      return failure(PlanFailure::ServiceUnavailable,
                     "service " + name +
                         " is not available (not advertised, or its node is not reachable): is "
                         "bspline_path_planner_node running?");
    case CallOutcome::Timeout:
      return failure(PlanFailure::Timeout,
                     "service " + name + " did not answer within the timeout of " + fmt(config.timeout) + " s");
    case CallOutcome::Failed:
      return failure(PlanFailure::CallFailed,
                     "call to service " + name +
                         " failed (its handler raised an error, the connection was lost, or the "
                         "service has another type than " +
                         toString(config.type) + "; see the roscpp error above and the planner node's log)");
    case CallOutcome::Ok:
      break;
  }
  PlanResult result;
  result.ok = true;
  return result;
}

double yawBetween(const geometry_msgs::Point& a, const geometry_msgs::Point& b)
{
  return std::atan2(b.y - a.y, b.x - a.x);
}

bool validQuaternion(const geometry_msgs::Quaternion& q)
{
  const double norm2 = q.x * q.x + q.y * q.y + q.z * q.z + q.w * q.w;
  return std::isfinite(norm2) && norm2 > 1e-6;
}

geometry_msgs::Quaternion yawQuaternion(double yaw)
{
  geometry_msgs::Quaternion q;
  q.z = std::sin(0.5 * yaw);
  q.w = std::cos(0.5 * yaw);
  return q;
}

std::string frameOrEmpty(const std::string& frame)
{
  return frame.empty() ? std::string("\"\"") : frame;
}
}  // namespace

std::string toString(ServiceType type)
{
  return type == ServiceType::PlanPath ? "plan_path" : "make_plan";
}

std::string toString(PlanFailure failure)
{
  switch (failure)
  {
    case PlanFailure::None:
      return "none";
    case PlanFailure::InvalidRequest:
      return "invalid_request";
    case PlanFailure::ServiceUnavailable:
      return "service_unavailable";
    case PlanFailure::Timeout:
      return "timeout";
    case PlanFailure::CallFailed:
      return "call_failed";
    case PlanFailure::PlannerStatus:
      return "planner_status";
    case PlanFailure::EmptyPlan:
      return "empty_plan";
    case PlanFailure::InvalidPlan:
      return "invalid_plan";
    case PlanFailure::PointMoved:
      return "point_moved";
    case PlanFailure::GoalOtherRegion:
      return "goal_other_region";
  }
  return "unknown";
}

bool sameFrame(const std::string& a, const std::string& b)
{
  const auto strip = [](const std::string& s) { return (!s.empty() && s[0] == '/') ? s.substr(1) : s; };
  return strip(a) == strip(b);
}

double pathLength(const std::vector<geometry_msgs::PoseStamped>& plan)
{
  double length = 0.0;
  for (std::size_t k = 1; k < plan.size(); ++k)
  {
    const geometry_msgs::Point& a = plan[k - 1].pose.position;
    const geometry_msgs::Point& b = plan[k].pose.position;
    length += std::sqrt((b.x - a.x) * (b.x - a.x) + (b.y - a.y) * (b.y - a.y) + (b.z - a.z) * (b.z - a.z));
  }
  return length;
}

PlanServiceConfig loadPlanServiceConfig(const ros::NodeHandle& nh)
{
  PlanServiceConfig config;
  std::string type;
  nh.param<std::string>("service_type", type, "plan_path");
  if (type == "plan_path")
  {
    config.type = ServiceType::PlanPath;
  }
  else if (type == "make_plan")
  {
    config.type = ServiceType::MakePlan;
  }
  else
  {
    throw std::invalid_argument("parameter " + nh.resolveName("service_type") + " is \"" + type +
                                "\"; valid values: plan_path, make_plan");
  }
  std::string name;
  nh.param<std::string>("service_name", name, "/bspline_path_planner_node/" + type);
  if (name.empty())
  {
    throw std::invalid_argument("parameter " + nh.resolveName("service_name") + " is empty");
  }
  try
  {
    config.service_name = ros::names::resolve(name);
  }
  catch (const ros::InvalidNameException& e)
  {
    throw std::invalid_argument("parameter " + nh.resolveName("service_name") + " is \"" + name +
                                "\", not a valid graph resource name: " + e.what());
  }
  nh.param("timeout", config.timeout, config.timeout);
  if (!(config.timeout > 0.0) || !std::isfinite(config.timeout))
  {
    throw std::invalid_argument("parameter " + nh.resolveName("timeout") + " is " + fmt(config.timeout) +
                                "; it must be a positive number of seconds");
  }
  nh.param("tolerance", config.tolerance, config.tolerance);
  if (!(config.tolerance >= 0.0) || !std::isfinite(config.tolerance))
  {
    throw std::invalid_argument("parameter " + nh.resolveName("tolerance") + " is " + fmt(config.tolerance) +
                                "; it must be >= 0 (metres)");
  }
  nh.param<std::string>("method", config.method, config.method);
  nh.param("use_start_heading", config.use_start_heading, config.use_start_heading);
  nh.param("use_goal_heading", config.use_goal_heading, config.use_goal_heading);
  nh.param("keep_goal_orientation", config.keep_goal_orientation, config.keep_goal_orientation);
  return config;
}

PlanServiceClient::PlanServiceClient(PlanServiceConfig config) : config_(std::move(config)) {}

bool PlanServiceClient::serviceExists() const
{
  return ros::service::exists(config_.service_name, false);
}

PlanResult PlanServiceClient::plan(const geometry_msgs::PoseStamped& start, const geometry_msgs::PoseStamped& goal,
                                   const ros::Time& costmap_stamp) const
{
  const auto t0 = std::chrono::steady_clock::now();
  PlanResult result;
  if (!config_.frame_id.empty() &&
      (!sameFrame(start.header.frame_id, config_.frame_id) || !sameFrame(goal.header.frame_id, config_.frame_id)))
  {
    result = failure(PlanFailure::InvalidRequest, "start (frame " + frameOrEmpty(start.header.frame_id) +
                                                      ") and goal (frame " + frameOrEmpty(goal.header.frame_id) +
                                                      ") must be in the global frame " + config_.frame_id +
                                                      "; transform them first");
  }
  else
  {
    result = config_.type == ServiceType::PlanPath ? callPlanPath(start, goal, costmap_stamp)
                                                   : callMakePlan(start, goal);
  }
  result.elapsed = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  return result;
}

PlanResult PlanServiceClient::callPlanPath(const geometry_msgs::PoseStamped& start,
                                           const geometry_msgs::PoseStamped& goal,
                                           const ros::Time& costmap_stamp) const
{
  PlanPath::Request request;
  PlanPath::Response response;
  request.start = start;
  request.goal = goal;
  request.method = config_.method;
  request.use_start_heading = config_.use_start_heading;
  request.use_goal_heading = config_.use_goal_heading;
  request.max_move = config_.tolerance;  // 0: the node's max_move; the check below decides
  request.safety_offset = config_.safety_offset;
  request.costmap_stamp = costmap_stamp;
  PlanResult result =
      fromOutcome(callWithTimeout<PlanPath>(config_.service_name, request, response, config_.timeout), config_);
  if (!result.ok)
  {
    return result;
  }
  result.status = response.status;
  if (response.status != PlanPath::Response::STATUS_OK)
  {
    return failure(PlanFailure::PlannerStatus,
                   "planner " + config_.service_name + " failed with status " + std::to_string(response.status) + ": " +
                       (response.message.empty() ? std::string("(no message)") : response.message),
                   response.status);
  }
  const auto moved = [&](const char* what, double distance)
  {
    return failure(PlanFailure::PointMoved,
                   "planner " + config_.service_name + " moved the " + what + " by " + fmt(distance) +
                       " m onto its polytope map (it is in an obstacle, within the safety offset or off the map), "
                       "more than the tolerance of " +
                       fmt(std::string(what) == "start" ? std::max(config_.tolerance, config_.start_tolerance)
                                                        : config_.tolerance) +
                       " m",
                   response.status);
  };
  if (response.goal_other_region)
  {
    PlanResult r = failure(PlanFailure::GoalOtherRegion,
                           "planner " + config_.service_name +
                               ": the goal is in a free region that the start cannot reach (it would be moved " +
                               fmt(response.goal_moved) + " m into the start's region)",
                           response.status);
    r.goal_other_region = true;
    r.goal_moved = response.goal_moved;
    return r;
  }
  if (response.start_moved > std::max(config_.tolerance, config_.start_tolerance))
  {
    PlanResult r = moved("start", response.start_moved);
    r.start_moved = response.start_moved;
    return r;
  }
  if (response.goal_moved > config_.tolerance)
  {
    PlanResult r = moved("goal", response.goal_moved);
    r.goal_moved = response.goal_moved;
    return r;
  }
  result.plan = response.path.poses;
  result.map_stamp = response.map_stamp;
  result.start_moved = response.start_moved;
  result.goal_moved = response.goal_moved;
  finishPlan(result, response.path.header.frame_id, goal);
  return result;
}

PlanResult PlanServiceClient::callMakePlan(const geometry_msgs::PoseStamped& start,
                                           const geometry_msgs::PoseStamped& goal) const
{
  nav_msgs::GetPlan::Request request;
  nav_msgs::GetPlan::Response response;
  request.start = start;
  request.goal = goal;
  request.tolerance = static_cast<float>(config_.tolerance);
  PlanResult result = fromOutcome(
      callWithTimeout<nav_msgs::GetPlan>(config_.service_name, request, response, config_.timeout), config_);
  if (!result.ok)
  {
    return result;
  }
  result.plan = response.plan.poses;
  finishPlan(result, response.plan.header.frame_id, goal);
  return result;
}

void PlanServiceClient::finishPlan(PlanResult& result, const std::string& path_frame,
                                   const geometry_msgs::PoseStamped& goal) const
{
  auto& plan = result.plan;
  if (plan.empty())
  {
    result = failure(PlanFailure::EmptyPlan,
                     "planner " + config_.service_name + " returned an empty plan (see the planner node's log)",
                     result.status);
    return;
  }
  const std::string frame = path_frame.empty() ? config_.frame_id : path_frame;
  for (std::size_t k = 0; k < plan.size(); ++k)
  {
    geometry_msgs::PoseStamped& pose = plan[k];
    if (pose.header.frame_id.empty())
    {
      pose.header.frame_id = frame;
    }
    if (!config_.frame_id.empty() && !sameFrame(pose.header.frame_id, config_.frame_id))
    {
      result = failure(PlanFailure::InvalidPlan,
                       "planner " + config_.service_name + " returned a plan in frame " +
                           frameOrEmpty(pose.header.frame_id) + " (pose " + std::to_string(k) + "), expected " +
                           config_.frame_id,
                       result.status);
      return;
    }
    if (!validQuaternion(pose.pose.orientation))
    {
      // Direction of travel: towards the next pose, or from the previous one at the end.
      double yaw = 0.0;
      if (k + 1 < plan.size())
      {
        yaw = yawBetween(pose.pose.position, plan[k + 1].pose.position);
      }
      else if (k > 0)
      {
        yaw = yawBetween(plan[k - 1].pose.position, pose.pose.position);
      }
      pose.pose.orientation = yawQuaternion(yaw);
    }
  }
  if (config_.keep_goal_orientation && validQuaternion(goal.pose.orientation))
  {
    plan.back().pose.orientation = goal.pose.orientation;
  }
  result.ok = true;
  result.failure = PlanFailure::None;
  result.reason.clear();
  result.length = pathLength(plan);
}

}  // namespace polytope_planner
