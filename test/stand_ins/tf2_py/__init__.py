"""Test-only pure-Python stand-in of ``tf2_py``, the compiled core of ROS 1's tf2_ros.

Why it exists: Debian 12 packages tf2_ros as pure Python, but the ``tf2_py`` it imports wraps
tf2's C++ BufferCore in ``_tf2.cpython-311-x86_64-linux-gnu.so``, built for Debian's Python 3.11
only. To run this package's nodes under Python 3.8 (ROS Noetic's) and 3.12 in CI,
``tools/dev.sh`` links this directory into build/py-ros as ``tf2_py`` for those Pythons only;
Debian's real tf2_ros (Buffer, TransformListener, the broadcasters) runs on top of it unchanged.
It is never used under Debian's 3.11, where the real tf2_py is, nor on a ROS Noetic install,
where ros-noetic-tf2-py provides the real one, and nothing outside the tests imports it.

It ports tf2 0.7.6 (Debian's python3-tf2): ``tf2/src/buffer_core.cpp``, ``cache.cpp``,
``static_cache.cpp``, tf2's LinearMath (the same quaternion products, slerp and matrix round
trip) and the bindings of ``tf2_py/src/tf2_py.cpp`` (times go through ``to_sec()`` and
``ros::Time::fromSec`` as there; ``can_transform*_core`` return ``(int, message)``; errors are
the same exception classes with the same messages). A frame tree of child -> parent links, a
time-ordered cache per child (static links timeless), lookups at time 0 at the chain's latest
common time, interpolation (lerp, slerp) between cached stamps, extrapolation errors outside
them. test/unit/test_tf2_stand_in.py compares it with the real tf2_py on random trees where
that exists (3.11). Not ported: ``_chain`` and ``_allFramesAsDot`` (tf2_ros uses neither), the
C++ transformable-request callbacks, and the type warnings of ``set_transform``.
"""

import math
import sys
import threading

import rospy
from geometry_msgs.msg import TransformStamped

__all__ = [
    "BufferCore",
    "TransformException",
    "ConnectivityException",
    "LookupException",
    "ExtrapolationException",
    "InvalidArgumentException",
    "TimeoutException",
]


class TransformException(Exception):
    """Base of tf2's errors (``tf2.TransformException``)."""


class ConnectivityException(TransformException):
    """The frames are in different trees."""


class LookupException(TransformException):
    """A frame does not exist (or the tree has a loop)."""


class ExtrapolationException(TransformException):
    """The time is outside a link's cache."""


class InvalidArgumentException(TransformException):
    """An empty frame id or one starting with '/'."""


class TimeoutException(TransformException):
    """Raised by tf2_ros's buffer client, never by the core."""


DEFAULT_CACHE_TIME = 10  # s
MAX_GRAPH_DEPTH = 1000
_NS = 10**9
# tf2_msgs/TF2Error codes, and what lookup_transform raises for them
_OK, _LOOKUP, _CONNECTIVITY, _EXTRAPOLATION = 0, 1, 2, 3
_RAISE = {
    _LOOKUP: LookupException,
    _CONNECTIVITY: ConnectivityException,
    _EXTRAPOLATION: ExtrapolationException,
}
# how walk() ended (tf2's WalkEnding)
_IDENTITY, _TARGET_PARENT_OF_SOURCE, _SOURCE_PARENT_OF_TARGET, _FULL_PATH = range(4)
_Q0, _V0 = (0.0, 0.0, 0.0, 1.0), (0.0, 0.0, 0.0)


# ------------------------------------------------------------------------- time, as ros::Time
def _ns(t):
    """A rospy Time/Duration as tf2_py converts it: ``fromSec(t.to_sec())``, in integer ns."""
    s = float(t.to_sec())
    sec = math.floor(s)
    return sec * _NS + int(math.floor((s - sec) * 1e9 + 0.5))


def _sec(ns):
    """``toSec()`` of a time or duration in ns."""
    sec, nsec = divmod(ns, _NS)
    return float(sec) + 1e-9 * float(nsec)


# ---------------------------------------------------------------- LinearMath (x, y, z, w) tuples
def _qmul(a, b):
    ax, ay, az, aw = a
    bx, by, bz, bw = b
    return (
        aw * bx + ax * bw + ay * bz - az * by,
        aw * by + ay * bw + az * bx - ax * bz,
        aw * bz + az * bw + ax * by - ay * bx,
        aw * bw - ax * bx - ay * by - az * bz,
    )


def _inverse(q):
    return (-q[0], -q[1], -q[2], q[3])


def _rotate(q, v):
    """quatRotate: ``(q * v) * q.inverse()``, unnormalised as in tf2."""
    x, y, z, w = q
    vx, vy, vz = v
    qv = (w * vx + y * vz - z * vy, w * vy + z * vx - x * vz, w * vz + x * vy - y * vx)
    return _qmul(qv + (-x * vx - y * vy - z * vz,), _inverse(q))[:3]


def _add(a, b):
    return (a[0] + b[0], a[1] + b[1], a[2] + b[2])


def _neg(v):
    return (-v[0], -v[1], -v[2])


def _dot(a, b):
    return sum(x * y for x, y in zip(a, b))


def _slerp(q, r, t):
    s = math.sqrt(_dot(q, q) * _dot(r, r))
    d = _dot(q, r)
    theta = math.acos(max(-1.0, min(1.0, abs(d) / s)))  # angleShortestPath / 2
    if theta == 0.0:
        return q
    k, s0, s1 = 1.0 / math.sin(theta), math.sin((1.0 - t) * theta), math.sin(t * theta)
    if d < 0:
        s1 = -s1
    return tuple((a * s0 + b * s1) * k for a, b in zip(q, r))


def _matrix(q):
    """Matrix3x3::setRotation (normalising)."""
    x, y, z, w = q
    s = 2.0 / _dot(q, q)
    xs, ys, zs = x * s, y * s, z * s
    wx, wy, wz, xx, xy, xz = w * xs, w * ys, w * zs, x * xs, x * ys, x * zs
    yy, yz, zz = y * ys, y * zs, z * zs
    return (
        (1.0 - (yy + zz), xy - wz, xz + wy),
        (xy + wz, 1.0 - (xx + zz), yz - wx),
        (xz - wy, yz + wx, 1.0 - (xx + yy)),
    )


def _quaternion(m):
    """Matrix3x3::getRotation."""
    trace = m[0][0] + m[1][1] + m[2][2]
    q = [0.0, 0.0, 0.0, 0.0]
    if trace > 0.0:
        s = math.sqrt(trace + 1.0)
        q[3] = s * 0.5
        s = 0.5 / s
        q[0], q[1], q[2] = (m[2][1] - m[1][2]) * s, (m[0][2] - m[2][0]) * s, (m[1][0] - m[0][1]) * s
    else:
        if m[0][0] < m[1][1]:
            i = 2 if m[1][1] < m[2][2] else 1
        else:
            i = 2 if m[0][0] < m[2][2] else 0
        j, k = (i + 1) % 3, (i + 2) % 3
        s = math.sqrt(m[i][i] - m[j][j] - m[k][k] + 1.0)
        q[i] = s * 0.5
        s = 0.5 / s
        q[3], q[j], q[k] = (m[k][j] - m[j][k]) * s, (m[j][i] + m[i][j]) * s, (m[k][i] + m[i][k]) * s
    return tuple(q)


def _log(level, text):
    """console_bridge's output, which tf2 logs through."""
    sys.stderr.write("%-8s %s\n" % (level + ":", text))


# ------------------------------------------------------------------------------------- caches
# A cached link is a tuple (stamp ns, parent id, rotation, translation).


def _extrapolation(template, size, *times):
    return (template % tuple(_sec(t) for t in times))[: size - 1]  # snprintf's buffer


class _TimeCache:
    """tf2::TimeCache: the links of one child frame, newest first, ``max_ns`` long."""

    def __init__(self, max_ns):
        self.max_ns, self.links = max_ns, []

    def _closest(self, time):
        """findClosest: ``(links, error)`` with 0, 1 or 2 (older, newer) links."""
        s = self.links
        if not s:
            return (), None
        if time == 0:
            return (s[0],), None
        if len(s) == 1:
            if s[0][0] == time:
                return (s[0],), None
            text = "Lookup would require extrapolation at time %.09f, but only time %.09f is in "
            return (), _extrapolation(text + "the buffer", 116, time, s[0][0])
        latest, earliest = s[0][0], s[-1][0]
        if time == latest:
            return (s[0],), None
        if time == earliest:
            return (s[-1],), None
        if time > latest:
            text = "Lookup would require extrapolation %.09fs into the future.  Requested time "
            text += "%.09f but the latest data is at time %.09f"
            return (), _extrapolation(text, 163, time - latest, time, latest)
        if time < earliest:
            text = "Lookup would require extrapolation %.09fs into the past.  Requested time "
            text += "%.09f but the earliest data is at time %.09f"
            return (), _extrapolation(text, 163, earliest - time, time, earliest)
        i = next(i for i, link in enumerate(s) if link[0] <= time)
        return (s[i], s[i - 1]), None

    def get_data(self, time):
        links, error = self._closest(time)
        if len(links) < 2:
            return (links[0] if links else None), error
        one, two = links
        if one[1] != two[1]:
            return one, None
        ratio = _sec(time - one[0]) / _sec(two[0] - one[0])
        v = tuple((1.0 - ratio) * a + ratio * b for a, b in zip(one[3], two[3]))
        return (time, one[1], _slerp(one[2], two[2], ratio), v), None

    def get_parent(self, time):
        links, error = self._closest(time)
        return (links[0][1] if links else 0), error

    def insert(self, link):
        """insertData: None, or why the link was ignored."""
        s = self.links
        if s and s[0][0] > link[0] + self.max_ns:
            return (
                "TF_OLD_DATA ignoring data from the past (Possible reasons are listed at "
                "http://wiki.ros.org/tf/Errors%20explained)"
            )
        i = next((i for i, old in enumerate(s) if old[0] <= link[0]), len(s))
        if i < len(s) and s[i][0] == link[0]:
            return "TF_REPEATED_DATA ignoring data with redundant timestamp"
        s.insert(i, link)
        while s and s[-1][0] + self.max_ns < s[0][0]:
            s.pop()
        return None

    def clear(self):
        self.links = []

    def latest_time_and_parent(self):
        return (self.links[0][0], self.links[0][1]) if self.links else (0, 0)

    def latest(self):
        return self.links[0][0] if self.links else 0

    def oldest(self):
        return self.links[-1][0] if self.links else 0

    def __len__(self):
        return len(self.links)


class _StaticCache:
    """tf2::StaticCache: one timeless link."""

    link = None

    def get_data(self, time):
        return (time,) + self.link[1:], None

    def get_parent(self, time):
        return self.link[1], None

    def insert(self, link):
        self.link = link

    def clear(self):
        pass

    def latest_time_and_parent(self):
        return 0, self.link[1]

    def latest(self):
        return 0

    oldest = latest

    def __len__(self):
        return 1


# ------------------------------------------------------------------------ walking the tree
class _TransformAccum:
    """Composes the links of both walks (tf2's TransformAccum)."""

    def __init__(self):
        self.link, self.time = None, 0
        self.source, self.target, self.result = (_Q0, _V0), (_Q0, _V0), (_Q0, _V0)

    def gather(self, cache, time):
        link, error = cache.get_data(time)
        if link is None:
            return 0, error
        self.link = link
        return link[1], error

    def accum(self, source):
        q, v = self.source if source else self.target
        lq, lv = self.link[2], self.link[3]
        acc = (_qmul(lq, q), _add(_rotate(lq, v), lv))
        if source:
            self.source = acc
        else:
            self.target = acc

    def finalize(self, end, time):
        if end == _TARGET_PARENT_OF_SOURCE:
            self.result = self.source
        elif end in (_SOURCE_PARENT_OF_TARGET, _FULL_PATH):
            inv_q = _inverse(self.target[0])
            inv_v = _rotate(inv_q, _neg(self.target[1]))
            if end == _SOURCE_PARENT_OF_TARGET:
                self.result = (inv_q, inv_v)
            else:
                sq, sv = self.source
                self.result = (_qmul(inv_q, sq), _add(_rotate(inv_q, sv), inv_v))
        self.time = time


class _CanTransformAccum:
    """Only follows the parents (tf2's CanTransformAccum)."""

    @staticmethod
    def gather(cache, time):
        return cache.get_parent(time)

    def accum(self, source):
        pass

    def finalize(self, end, time):
        pass


class BufferCore:
    """tf2::BufferCore with tf2_py's methods; ``cache_time`` a rospy.Duration (default 10 s)."""

    def __init__(self, cache_time=None):
        self._cache_ns = DEFAULT_CACHE_TIME * _NS if cache_time is None else _ns(cache_time)
        self._lock = threading.RLock()
        self._ids, self._names, self._frames = {"NO_PARENT": 0}, ["NO_PARENT"], [None]
        self._authority = {}

    # ------------------------------------------------------------------ frames
    def _frame(self, fid):
        return self._frames[fid] if fid < len(self._frames) else None

    def _id(self, name):
        return self._ids.get(name, 0)

    def _insert_id(self, name):
        if name not in self._ids:
            self._ids[name] = len(self._frames)
            self._frames.append(None)
            self._names.append(name)
        return self._ids[name]

    @staticmethod
    def _invalid(function, frame):
        """warnFrameId / validateFrameId's complaint about an id, or None."""
        if not frame:
            return "Invalid argument passed to %s in tf2 frame_ids cannot be empty" % function
        if frame.startswith("/"):
            return (
                'Invalid argument "%s" passed to %s in tf2 frame_ids cannot start with a '
                "'/' like: " % (frame, function)
            )
        return None

    def _validate(self, function, frame):
        error = self._invalid(function, frame)
        if error:
            raise InvalidArgumentException(error)
        if not self._id(frame):
            raise LookupException('"%s" passed to %s does not exist. ' % (frame, function))
        return self._id(frame)

    def _warn(self, **frames):
        """warnFrameId on each ``argument=frame`` in turn: True (and a warning) at a bad one."""
        for argument, frame in frames.items():
            error = self._invalid("canTransform argument " + argument, frame)
            if error:
                _log("Warning", error)
                return True
        return False

    # ------------------------------------------------------------------ set
    def set_transform(self, transform, authority):
        self._set(transform, authority, False)

    def set_transform_static(self, transform, authority):
        self._set(transform, authority, True)

    def _set(self, msg, authority, static):
        child = msg.child_frame_id[1:] if msg.child_frame_id.startswith("/") else msg.child_frame_id
        parent = msg.header.frame_id
        parent = parent[1:] if parent.startswith("/") else parent
        stamp = _ns(msg.header.stamp)
        t, r = msg.transform.translation, msg.transform.rotation
        v = (float(t.x), float(t.y), float(t.z))
        q = (float(r.x), float(r.y), float(r.z), float(r.w))
        errors = []
        if child == parent:
            errors.append(
                'TF_SELF_TRANSFORM: Ignoring transform from authority "%s" with frame_id and '
                'child_frame_id  "%s" because they are the same' % (authority, child)
            )
        if not child:
            errors.append(
                'TF_NO_CHILD_FRAME_ID: Ignoring transform from authority "%s" because '
                "child_frame_id not set " % authority
            )
        if not parent:
            errors.append(
                'TF_NO_FRAME_ID: Ignoring transform with child_frame_id "%s"  from authority '
                '"%s" because frame_id not set' % (child, authority)
            )
        if any(math.isnan(x) for x in v + q):
            errors.append(
                'TF_NAN_INPUT: Ignoring transform for child_frame_id "%s" from authority "%s" '
                "because of a nan value in the transform" % (child, authority)
            )
        if not abs(_dot(q, q) - 1.0) < 10e-3:
            errors.append(
                'TF_DENORMALIZED_QUATERNION: Ignoring transform for child_frame_id "%s" from '
                'authority "%s" because of an invalid quaternion in the transform (%f %f %f %f)'
                % ((child, authority) + q)
            )
        for error in errors:
            _log("Error", error)
        if errors:
            return False
        with self._lock:
            cid = self._insert_id(child)
            cache = self._frames[cid]
            if cache is None:
                cache = self._frames[cid] = _StaticCache() if static else _TimeCache(self._cache_ns)
            error = cache.insert((stamp, self._insert_id(parent), q, v))
            if error:
                _log(
                    "Warning",
                    "%s for frame %s at time %f according to authority %s"
                    % (error, child, _sec(stamp), authority),
                )
                return False
            self._authority[cid] = authority
        return True

    def clear(self):
        with self._lock:
            for cache in self._frames[1:]:
                if cache is not None:
                    cache.clear()

    # ------------------------------------------------------------------ walk
    def _loop_error(self):
        text = "The tf tree is invalid because it contains a loop.\n"
        return text + self._frames_as_string() + "\n"

    def _connectivity_error(self, source, target):
        return (
            "Could not find a connection between '%s' and '%s' because they are not part of "
            "the same tree.Tf has two or more unconnected trees."
            % (self._names[target], self._names[source])
        )

    def _latest_common_time(self, target, source):
        """getLatestCommonTime: ``(code, time ns, error)``."""
        if source == 0 or target == 0:
            return _LOOKUP, 0, ""
        if source == target:
            cache = self._frame(source)
            return _OK, (cache.latest() if cache else 0), ""
        source_chain, frame, depth, common = [], source, 0, None
        while frame != 0:
            cache = self._frame(frame)
            if cache is None:
                break
            stamp, parent = cache.latest_time_and_parent()
            if parent == 0:
                break
            if stamp:
                common = stamp if common is None else min(common, stamp)
            source_chain.append((stamp, parent))
            frame = parent
            if frame == target:
                return _OK, common or 0, ""
            depth += 1
            if depth > MAX_GRAPH_DEPTH:
                return _LOOKUP, 0, self._loop_error()
        frame, depth, common, common_parent = target, 0, None, 0
        while True:
            cache = self._frame(frame)
            if cache is None:
                break
            stamp, parent = cache.latest_time_and_parent()
            if parent == 0:
                break
            if stamp:
                common = stamp if common is None else min(common, stamp)
            if any(p == parent for _, p in source_chain):
                common_parent = parent
                break
            frame = parent
            if frame == source:
                return _OK, common or 0, ""
            depth += 1
            if depth > MAX_GRAPH_DEPTH:
                return _LOOKUP, 0, self._loop_error()
        if common_parent == 0:
            return _CONNECTIVITY, 0, self._connectivity_error(source, target)
        for stamp, parent in source_chain:
            if stamp:
                common = stamp if common is None else min(common, stamp)
            if parent == common_parent:
                break
        return _OK, common or 0, ""

    def _walk(self, accum, time, target, source):
        """walkToTopParent: ``(code, error)``; ``accum`` holds the result."""
        if source == target:
            accum.finalize(_IDENTITY, time)
            return _OK, ""
        if time == 0:
            code, time, error = self._latest_common_time(target, source)
            if code != _OK:
                return code, error

        def when(error):
            text = "%s, when looking up transform from frame [%s] to frame [%s]"
            return (text % (error, self._names[source], self._names[target]))[:999]

        frame = top = source
        depth, error, extrapolation_error, extrapolated = 0, "", "", False
        while frame != 0:
            cache = self._frame(frame)
            if cache is None:
                top = frame
                break
            parent, e = accum.gather(cache, time)
            extrapolation_error = extrapolation_error if e is None else e
            if parent == 0:
                top, extrapolated = frame, True
                break
            if frame == target:
                accum.finalize(_TARGET_PARENT_OF_SOURCE, time)
                return _OK, ""
            accum.accum(True)
            top, frame, depth = frame, parent, depth + 1
            if depth > MAX_GRAPH_DEPTH:
                return _LOOKUP, self._loop_error()
        frame, depth = target, 0
        while frame != top:
            cache = self._frame(frame)
            if cache is None:
                break
            parent, e = accum.gather(cache, time)
            error = error if e is None else e
            if parent == 0:
                return _EXTRAPOLATION, when(error)
            if frame == source:
                accum.finalize(_SOURCE_PARENT_OF_TARGET, time)
                return _OK, ""
            accum.accum(False)
            frame, depth = parent, depth + 1
            if depth > MAX_GRAPH_DEPTH:
                return _LOOKUP, self._loop_error()
        if frame != top:
            if extrapolated:
                return _EXTRAPOLATION, when(extrapolation_error)
            return _CONNECTIVITY, self._connectivity_error(source, target)
        accum.finalize(_FULL_PATH, time)
        return _OK, ""

    # ------------------------------------------------------------------ lookups
    @staticmethod
    def _message(target_frame, source_frame, stamp, q, v):
        msg = TransformStamped()
        msg.header.stamp = rospy.Time(*divmod(stamp, _NS))
        msg.header.frame_id, msg.child_frame_id = target_frame, source_frame
        t, r = msg.transform.translation, msg.transform.rotation
        t.x, t.y, t.z = v
        r.x, r.y, r.z, r.w = q
        return msg

    def _lookup(self, target_frame, source_frame, time):
        """lookupTransform: ``(stamp ns, rotation, translation)``."""
        with self._lock:
            if target_frame == source_frame:
                if time == 0:
                    cache = self._frame(self._id(target_frame))
                    time = cache.latest() if cache else 0
                return time, _Q0, _V0
            target = self._validate("lookupTransform argument target_frame", target_frame)
            source = self._validate("lookupTransform argument source_frame", source_frame)
            accum = _TransformAccum()
            code, error = self._walk(accum, time, target, source)
            if code != _OK:
                raise _RAISE[code](error)
            return (accum.time,) + accum.result

    def lookup_transform_core(self, target_frame, source_frame, time):
        stamp, q, v = self._lookup(target_frame, source_frame, _ns(time))
        return self._message(target_frame, source_frame, stamp, q, v)

    def lookup_transform_full_core(
        self, target_frame, target_time, source_frame, source_time, fixed_frame
    ):
        with self._lock:
            self._validate("lookupTransform argument target_frame", target_frame)
            self._validate("lookupTransform argument source_frame", source_frame)
            self._validate("lookupTransform argument fixed_frame", fixed_frame)
            _, q1, v1 = self._lookup(fixed_frame, source_frame, _ns(source_time))
            stamp, q2, v2 = self._lookup(target_frame, fixed_frame, _ns(target_time))
        m1, m2 = _matrix(q1), _matrix(q2)  # tf2::Transform products, as tf2 composes them
        m = tuple(tuple(_dot(row, (c[j] for c in m1)) for j in range(3)) for row in m2)
        v = tuple(_dot(row, v1) + o for row, o in zip(m2, v2))
        return self._message(target_frame, source_frame, stamp, _quaternion(m), v)

    def _can(self, target, source, time):
        if target == source:
            return True, ""
        code, error = self._walk(_CanTransformAccum(), time, target, source)
        return code == _OK, error

    def can_transform_core(self, target_frame, source_frame, time):
        if target_frame == source_frame:
            return 1, ""
        if self._warn(target_frame=target_frame, source_frame=source_frame):
            return 0, ""
        with self._lock:
            target, source = self._id(target_frame), self._id(source_frame)
            missing = []
            if not target:
                missing.append("canTransform: target_frame %s does not exist." % target_frame)
            if not source:
                missing.append("canTransform: source_frame %s does not exist." % source_frame)
            if missing:
                return 0, " ".join(missing)
            ok, error = self._can(target, source, _ns(time))
            return int(ok), error

    def can_transform_full_core(
        self, target_frame, target_time, source_frame, source_time, fixed_frame
    ):
        if self._warn(
            target_frame=target_frame, source_frame=source_frame, fixed_frame=fixed_frame
        ):
            return 0, ""
        with self._lock:
            target, source = self._id(target_frame), self._id(source_frame)
            fixed = self._id(fixed_frame)
            if not (target and source and fixed):
                error = ""  # tf2 0.7.6's message, including its test of source for fixed
                if not target:
                    error += "canTransform: target_frame %s does not exist." % target_frame
                if not source:
                    error += " " if not target else ""
                    error += "canTransform: source_frame %s does not exist." % source_frame
                    error += " fixed_frame: %sdoes not exist." % fixed_frame
                return 0, error
            ok, error = self._can(target, fixed, _ns(target_time))
            if ok:
                ok, error = self._can(fixed, source, _ns(source_time))
            return int(ok), error

    def get_latest_common_time(self, target_frame, source_frame):
        with self._lock:
            target = self._validate("get_latest_common_time", target_frame)
            source = self._validate("get_latest_common_time", source_frame)
            code, time, error = self._latest_common_time(target, source)
        if code != _OK:
            raise TransformException(error)
        return rospy.Time(*divmod(time, _NS))

    # ------------------------------------------------------------------ introspection
    def _frames_as_string(self):
        lines = []
        for fid, cache in enumerate(self._frames[1:], 1):
            if cache is not None:
                link = cache.get_data(0)[0]
                parent = self._names[link[1] if link else 0]
                lines.append("Frame %s exists with parent %s.\n" % (self._names[fid], parent))
        return "".join(lines)

    def all_frames_as_string(self):
        with self._lock:
            return self._frames_as_string()

    def all_frames_as_yaml(self):
        with self._lock:
            out = ["{}"] if len(self._frames) == 1 else []
            for fid, cache in enumerate(self._frames[1:], 1):
                link = None if cache is None else cache.get_data(0)[0]
                if link is None:
                    continue
                latest, oldest = cache.latest(), cache.oldest()
                rate = len(cache) / max(_sec(latest) - _sec(oldest), 0.0001)
                out.append(
                    "%s: \n  parent: '%s'\n  broadcaster: '%s'\n  rate: %.3f\n"
                    "  most_recent_transform: %.3f\n  oldest_transform: %.3f\n"
                    "  buffer_length: %.3f\n"
                    % (
                        self._names[fid],
                        self._names[link[1]],
                        self._authority.get(fid, "no recorded authority"),
                        rate,
                        _sec(latest),
                        _sec(oldest),
                        _sec(latest - oldest),
                    )
                )
            return "".join(out)

    def _frameExists(self, frame_id):  # tf2_py's name
        with self._lock:
            return frame_id in self._ids

    def _getFrameStrings(self):  # tf2_py's name
        with self._lock:
            return self._names[1:]
