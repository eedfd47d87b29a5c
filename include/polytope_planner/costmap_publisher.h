// Publishes move_base's costmap to bspline_path_planner_node, only what changed (no nav_core).
//
// The same two topics and values as costmap_2d's Costmap2DPublisher: <topic>
// (nav_msgs/OccupancyGrid, the full grid; a new subscriber gets the last published version at
// once, as costmap_2d's onNewSubscription does) and <topic>_updates
// (map_msgs/OccupancyGridUpdate, the bounding window of the changed cells), costs translated
// by costmap_2d's cost_translation_table. Unlike costmap_2d's publisher it runs when asked
// (in makePlan, under the costmap's mutex), so the node gets exactly the state the plan is
// made on, whatever the costmap's publish_frequency.
#ifndef POLYTOPE_PLANNER_COSTMAP_PUBLISHER_H
#define POLYTOPE_PLANNER_COSTMAP_PUBLISHER_H

#include <cstdint>
#include <mutex>
#include <string>
#include <vector>

#include <nav_msgs/OccupancyGrid.h>

#include <ros/node_handle.h>
#include <ros/publisher.h>
#include <ros/time.h>

namespace polytope_planner
{
/// costmap_2d's cost (0..255) as an OccupancyGrid value: 0 -> 0, 1..252 -> 1..98,
/// 253 (inscribed) -> 99, 254 (lethal) -> 100, 255 (no information) -> -1.
std::int8_t translateCost(unsigned char cost);

/// A costmap's cells and geometry, borrowed (costmap_2d::Costmap2D's char map and getters).
struct CostmapView
{
  const unsigned char* data = nullptr;  ///< size_x * size_y costs, row-major from the origin
  unsigned int size_x = 0;
  unsigned int size_y = 0;
  double resolution = 0.0;
  double origin_x = 0.0;  ///< world position of the corner of cell (0, 0)
  double origin_y = 0.0;
  std::string frame_id;
};

/// Cells [x0, x1) x [y0, y1); empty when x0 >= x1.
struct CellWindow
{
  unsigned int x0 = 0;
  unsigned int y0 = 0;
  unsigned int x1 = 0;
  unsigned int y1 = 0;
  bool empty() const { return x0 >= x1 || y0 >= y1; }
};

/// The bounding window of the cells where `current` differs from `previous` (both
/// size_x * size_y, row-major); empty when none does.
CellWindow changedWindow(const std::vector<unsigned char>& previous, const unsigned char* current,
                         unsigned int size_x, unsigned int size_y);

/// What the last CostmapDiffPublisher::publish() sent.
enum class CostmapSent
{
  Full,     ///< the full grid (first time, size/origin/resolution changed, or a new subscriber)
  Update,   ///< the window of the changed cells
  Nothing,  ///< no cell changed
};

/// Keeps a copy of the last published costmap and publishes the difference.
class CostmapDiffPublisher
{
public:
  /// Advertises `topic` and `topic`_updates in `nh`'s namespace.
  CostmapDiffPublisher(ros::NodeHandle& nh, const std::string& topic);

  /// Publishes `view` against the last published copy: the full grid, an update of the
  /// changed window, or nothing. Returns the stamp of the version the subscriber now has:
  /// `now` for a new version (made later than the previous stamp when `now` is not, e.g. a
  /// paused simulated clock), the previous stamp when nothing changed.
  ros::Time publish(const CostmapView& view, const ros::Time& now);

  /// Forget the published copy: the next publish() sends the full grid (e.g. after the
  /// planner node did not get a version).
  void reset();

  CostmapSent lastSent() const;
  ros::Time lastStamp() const;
  std::string fullTopic() const { return full_pub_.getTopic(); }
  std::string updatesTopic() const { return update_pub_.getTopic(); }

private:
  /// The last published version as a full grid (mutex_ held).
  nav_msgs::OccupancyGrid fullGrid() const;
  void onSubscriber(const ros::SingleSubscriberPublisher& pub);

  mutable std::mutex mutex_;  ///< publish() runs in makePlan, onSubscriber() in a roscpp thread
  ros::Publisher full_pub_;
  ros::Publisher update_pub_;
  std::vector<unsigned char> published_;
  unsigned int size_x_ = 0;
  unsigned int size_y_ = 0;
  double resolution_ = 0.0;
  double origin_x_ = 0.0;
  double origin_y_ = 0.0;
  std::string frame_id_;
  ros::Time stamp_;
  bool resend_full_ = true;
  CostmapSent last_sent_ = CostmapSent::Nothing;
};

}  // namespace polytope_planner

#endif  // POLYTOPE_PLANNER_COSTMAP_PUBLISHER_H
