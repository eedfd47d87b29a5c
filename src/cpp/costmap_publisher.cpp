// CostmapDiffPublisher: move_base's costmap to bspline_path_planner_node, only what changed.
#include "polytope_planner/costmap_publisher.h"

#include <algorithm>

#include <map_msgs/OccupancyGridUpdate.h>
#include <ros/single_subscriber_publisher.h>
#include <nav_msgs/OccupancyGrid.h>

namespace polytope_planner
{
std::int8_t translateCost(unsigned char cost)
{
  // costmap_2d_publisher.cpp's cost_translation_table
  switch (cost)
  {
    case 0:
      return 0;
    case 253:
      return 99;
    case 254:
      return 100;
    case 255:
      return -1;
    default:
      return static_cast<std::int8_t>(1 + (97 * (cost - 1)) / 251);
  }
}

CellWindow changedWindow(const std::vector<unsigned char>& previous, const unsigned char* current,
                         unsigned int size_x, unsigned int size_y)
{
  CellWindow w;
  w.x0 = size_x;
  w.y0 = size_y;
  for (unsigned int y = 0; y < size_y; ++y)
  {
    const unsigned char* a = previous.data() + static_cast<std::size_t>(y) * size_x;
    const unsigned char* b = current + static_cast<std::size_t>(y) * size_x;
    const auto first = std::mismatch(a, a + size_x, b);
    if (first.first == a + size_x)
    {
      continue;  // row unchanged
    }
    unsigned int last = size_x;
    while (last > 0 && a[last - 1] == b[last - 1])
    {
      --last;
    }
    w.x0 = std::min(w.x0, static_cast<unsigned int>(first.first - a));
    w.x1 = std::max(w.x1, last);
    w.y0 = std::min(w.y0, y);
    w.y1 = y + 1;
  }
  if (w.x1 == 0)
  {
    return CellWindow();
  }
  return w;
}

CostmapDiffPublisher::CostmapDiffPublisher(ros::NodeHandle& nh, const std::string& topic)
{
  // a new subscriber (the planner node, restarted or late; rviz) gets the last published
  // version, with its stamp, from onSubscriber(); the others are not disturbed
  full_pub_ = nh.advertise<nav_msgs::OccupancyGrid>(
      topic, 1, [this](const ros::SingleSubscriberPublisher& pub) { onSubscriber(pub); });
  update_pub_ = nh.advertise<map_msgs::OccupancyGridUpdate>(topic + "_updates", 10);
}

void CostmapDiffPublisher::reset()
{
  std::lock_guard<std::mutex> lock(mutex_);
  resend_full_ = true;
}

CostmapSent CostmapDiffPublisher::lastSent() const
{
  std::lock_guard<std::mutex> lock(mutex_);
  return last_sent_;
}

ros::Time CostmapDiffPublisher::lastStamp() const
{
  std::lock_guard<std::mutex> lock(mutex_);
  return stamp_;
}

void CostmapDiffPublisher::onSubscriber(const ros::SingleSubscriberPublisher& pub)
{
  std::lock_guard<std::mutex> lock(mutex_);
  if (!published_.empty())
  {
    pub.publish(fullGrid());
  }
}

nav_msgs::OccupancyGrid CostmapDiffPublisher::fullGrid() const
{
  nav_msgs::OccupancyGrid grid;
  grid.header.frame_id = frame_id_;
  grid.header.stamp = stamp_;
  grid.info.map_load_time = stamp_;
  grid.info.resolution = static_cast<float>(resolution_);
  grid.info.width = size_x_;
  grid.info.height = size_y_;
  grid.info.origin.position.x = origin_x_;
  grid.info.origin.position.y = origin_y_;
  grid.info.origin.orientation.w = 1.0;
  grid.data.resize(published_.size());
  for (std::size_t i = 0; i < published_.size(); ++i)
  {
    grid.data[i] = translateCost(published_[i]);
  }
  return grid;
}

ros::Time CostmapDiffPublisher::publish(const CostmapView& view, const ros::Time& now)
{
  std::lock_guard<std::mutex> lock(mutex_);
  const std::size_t n = static_cast<std::size_t>(view.size_x) * view.size_y;
  const bool full = resend_full_ || view.size_x != size_x_ || view.size_y != size_y_ ||
                    view.resolution != resolution_ || view.origin_x != origin_x_ || view.origin_y != origin_y_ ||
                    view.frame_id != frame_id_ || published_.size() != n;
  CellWindow window;
  if (!full)
  {
    window = changedWindow(published_, view.data, view.size_x, view.size_y);
    if (window.empty())
    {
      last_sent_ = CostmapSent::Nothing;
      return stamp_;
    }
  }
  // a new version is stamped after the previous one, even where the clock stands still
  stamp_ = now > stamp_ ? now : stamp_ + ros::Duration(0, 1);
  if (full)
  {
    published_.assign(view.data, view.data + n);
    size_x_ = view.size_x;
    size_y_ = view.size_y;
    resolution_ = view.resolution;
    origin_x_ = view.origin_x;
    origin_y_ = view.origin_y;
    frame_id_ = view.frame_id;
    resend_full_ = false;
    full_pub_.publish(fullGrid());
    last_sent_ = CostmapSent::Full;
    return stamp_;
  }
  map_msgs::OccupancyGridUpdate update;
  update.header.frame_id = view.frame_id;
  update.header.stamp = stamp_;
  update.x = static_cast<int>(window.x0);
  update.y = static_cast<int>(window.y0);
  update.width = window.x1 - window.x0;
  update.height = window.y1 - window.y0;
  update.data.resize(static_cast<std::size_t>(update.width) * update.height);
  std::size_t i = 0;
  for (unsigned int y = window.y0; y < window.y1; ++y)
  {
    for (unsigned int x = window.x0; x < window.x1; ++x)
    {
      const std::size_t k = static_cast<std::size_t>(y) * view.size_x + x;
      update.data[i++] = translateCost(view.data[k]);
      published_[k] = view.data[k];
    }
  }
  update_pub_.publish(update);
  last_sent_ = CostmapSent::Update;
  return stamp_;
}

}  // namespace polytope_planner
