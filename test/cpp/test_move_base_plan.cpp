// rostest with the real move_base: a goal on /move_base_simple/goal makes move_base call the
// PolytopeGlobalPlanner plugin, which publishes our B-spline plan on
// /move_base/PolytopeGlobalPlanner/plan. The plugin publishes move_base's global costmap, which
// the node plans on (map_source costmap). Checks the plan, that the costmap was published and
// that a goal inside an obstacle fails (the node would move it; the plugin's tolerance is 0),
// and reports the goal-to-plan time.
#include <chrono>
#include <cmath>
#include <mutex>
#include <string>
#include <thread>

#include <actionlib_msgs/GoalID.h>
#include <geometry_msgs/PoseStamped.h>
#include <gtest/gtest.h>
#include <nav_msgs/OccupancyGrid.h>
#include <nav_msgs/Path.h>
#include <ros/ros.h>
#include <ros/topic.h>

#include "polytope_planner/plan_service_client.h"

namespace
{
class PlanListener
{
public:
  explicit PlanListener(ros::NodeHandle& nh, const std::string& topic)
  {
    sub_ = nh.subscribe(topic, 10, &PlanListener::onPlan, this);
  }

  // Latest non-empty plan received after `since`, waiting up to `timeout` seconds.
  bool waitNonEmpty(double timeout, nav_msgs::Path& out, std::chrono::steady_clock::time_point& at)
  {
    const auto deadline = std::chrono::steady_clock::now() + std::chrono::duration<double>(timeout);
    while (std::chrono::steady_clock::now() < deadline && ros::ok())
    {
      {
        std::lock_guard<std::mutex> lock(mutex_);
        if (have_)
        {
          out = plan_;
          at = at_;
          return true;
        }
      }
      std::this_thread::sleep_for(std::chrono::milliseconds(5));
    }
    return false;
  }

  int emptyCount()
  {
    std::lock_guard<std::mutex> lock(mutex_);
    return empty_;
  }

  // Forget the plan received so far: waitNonEmpty() waits for the next one.
  void reset()
  {
    std::lock_guard<std::mutex> lock(mutex_);
    have_ = false;
  }

private:
  void onPlan(const nav_msgs::Path::ConstPtr& msg)
  {
    std::lock_guard<std::mutex> lock(mutex_);
    if (msg->poses.empty())
    {
      ++empty_;
      return;
    }
    if (!have_)
    {
      plan_ = *msg;
      at_ = std::chrono::steady_clock::now();
      have_ = true;
    }
  }

  ros::Subscriber sub_;
  std::mutex mutex_;
  bool have_ = false;
  int empty_ = 0;
  nav_msgs::Path plan_;
  std::chrono::steady_clock::time_point at_;
};

geometry_msgs::PoseStamped pose(const std::string& frame, double x, double y, double yaw)
{
  geometry_msgs::PoseStamped p;
  p.header.frame_id = frame;
  p.pose.position.x = x;
  p.pose.position.y = y;
  p.pose.orientation.z = std::sin(0.5 * yaw);
  p.pose.orientation.w = std::cos(0.5 * yaw);
  return p;
}

TEST(MoveBase, GoalProducesOurPlan)
{
  ros::NodeHandle nh;
  ros::NodeHandle pnh("~");
  double start_x = 2.0, start_y = 2.0, goal_x = 8.5, goal_y = 1.5, goal_yaw = 0.5;
  double warm_x = 2.0, warm_y = 6.0;
  std::string plan_topic = "/move_base/PolytopeGlobalPlanner/plan";
  std::string frame = "map";
  pnh.param("start_x", start_x, start_x);
  pnh.param("start_y", start_y, start_y);
  pnh.param("goal_x", goal_x, goal_x);
  pnh.param("goal_y", goal_y, goal_y);
  pnh.param("warm_up_x", warm_x, warm_x);
  pnh.param("warm_up_y", warm_y, warm_y);
  pnh.param("plan_topic", plan_topic, plan_topic);
  pnh.param("frame", frame, frame);

  PlanListener listener(nh, plan_topic);
  ros::Publisher goal_pub = nh.advertise<geometry_msgs::PoseStamped>("/move_base_simple/goal", 1);
  ros::Publisher cancel_pub = nh.advertise<actionlib_msgs::GoalID>("/move_base/cancel", 1);

  // move_base up (it subscribes to the goal topic once its costmaps and plugins are loaded)
  // and the planner node serving.
  polytope_planner::PlanServiceConfig cfg;
  cfg.timeout = 60.0;
  cfg.frame_id = frame;
  const polytope_planner::PlanServiceClient client(cfg);
  const auto ready_deadline = std::chrono::steady_clock::now() + std::chrono::seconds(90);
  while (ros::ok() && std::chrono::steady_clock::now() < ready_deadline &&
         (goal_pub.getNumSubscribers() == 0 || !client.serviceExists()))
  {
    std::this_thread::sleep_for(std::chrono::milliseconds(100));
  }
  ASSERT_GT(goal_pub.getNumSubscribers(), 0u) << "move_base does not subscribe to /move_base_simple/goal";
  ASSERT_TRUE(client.serviceExists()) << cfg.service_name << " not advertised";
  std::this_thread::sleep_for(std::chrono::seconds(1));  // let the subscriptions connect

  // The planner node builds its polytope map from the costmap the plugin publishes in its first
  // makePlan: a first goal to another place, so that the goal below is timed on a ready node
  // but is not a repeated request.
  const geometry_msgs::PoseStamped start = pose(frame, start_x, start_y, 0.0);
  nav_msgs::Path warm_plan;
  std::chrono::steady_clock::time_point warm_at;
  bool warm = false;
  const auto warm_deadline = std::chrono::steady_clock::now() + std::chrono::seconds(60);
  while (!warm && ros::ok() && std::chrono::steady_clock::now() < warm_deadline)
  {
    geometry_msgs::PoseStamped warm_goal = pose(frame, warm_x, warm_y, 0.0);
    warm_goal.header.stamp = ros::Time::now();
    goal_pub.publish(warm_goal);
    warm = listener.waitNonEmpty(5.0, warm_plan, warm_at);
  }
  ASSERT_TRUE(warm) << "no plan for the warm-up goal (empty plans seen: " << listener.emptyCount() << ")";
  const nav_msgs::OccupancyGrid::ConstPtr costmap = ros::topic::waitForMessage<nav_msgs::OccupancyGrid>(
      "/move_base/PolytopeGlobalPlanner/costmap", nh, ros::Duration(5.0));
  // a late subscriber: the plugin sends it the last published version at once
  ASSERT_TRUE(costmap) << "the plugin published no costmap";
  EXPECT_EQ(costmap->header.frame_id, frame);
  EXPECT_GT(costmap->info.width * costmap->info.height, 0u);
  // move_base idle again (cancel the warm-up goal), so that the goal below is taken at once
  // and not at the controller loop's next turn
  cancel_pub.publish(actionlib_msgs::GoalID());
  std::this_thread::sleep_for(std::chrono::seconds(1));
  listener.reset();

  geometry_msgs::PoseStamped goal = pose(frame, goal_x, goal_y, goal_yaw);
  goal.header.stamp = ros::Time::now();
  const auto sent = std::chrono::steady_clock::now();
  goal_pub.publish(goal);

  nav_msgs::Path plan;
  std::chrono::steady_clock::time_point received;
  ASSERT_TRUE(listener.waitNonEmpty(60.0, plan, received))
      << "no plan on " << plan_topic << " (empty plans seen: " << listener.emptyCount() << ")";
  const double goal_to_plan = std::chrono::duration<double>(received - sent).count();

  // the same request straight to the node, for comparison
  const polytope_planner::PlanResult direct = client.plan(start, goal);
  ASSERT_TRUE(direct.ok) << direct.reason;
  ROS_INFO(
      "move_base -> PolytopeGlobalPlanner: plan of %zu poses (%.2f m) %.3f s after the goal; the same "
      "request to plan_path directly: %zu poses in %.3f s",
      plan.poses.size(), polytope_planner::pathLength(plan.poses), goal_to_plan, direct.plan.size(), direct.elapsed);
  RecordProperty("goal_to_plan_ms", static_cast<int>(std::lround(goal_to_plan * 1e3)));

  EXPECT_EQ(plan.header.frame_id, frame);
  ASSERT_GE(plan.poses.size(), 2u);
  // move_base plans from the robot pose in its global costmap: the fake localisation's start
  const auto& first = plan.poses.front().pose.position;
  const auto& last = plan.poses.back().pose;
  EXPECT_LT(std::hypot(first.x - start_x, first.y - start_y), 0.05);
  EXPECT_LT(std::hypot(last.position.x - goal_x, last.position.y - goal_y), 0.05);
  EXPECT_NEAR(last.orientation.z, goal.pose.orientation.z, 1e-6);  // goal orientation kept
  // our B-spline: the node gives the same path for the same request
  EXPECT_NEAR(polytope_planner::pathLength(plan.poses), direct.length, 0.02);
  EXPECT_EQ(plan.poses.size(), direct.plan.size());

  // a goal inside an obstacle: the node would move it, so the plugin (tolerance 0) fails and
  // publishes an empty plan, never a plan to another place
  double blocked_x = -1.0, blocked_y = -1.0;
  pnh.param("blocked_x", blocked_x, blocked_x);
  pnh.param("blocked_y", blocked_y, blocked_y);
  if (blocked_x >= 0.0)
  {
    listener.reset();
    const int empty_before = listener.emptyCount();
    geometry_msgs::PoseStamped blocked = pose(frame, blocked_x, blocked_y, 0.0);
    blocked.header.stamp = ros::Time::now();
    goal_pub.publish(blocked);
    const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(20);
    while (listener.emptyCount() == empty_before && std::chrono::steady_clock::now() < deadline)
    {
      std::this_thread::sleep_for(std::chrono::milliseconds(20));
    }
    EXPECT_GT(listener.emptyCount(), empty_before) << "no failure for a goal inside an obstacle";
    nav_msgs::Path none;
    std::chrono::steady_clock::time_point at;
    EXPECT_FALSE(listener.waitNonEmpty(0.5, none, at)) << "a plan to a goal inside an obstacle";
  }
}
}  // namespace

int main(int argc, char** argv)
{
  testing::InitGoogleTest(&argc, argv);
  ros::init(argc, argv, "test_bridge_move_base");
  ros::AsyncSpinner spinner(1);
  spinner.start();
  const int rc = RUN_ALL_TESTS();
  spinner.stop();
  return rc;
}
