// PlanServiceClient against the real bspline_path_planner_node (Python) on the package's demo
// map: plan_path and make_plan succeed between two free points, and a goal off the map fails
// with the node's status code and message.
#include <chrono>
#include <cmath>
#include <string>
#include <thread>

#include <gtest/gtest.h>
#include <ros/ros.h>

#include "polytope_planner/plan_service_client.h"

using polytope_planner::PlanFailure;
using polytope_planner::PlanResult;
using polytope_planner::PlanServiceClient;
using polytope_planner::PlanServiceConfig;
using polytope_planner::ServiceType;

namespace
{
constexpr int kStatusNoMap = 40;  // bspline_path_planner_node: no map yet

struct Points
{
  double start_x = 2.0, start_y = 2.0, goal_x = 8.5, goal_y = 1.5;
};

Points points()
{
  ros::NodeHandle pnh("~");
  Points p;
  pnh.param("start_x", p.start_x, p.start_x);
  pnh.param("start_y", p.start_y, p.start_y);
  pnh.param("goal_x", p.goal_x, p.goal_x);
  pnh.param("goal_y", p.goal_y, p.goal_y);
  return p;
}

geometry_msgs::PoseStamped pose(double x, double y)
{
  geometry_msgs::PoseStamped p;
  p.header.frame_id = "map";
  p.header.stamp = ros::Time::now();
  p.pose.position.x = x;
  p.pose.position.y = y;
  p.pose.orientation.w = 1.0;
  return p;
}

PlanServiceConfig config(ServiceType type)
{
  PlanServiceConfig c;
  c.type = type;
  c.service_name = "/bspline_path_planner_node/" + polytope_planner::toString(type);
  c.timeout = 60.0;  // first plans build the polytope map and warm the solver up
  c.frame_id = "map";
  return c;
}

double distance(const geometry_msgs::PoseStamped& a, double x, double y)
{
  return std::hypot(a.pose.position.x - x, a.pose.position.y - y);
}

// Waits for the service (60 s), then for the node to have a map (status 40: "no map yet").
PlanResult planWhenReady(const PlanServiceClient& client, const geometry_msgs::PoseStamped& start,
                         const geometry_msgs::PoseStamped& goal)
{
  PlanResult r;
  if (!ros::service::waitForService(client.config().service_name, ros::Duration(60.0)))
  {
    r.failure = PlanFailure::ServiceUnavailable;
    r.reason = client.config().service_name + " not advertised within 60 s";
    return r;
  }
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(60);
  do
  {
    r = client.plan(start, goal);
    if (!(r.failure == PlanFailure::PlannerStatus && r.status == kStatusNoMap))
    {
      return r;
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(250));
  } while (std::chrono::steady_clock::now() < deadline);
  return r;
}

void expectPlanBetween(const PlanResult& r, const Points& p)
{
  ASSERT_TRUE(r.ok) << polytope_planner::toString(r.failure) << ": " << r.reason;
  ASSERT_GE(r.plan.size(), 2u);
  EXPECT_LT(distance(r.plan.front(), p.start_x, p.start_y), 0.05);
  EXPECT_LT(distance(r.plan.back(), p.goal_x, p.goal_y), 0.05);
  EXPECT_GE(r.length, std::hypot(p.goal_x - p.start_x, p.goal_y - p.start_y) - 1e-6);
  for (const auto& q : r.plan)
  {
    EXPECT_EQ(q.header.frame_id, "map");
    const auto& o = q.pose.orientation;
    EXPECT_NEAR(o.x * o.x + o.y * o.y + o.z * o.z + o.w * o.w, 1.0, 1e-6);
  }
}

TEST(RealNode, PlanPathBetweenFreePoints)
{
  const Points p = points();
  const PlanServiceClient client(config(ServiceType::PlanPath));
  const PlanResult r = planWhenReady(client, pose(p.start_x, p.start_y), pose(p.goal_x, p.goal_y));
  expectPlanBetween(r, p);
  EXPECT_EQ(r.status, 0);
  ROS_INFO("plan_path: %zu poses, %.2f m in %.3f s", r.plan.size(), r.length, r.elapsed);
}

TEST(RealNode, MakePlanBetweenFreePoints)
{
  const Points p = points();
  const PlanServiceClient client(config(ServiceType::MakePlan));
  const PlanResult r = planWhenReady(client, pose(p.start_x, p.start_y), pose(p.goal_x, p.goal_y));
  expectPlanBetween(r, p);
  ROS_INFO("make_plan: %zu poses, %.2f m in %.3f s", r.plan.size(), r.length, r.elapsed);
}

TEST(RealNode, GoalOffTheMapFailsWithTheNodesStatus)
{
  const Points p = points();
  const PlanServiceClient client(config(ServiceType::PlanPath));
  const PlanResult r = planWhenReady(client, pose(p.start_x, p.start_y), pose(500.0, 500.0));
  EXPECT_FALSE(r.ok);
  EXPECT_EQ(r.failure, PlanFailure::PlannerStatus) << r.reason;
  EXPECT_GT(r.status, 0);
  EXPECT_NE(r.reason.find("status " + std::to_string(r.status)), std::string::npos) << r.reason;
  EXPECT_EQ(r.reason.find("(no message)"), std::string::npos) << r.reason;
  ROS_INFO("expected failure: %s", r.reason.c_str());

  const PlanResult m =
      PlanServiceClient(config(ServiceType::MakePlan)).plan(pose(p.start_x, p.start_y), pose(500.0, 500.0));
  EXPECT_FALSE(m.ok);
  EXPECT_EQ(m.failure, PlanFailure::EmptyPlan) << m.reason;
}
}  // namespace

int main(int argc, char** argv)
{
  testing::InitGoogleTest(&argc, argv);
  ros::init(argc, argv, "test_bridge_client_node");
  ros::NodeHandle nh;  // starts the node
  return RUN_ALL_TESTS();
}
