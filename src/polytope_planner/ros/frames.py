"""tf lookups of the nodes: the robot's pose and poses given in another frame."""

import numpy as np
import rospy
import tf2_ros

from . import conversions as conv

__all__ = ["TF_ERRORS", "Frames"]

#: what a failed lookup raises
TF_ERRORS = (
    tf2_ros.LookupException,
    tf2_ros.ExtrapolationException,
    tf2_ros.ConnectivityException,
    tf2_ros.TimeoutException,
)


class Frames:
    """A tf listener; every lookup waits at most ``timeout`` seconds for the latest transform."""

    def __init__(self, timeout):
        self.buffer = tf2_ros.Buffer()
        self.listener = tf2_ros.TransformListener(self.buffer)
        self.timeout = rospy.Duration(timeout)

    def xy_yaw(self, xy, yaw, source, target):
        """``(xy, yaw)`` of a 2D pose in ``source`` expressed in ``target``; raises one of
        :data:`TF_ERRORS`."""
        if source.lstrip("/") == target.lstrip("/"):
            return np.asarray(xy, dtype=float), yaw
        t = self.buffer.lookup_transform(target, source, rospy.Time(0), self.timeout)
        return conv.transform_xy_yaw(t.transform, xy, yaw)

    def origin(self, source, target):
        """``(xy, yaw)`` of frame ``source``'s origin in ``target`` (e.g. the robot's pose),
        or None without a transform."""
        try:
            return self.xy_yaw((0.0, 0.0), 0.0, source, target)
        except TF_ERRORS:
            return None
