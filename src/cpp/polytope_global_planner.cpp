// nav_core adapter: PolytopeGlobalPlanner on top of PlanServiceClient.
#include "polytope_planner/polytope_global_planner.h"

#include <cmath>
#include <mutex>
#include <stdexcept>
#include <utility>

#include <costmap_2d/costmap_2d.h>
#include <costmap_2d/layered_costmap.h>
#include <nav_msgs/Path.h>
#include <pluginlib/class_list_macros.hpp>

PLUGINLIB_EXPORT_CLASS(polytope_planner::PolytopeGlobalPlanner, nav_core::BaseGlobalPlanner)

namespace polytope_planner
{
namespace
{
// bspline_path_planner_node's STATUS_NO_MAP and STATUS_MAP_TIMEOUT
constexpr int kStatusNoMap = 40;
constexpr int kStatusMapTimeout = 42;
}  // namespace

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
  costmap_ros_ = costmap_ros;

  try
  {
    PlanServiceConfig config = loadPlanServiceConfig(private_nh);
    bool check_frames = true;
    private_nh.param("check_frames", check_frames, check_frames);
    config.frame_id = check_frames ? global_frame_ : std::string();
    double offset = -1.0;
    private_nh.param("safety_offset", offset, offset);
    if (!std::isfinite(offset))
    {
      throw std::invalid_argument("parameter " + private_nh.resolveName("safety_offset") +
                                  " is not finite; < 0: the costmap's inscribed radius, 0: the node's");
    }
    double margin = 0.0;
    private_nh.param("safety_margin", margin, margin);
    if (!std::isfinite(margin) || margin < 0.0)
    {
      throw std::invalid_argument("parameter " + private_nh.resolveName("safety_margin") +
                                  " must be finite and >= 0");
    }
    if (offset < 0.0)
    {
      // the robot's inscribed radius: the node erodes the free space by it (the obstacle
      // threshold of the node is lethal only, so the robot is not inflated twice), plus the
      // margin a local planner needs to follow a plan that passes that close
      offset = costmap_ros != nullptr ? costmap_ros->getLayeredCostmap()->getInscribedRadius() + margin : 0.0;
    }
    double start_tolerance = -1.0;
    private_nh.param("start_tolerance", start_tolerance, start_tolerance);
    if (!std::isfinite(start_tolerance))
    {
      throw std::invalid_argument("parameter " + private_nh.resolveName("start_tolerance") + " is not finite");
    }
    // < 0: the safety offset: a robot whose centre is within it of an obstacle, but not in it
    config.start_tolerance = start_tolerance < 0.0 ? offset : start_tolerance;
    config.safety_offset = offset;
    bool publish_costmap = true;
    private_nh.param("publish_costmap", publish_costmap, publish_costmap);
    if (publish_costmap && costmap_ros != nullptr)
    {
      costmap_pub_ = std::make_unique<CostmapDiffPublisher>(private_nh, "costmap");
    }
    client_ = std::make_unique<PlanServiceClient>(std::move(config));
  }
  catch (const std::invalid_argument& e)
  {
    init_error_ = e.what();
    ROS_ERROR("%s: not initialized: %s", log_name_.c_str(), init_error_.c_str());
    return;
  }

  const PlanServiceConfig& config = client_->config();
  ROS_INFO("%s: PolytopeGlobalPlanner planning with %s (%s, timeout %.2f s, frame %s, tolerance %.3f m, safety "
           "offset %.3f m, costmap %s)",
           log_name_.c_str(), config.service_name.c_str(), toString(config.type).c_str(), config.timeout,
           config.frame_id.empty() ? "not checked" : config.frame_id.c_str(), config.tolerance, config.safety_offset,
           costmap_pub_ ? costmap_pub_->fullTopic().c_str() : "not published");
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

  ros::Time costmap_stamp;
  if (costmap_pub_)
  {
    // exactly the cells this plan is made on: diffed and published under the costmap's
    // mutex, which is released before the (longer) service call
    costmap_2d::Costmap2D* costmap = costmap_ros_->getCostmap();
    std::unique_lock<costmap_2d::Costmap2D::mutex_t> lock(*costmap->getMutex());
    CostmapView view;
    view.data = costmap->getCharMap();
    view.size_x = costmap->getSizeInCellsX();
    view.size_y = costmap->getSizeInCellsY();
    view.resolution = costmap->getResolution();
    view.origin_x = costmap->getOriginX();
    view.origin_y = costmap->getOriginY();
    view.frame_id = global_frame_;
    costmap_stamp = costmap_pub_->publish(view, ros::Time::now());
  }

  last_result_ = client_->plan(start, goal, costmap_stamp);
  // the node has no map or missed a version (a restarted node gets the last version when it
  // subscribes): send the full grid next time
  if (costmap_pub_ && (last_result_.failure == PlanFailure::ServiceUnavailable ||
                       (last_result_.failure == PlanFailure::PlannerStatus &&
                        (last_result_.status == kStatusNoMap || last_result_.status == kStatusMapTimeout))))
  {
    costmap_pub_->reset();
  }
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
  ROS_DEBUG("%s: %zu poses, %.2f m in %.3f s (costmap of %.3f, planned on %.3f)", log_name_.c_str(), plan.size(),
            cost, last_result_.elapsed, costmap_stamp.toSec(), last_result_.map_stamp.toSec());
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
