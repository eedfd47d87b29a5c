// PlanServiceClient against mock plan_path / make_plan services hosted in this test process:
// every failure reason (status, timeout, service down, handler error, frames, empty plan) and
// the success path, the honest-result checks (start or goal moved, goal in another region), plus
// parameter validation; and the costmap publisher (costmap_2d's values, full grid / window
// updates) against subscribers in this process.
#include <atomic>
#include <chrono>
#include <cmath>
#include <memory>
#include <mutex>
#include <stdexcept>
#include <string>
#include <thread>

#include <gtest/gtest.h>
#include <map_msgs/OccupancyGridUpdate.h>
#include <nav_msgs/GetPlan.h>
#include <nav_msgs/OccupancyGrid.h>
#include <ros/ros.h>

#include "polytope_planner/PlanPath.h"
#include "polytope_planner/costmap_publisher.h"
#include "polytope_planner/plan_service_client.h"

using polytope_planner::loadPlanServiceConfig;
using polytope_planner::PlanFailure;
using polytope_planner::PlanPath;
using polytope_planner::PlanResult;
using polytope_planner::PlanServiceClient;
using polytope_planner::PlanServiceConfig;
using polytope_planner::ServiceType;
using polytope_planner::CellWindow;
using polytope_planner::CostmapDiffPublisher;
using polytope_planner::CostmapSent;
using polytope_planner::CostmapView;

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
constexpr double kGoalMoved = 7.0;   // a path, goal_moved 0.4 m
constexpr double kStartMoved = 8.0;  // a path, start_moved 0.3 m
constexpr double kOtherRegion = 9.0;  // a path to the moved goal, goal_other_region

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
      res.map_stamp = req.costmap_stamp;  // "planned on the version asked for"
      res.goal_moved = mode == kGoalMoved ? 0.4 : mode == kOtherRegion ? 2.0 : 0.0;
      res.start_moved = mode == kStartMoved ? 0.3 : 0.0;
      res.goal_other_region = mode == kOtherRegion;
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

TEST_F(ClientTest, PlanPathSendsCostmapStampOffsetAndTolerance)
{
  PlanServiceConfig c = config();
  c.tolerance = 0.5;
  c.safety_offset = 0.25;
  const ros::Time stamp(12, 34);
  const PlanResult r = PlanServiceClient(c).plan(pose(0.0, 0.0), pose(kOk, 1.0), stamp);
  ASSERT_TRUE(r.ok) << r.reason;
  const PlanPath::Request sent = mock_->lastRequest();
  EXPECT_EQ(sent.costmap_stamp, stamp);
  EXPECT_DOUBLE_EQ(sent.safety_offset, 0.25);
  EXPECT_DOUBLE_EQ(sent.max_move, 0.5);
  EXPECT_EQ(r.map_stamp, stamp);
  // defaults: no stamp, the node's offset and max_move
  ASSERT_TRUE(PlanServiceClient(config()).plan(pose(0.0, 0.0), pose(kOk, 1.0)).ok);
  const PlanPath::Request plain = mock_->lastRequest();
  EXPECT_TRUE(plain.costmap_stamp.isZero());
  EXPECT_EQ(plain.safety_offset, 0.0);
  EXPECT_EQ(plain.max_move, 0.0);
}

TEST_F(ClientTest, StartOrGoalMovedBeyondTheToleranceFails)
{
  const PlanResult goal = PlanServiceClient(config()).plan(pose(0.0, 0.0), pose(kGoalMoved, 1.0));
  EXPECT_FALSE(goal.ok);
  EXPECT_EQ(goal.failure, PlanFailure::PointMoved);
  EXPECT_TRUE(goal.plan.empty());
  EXPECT_DOUBLE_EQ(goal.goal_moved, 0.4);
  EXPECT_NE(goal.reason.find("moved the goal by 0.4 m"), std::string::npos) << goal.reason;
  EXPECT_NE(goal.reason.find("tolerance of 0 m"), std::string::npos) << goal.reason;

  PlanServiceConfig c = config();
  c.tolerance = 0.4;  // a move up to the tolerance is accepted
  const PlanResult within = PlanServiceClient(c).plan(pose(0.0, 0.0), pose(kGoalMoved, 1.0));
  ASSERT_TRUE(within.ok) << within.reason;
  EXPECT_DOUBLE_EQ(within.goal_moved, 0.4);

  c.tolerance = 0.2;
  const PlanResult start = PlanServiceClient(c).plan(pose(0.0, 0.0), pose(kStartMoved, 1.0));
  EXPECT_FALSE(start.ok);
  EXPECT_EQ(start.failure, PlanFailure::PointMoved);
  EXPECT_NE(start.reason.find("moved the start by 0.3 m"), std::string::npos) << start.reason;

  c.start_tolerance = 0.3;  // the start (only) may move by max(tolerance, start_tolerance)
  const PlanResult in_margin = PlanServiceClient(c).plan(pose(0.0, 0.0), pose(kStartMoved, 1.0));
  ASSERT_TRUE(in_margin.ok) << in_margin.reason;
  EXPECT_DOUBLE_EQ(in_margin.start_moved, 0.3);
  c.tolerance = 0.0;
  const PlanResult goal_margin = PlanServiceClient(c).plan(pose(0.0, 0.0), pose(kGoalMoved, 1.0));
  EXPECT_FALSE(goal_margin.ok);  // the margin does not apply to the goal
  EXPECT_EQ(goal_margin.failure, PlanFailure::PointMoved);
}

TEST_F(ClientTest, GoalInAnotherRegionFailsWhateverTheTolerance)
{
  PlanServiceConfig c = config();
  c.tolerance = 10.0;
  const PlanResult r = PlanServiceClient(c).plan(pose(0.0, 0.0), pose(kOtherRegion, 1.0));
  EXPECT_FALSE(r.ok);
  EXPECT_EQ(r.failure, PlanFailure::GoalOtherRegion);
  EXPECT_TRUE(r.goal_other_region);
  EXPECT_NE(r.reason.find("cannot reach"), std::string::npos) << r.reason;
  EXPECT_EQ(polytope_planner::toString(r.failure), "goal_other_region");
}

// ------------------------------------------------------------------ costmap publisher
int referenceTranslation(int cost)  // costmap_2d_publisher.cpp's table, one value at a time
{
  if (cost == 0)
  {
    return 0;
  }
  if (cost == 253)
  {
    return 99;
  }
  if (cost == 254)
  {
    return 100;
  }
  if (cost == 255)
  {
    return -1;
  }
  return 1 + (97 * (cost - 1)) / 251;
}

TEST(Costmap, TranslationIsCostmap2dsTable)
{
  for (int cost = 0; cost < 256; ++cost)
  {
    EXPECT_EQ(polytope_planner::translateCost(static_cast<unsigned char>(cost)), referenceTranslation(cost)) << cost;
  }
  EXPECT_EQ(polytope_planner::translateCost(252), 98);
  EXPECT_EQ(polytope_planner::translateCost(1), 1);
}

TEST(Costmap, ChangedWindowBoundsEveryChangedCell)
{
  const unsigned int nx = 7, ny = 5;
  std::vector<unsigned char> before(nx * ny, 0);
  std::vector<unsigned char> now = before;
  EXPECT_TRUE(polytope_planner::changedWindow(before, now.data(), nx, ny).empty());
  now[1 * nx + 5] = 254;  // (x 5, y 1)
  now[3 * nx + 2] = 10;   // (x 2, y 3)
  const CellWindow w = polytope_planner::changedWindow(before, now.data(), nx, ny);
  EXPECT_EQ(w.x0, 2u);
  EXPECT_EQ(w.x1, 6u);
  EXPECT_EQ(w.y0, 1u);
  EXPECT_EQ(w.y1, 4u);
  now = before;
  now[nx * ny - 1] = 255;  // the last cell
  const CellWindow last = polytope_planner::changedWindow(before, now.data(), nx, ny);
  EXPECT_EQ(last.x0, nx - 1);
  EXPECT_EQ(last.x1, nx);
  EXPECT_EQ(last.y0, ny - 1);
  EXPECT_EQ(last.y1, ny);
}

// Keeps what the two costmap topics deliver.
struct CostmapListener
{
  explicit CostmapListener(ros::NodeHandle& nh, const std::string& topic)
  {
    full_sub = nh.subscribe(topic, 10, &CostmapListener::onFull, this);
    update_sub = nh.subscribe(topic + "_updates", 10, &CostmapListener::onUpdate, this);
  }
  void onFull(const nav_msgs::OccupancyGrid& msg)
  {
    std::lock_guard<std::mutex> lock(mutex);
    fulls.push_back(msg);
  }
  void onUpdate(const map_msgs::OccupancyGridUpdate& msg)
  {
    std::lock_guard<std::mutex> lock(mutex);
    updates.push_back(msg);
  }
  bool waitFor(std::size_t n_full, std::size_t n_update, double timeout = 5.0)
  {
    const auto end = std::chrono::steady_clock::now() + std::chrono::duration<double>(timeout);
    while (std::chrono::steady_clock::now() < end)
    {
      {
        std::lock_guard<std::mutex> lock(mutex);
        if (fulls.size() >= n_full && updates.size() >= n_update)
        {
          return true;
        }
      }
      std::this_thread::sleep_for(std::chrono::milliseconds(10));
    }
    return false;
  }
  std::mutex mutex;
  std::vector<nav_msgs::OccupancyGrid> fulls;
  std::vector<map_msgs::OccupancyGridUpdate> updates;
  ros::Subscriber full_sub;
  ros::Subscriber update_sub;
};

TEST(Costmap, PublisherSendsTheFullGridThenOnlyChangedWindows)
{
  ros::NodeHandle nh("~costmap_test");
  CostmapDiffPublisher pub(nh, "costmap");
  CostmapListener listener(nh, "costmap");
  const auto connected = std::chrono::steady_clock::now() + std::chrono::seconds(5);
  while (listener.update_sub.getNumPublishers() == 0 && std::chrono::steady_clock::now() < connected)
  {
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  }
  const unsigned int nx = 6, ny = 4;
  std::vector<unsigned char> cells(nx * ny, 0);
  cells[0] = 254;
  cells[nx + 1] = 128;
  cells[2 * nx + 2] = 255;
  CostmapView view;
  view.data = cells.data();
  view.size_x = nx;
  view.size_y = ny;
  view.resolution = 0.05;
  view.origin_x = -1.0;
  view.origin_y = 2.0;
  view.frame_id = "map";

  const ros::Time s0 = pub.publish(view, ros::Time(100, 0));
  EXPECT_EQ(pub.lastSent(), CostmapSent::Full);
  EXPECT_EQ(s0, ros::Time(100, 0));
  ASSERT_TRUE(listener.waitFor(1, 0));
  {
    std::lock_guard<std::mutex> lock(listener.mutex);
    const nav_msgs::OccupancyGrid& g = listener.fulls.back();
    EXPECT_EQ(g.header.stamp, s0);
    EXPECT_EQ(g.header.frame_id, "map");
    EXPECT_EQ(g.info.width, nx);
    EXPECT_EQ(g.info.height, ny);
    EXPECT_FLOAT_EQ(g.info.resolution, 0.05f);
    EXPECT_DOUBLE_EQ(g.info.origin.position.x, -1.0);
    EXPECT_DOUBLE_EQ(g.info.origin.position.y, 2.0);
    EXPECT_DOUBLE_EQ(g.info.origin.orientation.w, 1.0);
    ASSERT_EQ(g.data.size(), cells.size());
    for (std::size_t i = 0; i < cells.size(); ++i)
    {
      EXPECT_EQ(g.data[i], referenceTranslation(cells[i])) << i;
    }
  }

  // nothing changed: nothing sent, the same stamp
  EXPECT_EQ(pub.publish(view, ros::Time(101, 0)), s0);
  EXPECT_EQ(pub.lastSent(), CostmapSent::Nothing);

  // two cells changed: one update of their bounding window, a new stamp
  cells[1 * nx + 4] = 254;  // (4, 1)
  cells[2 * nx + 3] = 0;    // (3, 2)
  cells[2 * nx + 2] = 0;    // (2, 2)
  const ros::Time s1 = pub.publish(view, ros::Time(102, 0));
  EXPECT_EQ(pub.lastSent(), CostmapSent::Update);
  EXPECT_EQ(s1, ros::Time(102, 0));
  ASSERT_TRUE(listener.waitFor(1, 1));
  {
    std::lock_guard<std::mutex> lock(listener.mutex);
    const map_msgs::OccupancyGridUpdate& u = listener.updates.back();
    EXPECT_EQ(u.header.stamp, s1);
    EXPECT_EQ(u.x, 2);
    EXPECT_EQ(u.y, 1);
    EXPECT_EQ(u.width, 3u);
    EXPECT_EQ(u.height, 2u);
    ASSERT_EQ(u.data.size(), 6u);
    for (unsigned int y = 0; y < u.height; ++y)
    {
      for (unsigned int x = 0; x < u.width; ++x)
      {
        EXPECT_EQ(u.data[y * u.width + x], referenceTranslation(cells[(u.y + y) * nx + u.x + x]));
      }
    }
  }

  // a stopped clock still gives a later stamp; a resize sends the full grid again
  cells[0] = 0;
  const ros::Time s2 = pub.publish(view, ros::Time(102, 0));
  EXPECT_GT(s2, s1);
  std::vector<unsigned char> bigger((nx + 2) * ny, 0);
  view.data = bigger.data();
  view.size_x = nx + 2;
  pub.publish(view, ros::Time(103, 0));
  EXPECT_EQ(pub.lastSent(), CostmapSent::Full);
  // reset(): the full grid again, though nothing changed
  pub.reset();
  const ros::Time s4 = pub.publish(view, ros::Time(104, 0));
  EXPECT_EQ(pub.lastSent(), CostmapSent::Full);
  ASSERT_TRUE(listener.waitFor(3, 2));

  // an update after the full grid; the subscriber gets no full grid it did not need (a late
  // subscriber's own full grid is checked across processes, in bridge_move_base.test: roscpp's
  // in-process links do not deliver a SingleSubscriberPublisher's message)
  bigger[3] = 254;
  const ros::Time s5 = pub.publish(view, ros::Time(105, 0));
  EXPECT_EQ(pub.lastSent(), CostmapSent::Update);
  EXPECT_GT(s5, s4);
  EXPECT_EQ(pub.lastStamp(), s5);
  ASSERT_TRUE(listener.waitFor(3, 3));
  std::this_thread::sleep_for(std::chrono::milliseconds(200));
  std::lock_guard<std::mutex> lock(listener.mutex);
  EXPECT_EQ(listener.fulls.size(), 3u);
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
