// rostest with the real move_base: a goal on /move_base_simple/goal makes move_base call the
// PolytopeGlobalPlanner plugin, which publishes our B-spline plan on
// /move_base/PolytopeGlobalPlanner/plan. Checks the plan and reports the goal-to-plan time.
#include <chrono>
#include <cmath>
#include <mutex>
#include <string>
#include <thread>

#include <geometry_msgs/PoseStamped.h>
#include <gtest/gtest.h>
#include <nav_msgs/Path.h>
#include <ros/ros.h>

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

TEST(MoveBase, GoalProducesOurPlan)
{
  ros::NodeHandle nh;
  ros::NodeHandle pnh("~");
  double start_x = 2.0, start_y = 2.0, goal_x = 8.5, goal_y = 1.5, goal_yaw = 0.5;
  std::string plan_topic = "/move_base/PolytopeGlobalPlanner/plan";
  std::string frame = "map";
  pnh.param("start_x", start_x, start_x);
  pnh.param("start_y", start_y, start_y);
  pnh.param("goal_x", goal_x, goal_x);
  pnh.param("goal_y", goal_y, goal_y);
  pnh.param("plan_topic", plan_topic, plan_topic);
  pnh.param("frame", frame, frame);

  PlanListener listener(nh, plan_topic);
  ros::Publisher goal_pub = nh.advertise<geometry_msgs::PoseStamped>("/move_base_simple/goal", 1);

  // move_base up (it subscribes to the goal topic once its costmaps and plugins are loaded),
  // our plugin's topic advertised, and the planner node serving.
  const auto ready_deadline = std::chrono::steady_clock::now() + std::chrono::seconds(90);
  polytope_planner::PlanServiceConfig cfg;
  const polytope_planner::PlanServiceClient probe(cfg);
  while (ros::ok() && std::chrono::steady_clock::now() < ready_deadline &&
         (goal_pub.getNumSubscribers() == 0 || !probe.serviceExists()))
  {
    std::this_thread::sleep_for(std::chrono::milliseconds(100));
  }
  ASSERT_GT(goal_pub.getNumSubscribers(), 0u) << "move_base does not subscribe to /move_base_simple/goal";
  ASSERT_TRUE(probe.serviceExists()) << cfg.service_name << " not advertised";
  std::this_thread::sleep_for(std::chrono::seconds(1));  // let the subscriptions connect

  // Warm the planner node up (it builds its polytope map from /map): plan once directly.
  cfg.timeout = 60.0;
  cfg.frame_id = frame;
  geometry_msgs::PoseStamped start;
  start.header.frame_id = frame;
  start.pose.position.x = start_x;
  start.pose.position.y = start_y;
  start.pose.orientation.w = 1.0;
  geometry_msgs::PoseStamped goal;
  goal.header.frame_id = frame;
  goal.pose.position.x = goal_x;
  goal.pose.position.y = goal_y;
  goal.pose.orientation.z = std::sin(0.5 * goal_yaw);
  goal.pose.orientation.w = std::cos(0.5 * goal_yaw);
  const polytope_planner::PlanServiceClient client(cfg);
  polytope_planner::PlanResult direct;
  const auto warm_deadline = std::chrono::steady_clock::now() + std::chrono::seconds(60);
  do
  {
    direct = client.plan(start, goal);
    if (!direct.ok)
    {
      std::this_thread::sleep_for(std::chrono::milliseconds(250));
    }
  } while (!direct.ok && ros::ok() && std::chrono::steady_clock::now() < warm_deadline);
  ASSERT_TRUE(direct.ok) << "direct plan_path call failed: " << direct.reason;

  goal.header.stamp = ros::Time::now();
  const auto sent = std::chrono::steady_clock::now();
  goal_pub.publish(goal);

  nav_msgs::Path plan;
  std::chrono::steady_clock::time_point received;
  ASSERT_TRUE(listener.waitNonEmpty(60.0, plan, received))
      << "no plan on " << plan_topic << " (empty plans seen: " << listener.emptyCount() << ")";
  const double goal_to_plan = std::chrono::duration<double>(received - sent).count();
  ROS_INFO("move_base -> PolytopeGlobalPlanner: plan of %zu poses (%.2f m) %.3f s after the goal; direct "
           "plan_path call: %zu poses in %.3f s",
           plan.poses.size(), polytope_planner::pathLength(plan.poses), goal_to_plan, direct.plan.size(),
           direct.elapsed);
  RecordProperty("goal_to_plan_ms", static_cast<int>(std::lround(goal_to_plan * 1e3)));

  EXPECT_EQ(plan.header.frame_id, frame);
  ASSERT_GE(plan.poses.size(), 2u);
  // move_base plans from the robot pose in the global costmap: the fake localisation's start
  const auto& first = plan.poses.front().pose.position;
  const auto& last = plan.poses.back().pose;
  EXPECT_LT(std::hypot(first.x - start_x, first.y - start_y), 0.05);
  EXPECT_LT(std::hypot(last.position.x - goal_x, last.position.y - goal_y), 0.05);
  EXPECT_NEAR(last.orientation.z, goal.pose.orientation.z, 1e-6);  // goal orientation kept
  // the same B-spline the node gives directly (same map, same start and goal)
  EXPECT_NEAR(polytope_planner::pathLength(plan.poses), direct.length, 0.02);
  EXPECT_EQ(plan.poses.size(), direct.plan.size());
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
