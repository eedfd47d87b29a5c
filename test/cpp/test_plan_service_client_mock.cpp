// PlanServiceClient against mock plan_path / make_plan services hosted in this test process:
// every failure reason (status, timeout, service down, handler error, frames, empty plan) and
// the success path, plus parameter validation.
#include <atomic>
#include <chrono>
#include <cmath>
#include <memory>
#include <mutex>
#include <stdexcept>
#include <string>
#include <thread>

#include <gtest/gtest.h>
#include <nav_msgs/GetPlan.h>
#include <ros/ros.h>

#include "polytope_planner/PlanPath.h"
#include "polytope_planner/plan_service_client.h"

using polytope_planner::loadPlanServiceConfig;
using polytope_planner::PlanFailure;
using polytope_planner::PlanPath;
using polytope_planner::PlanResult;
using polytope_planner::PlanServiceClient;
using polytope_planner::PlanServiceConfig;
using polytope_planner::ServiceType;

namespace
{
geometry_msgs::PoseStamped pose(double x, double y, double yaw = 0.0, const std::string& frame = "map")
{
  geometry_msgs::PoseStamped p;
  p.header.frame_id = frame;
  p.pose.position.x = x;
  p.pose.position.y = y;
  p.pose.orientation.z = std::sin(0.5 * yaw);
  p.pose.orientation.w = std::cos(0.5 * yaw);
  return p;
}

// A straight path start -> goal with `n` poses; orientation left all zero (invalid) and pose
// frames empty, as a minimal server may send them.
nav_msgs::Path straightPath(const geometry_msgs::PoseStamped& start, const geometry_msgs::PoseStamped& goal,
                            const std::string& frame, int n = 5)
{
  nav_msgs::Path path;
  path.header.frame_id = frame;
  for (int k = 0; k < n; ++k)
  {
    const double t = static_cast<double>(k) / (n - 1);
    geometry_msgs::PoseStamped p;
    p.pose.position.x = start.pose.position.x + t * (goal.pose.position.x - start.pose.position.x);
    p.pose.position.y = start.pose.position.y + t * (goal.pose.position.y - start.pose.position.y);
    path.poses.push_back(p);
  }
  return path;
}

// What the mock does, chosen by the goal's x coordinate so each test is self-contained.
constexpr double kOk = 1.0;
constexpr double kStatus = 2.0;      // status 7 + message
constexpr double kSlow = 3.0;        // sleeps 1.5 s, then answers
constexpr double kRaise = 4.0;       // handler returns false (rospy: raises)
constexpr double kEmpty = 5.0;       // status 0 but no poses
constexpr double kOtherFrame = 6.0;  // path in frame "odom"

class MockPlanner
{
public:
  explicit MockPlanner(ros::NodeHandle& nh)
  {
    plan_path_ = nh.advertiseService("/mock_planner/plan_path", &MockPlanner::onPlanPath, this);
    make_plan_ = nh.advertiseService("/mock_planner/make_plan", &MockPlanner::onMakePlan, this);
  }

  std::atomic<int> calls{0};

  PlanPath::Request lastRequest()
  {
    std::lock_guard<std::mutex> lock(mutex_);
    return last_request_;
  }

  float lastTolerance()
  {
    std::lock_guard<std::mutex> lock(mutex_);
    return last_tolerance_;
  }

private:
  bool onPlanPath(PlanPath::Request& req, PlanPath::Response& res)
  {
    ++calls;
    {
      std::lock_guard<std::mutex> lock(mutex_);
      last_request_ = req;
    }
    const double mode = req.goal.pose.position.x;
    bool ok = true;
    if (mode == kSlow)
    {
      std::this_thread::sleep_for(std::chrono::milliseconds(1500));
    }
    if (mode == kStatus)
    {
      res.status = 7;
      res.message = "PointTooFarError: goal (2, 0) is 1.8 m from the free space";
    }
    else if (mode == kRaise)
    {
      ok = false;
    }
    else if (mode == kEmpty)
    {
      res.path.header.frame_id = "map";
    }
    else
    {
      res.path = straightPath(req.start, req.goal, mode == kOtherFrame ? "odom" : "map");
    }
    return ok;
  }

  bool onMakePlan(nav_msgs::GetPlan::Request& req, nav_msgs::GetPlan::Response& res)
  {
    ++calls;
    {
      std::lock_guard<std::mutex> lock(mutex_);
      last_tolerance_ = req.tolerance;
    }
    if (req.goal.pose.position.x != kEmpty)
    {
      res.plan = straightPath(req.start, req.goal, "map", 3);
    }
    return true;
  }

  std::mutex mutex_;
  PlanPath::Request last_request_;
  float last_tolerance_ = -1.0f;
  ros::ServiceServer plan_path_;
  ros::ServiceServer make_plan_;
};

class ClientTest : public ::testing::Test
{
protected:
  static void SetUpTestCase()
  {
    nh_ = std::make_unique<ros::NodeHandle>();
    mock_ = std::make_unique<MockPlanner>(*nh_);
  }

  static void TearDownTestCase()
  {
    mock_.reset();
    nh_.reset();
  }

  static PlanServiceConfig config(ServiceType type = ServiceType::PlanPath, double timeout = 2.0)
  {
    PlanServiceConfig c;
    c.type = type;
    c.service_name = type == ServiceType::PlanPath ? "/mock_planner/plan_path" : "/mock_planner/make_plan";
    c.timeout = timeout;
    c.frame_id = "map";
    return c;
  }

  static std::unique_ptr<ros::NodeHandle> nh_;
  static std::unique_ptr<MockPlanner> mock_;
};
std::unique_ptr<ros::NodeHandle> ClientTest::nh_;
std::unique_ptr<MockPlanner> ClientTest::mock_;

TEST_F(ClientTest, PlanPathSuccessFillsFramesOrientationsAndLength)
{
  PlanServiceConfig c = config();
  c.method = "bezier_min";
  c.use_goal_heading = true;
  const PlanServiceClient client(c);
  const double goal_yaw = 1.0;
  const PlanResult r = client.plan(pose(0.0, 0.0), pose(kOk, 1.0, goal_yaw));
  ASSERT_TRUE(r.ok) << r.reason;
  EXPECT_EQ(r.failure, PlanFailure::None);
  EXPECT_TRUE(r.reason.empty());
  EXPECT_EQ(r.status, 0);
  ASSERT_EQ(r.plan.size(), 5u);
  EXPECT_NEAR(r.length, std::sqrt(2.0), 1e-9);
  for (const auto& p : r.plan)
  {
    EXPECT_EQ(p.header.frame_id, "map");
  }
  // invalid (zero) orientations replaced by the direction of travel, 45 degrees ...
  EXPECT_NEAR(r.plan[0].pose.orientation.z, std::sin(M_PI / 8), 1e-9);
  EXPECT_NEAR(r.plan[0].pose.orientation.w, std::cos(M_PI / 8), 1e-9);
  // ... and the last pose takes the goal's orientation
  EXPECT_NEAR(r.plan.back().pose.orientation.z, std::sin(0.5 * goal_yaw), 1e-9);
  // request fields are forwarded
  const PlanPath::Request sent = mock_->lastRequest();
  EXPECT_EQ(sent.method, "bezier_min");
  EXPECT_TRUE(sent.use_goal_heading);
  EXPECT_FALSE(sent.use_start_heading);
  EXPECT_EQ(sent.start.header.frame_id, "map");
  EXPECT_GE(r.elapsed, 0.0);
}

TEST_F(ClientTest, KeepGoalOrientationOffUsesDirectionOfTravel)
{
  PlanServiceConfig c = config();
  c.keep_goal_orientation = false;
  const PlanResult r = PlanServiceClient(c).plan(pose(0.0, 0.0), pose(kOk, 0.0, 2.0));
  ASSERT_TRUE(r.ok) << r.reason;
  EXPECT_NEAR(r.plan.back().pose.orientation.z, 0.0, 1e-9);
  EXPECT_NEAR(r.plan.back().pose.orientation.w, 1.0, 1e-9);
}

TEST_F(ClientTest, PlannerStatusIsReportedWithMessage)
{
  const PlanResult r = PlanServiceClient(config()).plan(pose(0.0, 0.0), pose(kStatus, 0.0));
  EXPECT_FALSE(r.ok);
  EXPECT_EQ(r.failure, PlanFailure::PlannerStatus);
  EXPECT_EQ(r.status, 7);
  EXPECT_NE(r.reason.find("status 7"), std::string::npos) << r.reason;
  EXPECT_NE(r.reason.find("PointTooFarError"), std::string::npos) << r.reason;
  EXPECT_TRUE(r.plan.empty());
}

TEST_F(ClientTest, TimeoutIsReportedPromptlyAndTheNextCallWorks)
{
  const PlanServiceClient client(config(ServiceType::PlanPath, 0.3));
  const auto t0 = std::chrono::steady_clock::now();
  const PlanResult r = client.plan(pose(0.0, 0.0), pose(kSlow, 0.0));
  const double waited = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  EXPECT_FALSE(r.ok);
  EXPECT_EQ(r.failure, PlanFailure::Timeout);
  EXPECT_EQ(r.status, -1);
  EXPECT_NE(r.reason.find("timeout of 0.3 s"), std::string::npos) << r.reason;
  EXPECT_NE(r.reason.find("/mock_planner/plan_path"), std::string::npos) << r.reason;
  EXPECT_GE(waited, 0.3);
  EXPECT_LT(waited, 1.2);  // the slow handler takes 1.5 s: we did not wait for it
  const PlanResult again = client.plan(pose(0.0, 0.0), pose(kOk, 0.0));
  EXPECT_TRUE(again.ok) << again.reason;
}

TEST_F(ClientTest, SlowAnswerWithinTheTimeoutIsAccepted)
{
  const PlanResult r = PlanServiceClient(config(ServiceType::PlanPath, 5.0)).plan(pose(0.0, 0.0), pose(kSlow, 0.0));
  EXPECT_TRUE(r.ok) << r.reason;
  EXPECT_GE(r.elapsed, 1.4);
}

TEST_F(ClientTest, ServiceDownIsReported)
{
  PlanServiceConfig c = config();
  c.service_name = "/no_such_planner/plan_path";
  const PlanServiceClient client(c);
  EXPECT_FALSE(client.serviceExists());
  const PlanResult r = client.plan(pose(0.0, 0.0), pose(kOk, 0.0));
  EXPECT_FALSE(r.ok);
  EXPECT_EQ(r.failure, PlanFailure::ServiceUnavailable);
  EXPECT_NE(r.reason.find("/no_such_planner/plan_path"), std::string::npos) << r.reason;
  EXPECT_NE(r.reason.find("not available"), std::string::npos) << r.reason;
}

TEST_F(ClientTest, HandlerErrorIsReported)
{
  const PlanResult r = PlanServiceClient(config()).plan(pose(0.0, 0.0), pose(kRaise, 0.0));
  EXPECT_FALSE(r.ok);
  EXPECT_EQ(r.failure, PlanFailure::CallFailed);
  EXPECT_NE(r.reason.find("failed"), std::string::npos) << r.reason;
}

TEST_F(ClientTest, EmptyPlanIsAFailure)
{
  const PlanResult r = PlanServiceClient(config()).plan(pose(0.0, 0.0), pose(kEmpty, 0.0));
  EXPECT_FALSE(r.ok);
  EXPECT_EQ(r.failure, PlanFailure::EmptyPlan);
  EXPECT_EQ(r.status, 0);
}

TEST_F(ClientTest, RequestInAnotherFrameIsRefusedWithoutCalling)
{
  const int before = mock_->calls;
  const PlanResult r = PlanServiceClient(config()).plan(pose(0.0, 0.0, 0.0, "odom"), pose(kOk, 0.0));
  EXPECT_FALSE(r.ok);
  EXPECT_EQ(r.failure, PlanFailure::InvalidRequest);
  EXPECT_NE(r.reason.find("odom"), std::string::npos) << r.reason;
  EXPECT_NE(r.reason.find("global frame map"), std::string::npos) << r.reason;
  EXPECT_EQ(mock_->calls, before);
  // a leading slash is the same frame
  EXPECT_TRUE(PlanServiceClient(config()).plan(pose(0.0, 0.0, 0.0, "/map"), pose(kOk, 0.0)).ok);
}

TEST_F(ClientTest, PlanInAnotherFrameIsRefusedUnlessFramesAreNotChecked)
{
  const PlanResult r = PlanServiceClient(config()).plan(pose(0.0, 0.0), pose(kOtherFrame, 0.0));
  EXPECT_FALSE(r.ok);
  EXPECT_EQ(r.failure, PlanFailure::InvalidPlan);
  EXPECT_NE(r.reason.find("frame odom"), std::string::npos) << r.reason;

  PlanServiceConfig c = config();
  c.frame_id.clear();
  const PlanResult unchecked = PlanServiceClient(c).plan(pose(0.0, 0.0), pose(kOtherFrame, 0.0));
  ASSERT_TRUE(unchecked.ok) << unchecked.reason;
  EXPECT_EQ(unchecked.plan.front().header.frame_id, "odom");
}

TEST_F(ClientTest, MakePlanForwardsToleranceAndReportsEmptyPlan)
{
  PlanServiceConfig c = config(ServiceType::MakePlan);
  c.tolerance = 0.25;
  const PlanServiceClient client(c);
  const PlanResult r = client.plan(pose(0.0, 0.0), pose(kOk, 2.0));
  ASSERT_TRUE(r.ok) << r.reason;
  EXPECT_EQ(r.plan.size(), 3u);
  EXPECT_NEAR(mock_->lastTolerance(), 0.25, 1e-6);
  EXPECT_EQ(r.status, -1);  // GetPlan has no status

  const PlanResult empty = client.plan(pose(0.0, 0.0), pose(kEmpty, 0.0));
  EXPECT_FALSE(empty.ok);
  EXPECT_EQ(empty.failure, PlanFailure::EmptyPlan);
  EXPECT_NE(empty.reason.find("/mock_planner/make_plan"), std::string::npos) << empty.reason;
}

TEST(Config, DefaultsAndDerivedServiceName)
{
  ros::NodeHandle nh("~defaults");
  const PlanServiceConfig c = loadPlanServiceConfig(nh);
  EXPECT_EQ(c.type, ServiceType::PlanPath);
  EXPECT_EQ(c.service_name, "/bspline_path_planner_node/plan_path");
  EXPECT_DOUBLE_EQ(c.timeout, 5.0);
  EXPECT_DOUBLE_EQ(c.tolerance, 0.0);
  EXPECT_TRUE(c.frame_id.empty());
  EXPECT_TRUE(c.keep_goal_orientation);

  ros::NodeHandle mp("~make_plan_cfg");
  mp.setParam("service_type", "make_plan");
  mp.setParam("timeout", 1.5);
  mp.setParam("tolerance", 0.3);
  const PlanServiceConfig m = loadPlanServiceConfig(mp);
  EXPECT_EQ(m.type, ServiceType::MakePlan);
  EXPECT_EQ(m.service_name, "/bspline_path_planner_node/make_plan");
  EXPECT_DOUBLE_EQ(m.timeout, 1.5);
  EXPECT_DOUBLE_EQ(m.tolerance, 0.3);

  ros::NodeHandle rel("~relative_cfg");
  rel.setParam("service_name", "planner/plan_path");
  EXPECT_EQ(loadPlanServiceConfig(rel).service_name, ros::names::resolve("planner/plan_path"));
}

TEST(Config, InvalidValuesAreRejectedWithTheirName)
{
  ros::NodeHandle bad_type("~bad_type");
  bad_type.setParam("service_type", "get_plan");
  try
  {
    loadPlanServiceConfig(bad_type);
    FAIL() << "service_type get_plan accepted";
  }
  catch (const std::invalid_argument& e)
  {
    const std::string what = e.what();
    EXPECT_NE(what.find("get_plan"), std::string::npos) << what;
    EXPECT_NE(what.find("plan_path, make_plan"), std::string::npos) << what;
  }

  ros::NodeHandle bad_timeout("~bad_timeout");
  bad_timeout.setParam("timeout", 0.0);
  EXPECT_THROW(loadPlanServiceConfig(bad_timeout), std::invalid_argument);

  ros::NodeHandle bad_tol("~bad_tol");
  bad_tol.setParam("tolerance", -1.0);
  EXPECT_THROW(loadPlanServiceConfig(bad_tol), std::invalid_argument);
}

TEST(Strings, FailureNamesAndFrames)
{
  EXPECT_EQ(polytope_planner::toString(PlanFailure::Timeout), "timeout");
  EXPECT_EQ(polytope_planner::toString(PlanFailure::ServiceUnavailable), "service_unavailable");
  EXPECT_EQ(polytope_planner::toString(ServiceType::MakePlan), "make_plan");
  EXPECT_TRUE(polytope_planner::sameFrame("/map", "map"));
  EXPECT_FALSE(polytope_planner::sameFrame("map", "odom"));
}
}  // namespace

int main(int argc, char** argv)
{
  testing::InitGoogleTest(&argc, argv);
  ros::init(argc, argv, "test_bridge_client_mock");
  ros::AsyncSpinner spinner(4);  // the mock's handlers run here, the slow one blocks one thread
  spinner.start();
  const int rc = RUN_ALL_TESTS();
  spinner.stop();
  ros::shutdown();
  return rc;
}
