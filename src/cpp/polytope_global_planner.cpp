// nav_core adapter: PolytopeGlobalPlanner on top of PlanServiceClient.
#include "polytope_planner/polytope_global_planner.h"

#include <stdexcept>
#include <utility>

#include <nav_msgs/Path.h>
#include <pluginlib/class_list_macros.hpp>

PLUGINLIB_EXPORT_CLASS(polytope_planner::PolytopeGlobalPlanner, nav_core::BaseGlobalPlanner)

namespace polytope_planner
{
PolytopeGlobalPlanner::PolytopeGlobalPlanner(const std::string& name, costmap_2d::Costmap2DROS* costmap_ros)
{
  initialize(name, costmap_ros);
}

void PolytopeGlobalPlanner::initialize(std::string name, costmap_2d::Costmap2DROS* costmap_ros)
{
  if (client_)
  {
    ROS_WARN("%s: already initialized, doing nothing", log_name_.c_str());
    return;
  }
  name_ = std::move(name);
  ros::NodeHandle private_nh("~/" + name_);
  log_name_ = private_nh.getNamespace();  // e.g. /move_base/PolytopeGlobalPlanner
  plan_pub_ = private_nh.advertise<nav_msgs::Path>("plan", 1);
  global_frame_ = costmap_ros != nullptr ? costmap_ros->getGlobalFrameID() : std::string();

  try
  {
    PlanServiceConfig config = loadPlanServiceConfig(private_nh);
    bool check_frames = true;
    private_nh.param("check_frames", check_frames, check_frames);
    config.frame_id = check_frames ? global_frame_ : std::string();
    client_ = std::make_unique<PlanServiceClient>(std::move(config));
  }
  catch (const std::invalid_argument& e)
  {
    init_error_ = e.what();
    ROS_ERROR("%s: not initialized: %s", log_name_.c_str(), init_error_.c_str());
    return;
  }

  const PlanServiceConfig& config = client_->config();
  ROS_INFO("%s: PolytopeGlobalPlanner planning with %s (%s, timeout %.2f s, frame %s)", log_name_.c_str(),
           config.service_name.c_str(), toString(config.type).c_str(), config.timeout,
           config.frame_id.empty() ? "not checked" : config.frame_id.c_str());
  if (!client_->serviceExists())
  {
    ROS_WARN("%s: service %s is not advertised yet; makePlan fails until bspline_path_planner_node is up",
             log_name_.c_str(), config.service_name.c_str());
  }
}

bool PolytopeGlobalPlanner::makePlan(const geometry_msgs::PoseStamped& start, const geometry_msgs::PoseStamped& goal,
                                     std::vector<geometry_msgs::PoseStamped>& plan)
{
  double cost = 0.0;
  return makePlan(start, goal, plan, cost);
}

bool PolytopeGlobalPlanner::makePlan(const geometry_msgs::PoseStamped& start, const geometry_msgs::PoseStamped& goal,
                                     std::vector<geometry_msgs::PoseStamped>& plan, double& cost)
{
  plan.clear();
  cost = 0.0;
  if (!client_)
  {
    last_result_ = PlanResult();
    last_result_.reason = init_error_.empty() ? "initialize() was not called" : init_error_;
    ROS_ERROR("%s: not initialized: %s", log_name_.c_str(), last_result_.reason.c_str());
    return false;
  }

  last_result_ = client_->plan(start, goal);
  if (!last_result_.ok)
  {
    ROS_ERROR("%s: no plan from (%.2f, %.2f) to (%.2f, %.2f) [%s]: %s", log_name_.c_str(), start.pose.position.x,
              start.pose.position.y, goal.pose.position.x, goal.pose.position.y, toString(last_result_.failure).c_str(),
              last_result_.reason.c_str());
    publishPlan(plan);
    return false;
  }
  plan = last_result_.plan;
  cost = last_result_.length;
  ROS_DEBUG("%s: %zu poses, %.2f m in %.3f s", log_name_.c_str(), plan.size(), cost, last_result_.elapsed);
  publishPlan(plan);
  return true;
}

void PolytopeGlobalPlanner::publishPlan(const std::vector<geometry_msgs::PoseStamped>& plan)
{
  nav_msgs::Path path;
  path.header.frame_id = plan.empty() ? global_frame_ : plan.front().header.frame_id;
  path.header.stamp = ros::Time::now();
  path.poses = plan;
  plan_pub_.publish(path);
}

}  // namespace polytope_planner
