"""A stand-in for move_base's global costmap in the rostests (a helper, not a test).

:class:`CostmapStandIn` publishes a cost array (costmap_2d's 0..255) the way costmap_2d's
``Costmap2DPublisher`` does (costmap_2d/src/costmap_2d_publisher.cpp, noetic-devel): the
full nav_msgs/OccupancyGrid on ``<topic>`` (origin at the corner of cell (0, 0), orientation
w = 1, stamped now), and after that only a map_msgs/OccupancyGridUpdate on
``<topic>_updates`` with the bounding window of the cells changed since the last publish,
stamped now; every value goes through costmap_2d's ``cost_translation_table``, written out
here again from that source (not taken from the package under test).
"""

import numpy as np
import rospy
from map_msgs.msg import OccupancyGridUpdate
from nav_msgs.msg import OccupancyGrid

__all__ = ["CostmapStandIn", "costs_of_grid", "translate"]

LETHAL, INSCRIBED, NO_INFORMATION = 254, 253, 255


def _table():
    table = [0] * 256
    table[253], table[254], table[255] = 99, 100, -1
    for i in range(1, 253):
        table[i] = 1 + (97 * (i - 1)) // 251
    return np.array(table, dtype=np.int8)


TABLE = _table()


def translate(costs):
    """OccupancyGrid values of costs, as costmap_2d sends them."""
    return TABLE[np.asarray(costs, dtype=np.intp)]


def costs_of_grid(occupied, resolution, inscribed=0.1, inflation=0.4):
    """A costmap of an occupancy mask as an inflation layer makes it: 254 on the obstacles,
    253 within ``inscribed`` m, costs falling from 252 to 1 up to ``inflation`` m, 0 beyond.
    Only the 254 cells are obstacles for the planner with its default ``obstacle_cost``."""
    import cv2

    free = (~occupied).astype(np.uint8)
    dist = cv2.distanceTransform(free, cv2.DIST_L2, 5) * resolution
    costs = np.zeros(occupied.shape, dtype=np.int16)
    ramp = (dist > inscribed) & (dist <= inflation)
    costs[ramp] = np.clip(
        1 + (251 * (inflation - dist[ramp]) / (inflation - inscribed)).astype(int), 1, 252
    )
    costs[(dist <= inscribed) & ~occupied] = INSCRIBED
    costs[occupied] = LETHAL
    return costs.astype(np.uint8)


class CostmapStandIn:
    """Publishes ``costs`` (an (H, W) uint8 array, row 0 at the origin) as costmap_2d does."""

    def __init__(self, topic, costs, resolution, origin=(0.0, 0.0), frame_id="map"):
        self.costs = np.array(costs, dtype=np.uint8)
        self.resolution = float(resolution)
        self.origin = origin
        self.frame_id = frame_id
        self.pub_full = rospy.Publisher(topic, OccupancyGrid, queue_size=1, latch=True)
        self.pub_update = rospy.Publisher(topic + "_updates", OccupancyGridUpdate, queue_size=10)
        self._dirty = None  # (x0, y0, xn, yn) as costmap_2d's x0_, y0_, xn_, yn_

    def full_message(self, resolution=None):
        h, w = self.costs.shape
        msg = OccupancyGrid()
        msg.header.frame_id = self.frame_id
        msg.header.stamp = rospy.Time.now()
        msg.info.resolution = self.resolution if resolution is None else resolution
        msg.info.width, msg.info.height = w, h
        msg.info.origin.position.x, msg.info.origin.position.y = self.origin
        msg.info.origin.orientation.w = 1.0
        msg.data = translate(self.costs).ravel().tolist()
        return msg

    def publish_full(self):
        """The full grid (costmap_2d: the first time, and after a resize); returns its stamp."""
        msg = self.full_message()
        self.pub_full.publish(msg)
        self._dirty = None
        return msg.header.stamp

    def set_costs(self, rows, cols, value):
        """Change a block of cells (slices); remembered for the next :meth:`publish_update`."""
        self.costs[rows, cols] = value
        r, c = range(*rows.indices(self.costs.shape[0])), range(*cols.indices(self.costs.shape[1]))
        window = (c.start, r.start, c.stop, r.stop)
        if self._dirty is None:
            self._dirty = window
        else:
            d = self._dirty
            self._dirty = (
                min(d[0], window[0]),
                min(d[1], window[1]),
                max(d[2], window[2]),
                max(d[3], window[3]),
            )

    def update_message(self, window=None):
        x0, y0, xn, yn = self._dirty if window is None else window
        msg = OccupancyGridUpdate()
        msg.header.stamp = rospy.Time.now()
        msg.header.frame_id = self.frame_id
        msg.x, msg.y = x0, y0
        msg.width, msg.height = xn - x0, yn - y0
        msg.data = translate(self.costs[y0:yn, x0:xn]).ravel().tolist()
        return msg

    def publish_update(self):
        """The window of the cells changed since the last publish; returns its stamp (None:
        nothing changed, nothing sent, as costmap_2d)."""
        if self._dirty is None:
            return None
        msg = self.update_message()
        self.pub_update.publish(msg)
        self._dirty = None
        return msg.header.stamp
