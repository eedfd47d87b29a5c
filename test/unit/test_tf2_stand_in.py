"""The pure-Python tf2_py stand-in (test/stand_ins/tf2_py, used for the nodes' rostests under
Python 3.8 and 3.12) against the real tf2_py: where the real one imports (Debian's 3.11), both
get the same random trees, transforms (valid and not) and queries, and must give the same
transforms (to 1e-9), the same exception classes and the same messages; elsewhere the known
values below test the stand-in alone."""

import importlib.util
import math
import os
import random

import pytest
from conftest import REPO

rospy = pytest.importorskip("rospy")
from geometry_msgs.msg import TransformStamped  # noqa: E402

STAND_IN_FILE = os.path.join(REPO, "test", "stand_ins", "tf2_py", "__init__.py")


def _load_stand_in():
    spec = importlib.util.spec_from_file_location("tf2_py_stand_in", STAND_IN_FILE)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def _load_real():
    try:
        import tf2_py
    except ImportError:
        return None
    if not hasattr(tf2_py, "_tf2"):  # the stand-in itself, linked as tf2_py (build/py-ros)
        return None
    return tf2_py


stand_in, real = _load_stand_in(), _load_real()
IMPLS = [pytest.param(stand_in, id="stand_in")]
IMPLS += [pytest.param(real, id="real")] if real else []
needs_real = pytest.mark.skipif(real is None, reason="no compiled tf2_py for this Python")
EXCEPTIONS = [
    "TransformException",
    "ConnectivityException",
    "LookupException",
    "ExtrapolationException",
    "InvalidArgumentException",
    "TimeoutException",
]


def transform(parent, child, stamp, xyz=(0.0, 0.0, 0.0), q=(0.0, 0.0, 0.0, 1.0)):
    t = TransformStamped()
    t.header.frame_id, t.child_frame_id = parent, child
    t.header.stamp = stamp if isinstance(stamp, rospy.Time) else rospy.Time.from_sec(stamp)
    tr, r = t.transform.translation, t.transform.rotation
    tr.x, tr.y, tr.z = xyz
    r.x, r.y, r.z, r.w = q
    return t


def yaw_q(yaw):
    return (0.0, 0.0, math.sin(yaw / 2), math.cos(yaw / 2))


def xyz_q(msg):
    t, r = msg.transform.translation, msg.transform.rotation
    return (t.x, t.y, t.z), (r.x, r.y, r.z, r.w)


# ----------------------------------------------------------------------- known values
@pytest.mark.parametrize("tf2", IMPLS)
def test_exception_hierarchy(tf2):
    base = tf2.TransformException
    assert issubclass(base, Exception)
    for name in EXCEPTIONS[1:]:
        assert getattr(tf2, name).__mro__[1:] == base.__mro__


@pytest.mark.parametrize("tf2", IMPLS)
def test_chain_composes_through_the_common_ancestor(tf2):
    b = tf2.BufferCore()
    b.set_transform_static(transform("map", "odom", 0.0, (1.0, 0.0, 0.0), yaw_q(math.pi / 2)), "a")
    b.set_transform(transform("odom", "base", 10.0, (2.0, 0.0, 0.0)), "a")
    b.set_transform(transform("map", "other", 10.0, (0.0, 5.0, 0.0)), "a")
    xyz, q = xyz_q(b.lookup_transform_core("map", "base", rospy.Time(0)))
    assert xyz == pytest.approx((1.0, 2.0, 0.0), abs=1e-12)
    assert q == pytest.approx(yaw_q(math.pi / 2), abs=1e-12)
    msg = b.lookup_transform_core("other", "base", rospy.Time(0))
    assert xyz_q(msg)[0] == pytest.approx((1.0, -3.0, 0.0), abs=1e-12)
    assert msg.header.stamp == rospy.Time(10)  # the latest common time; static is timeless
    assert (msg.header.frame_id, msg.child_frame_id) == ("other", "base")
    inv = xyz_q(b.lookup_transform_core("base", "map", rospy.Time(0)))
    assert inv[0] == pytest.approx((-2.0, 1.0, 0.0), abs=1e-12)


@pytest.mark.parametrize("tf2", IMPLS)
def test_interpolates_between_stamps_and_refuses_to_extrapolate(tf2):
    b = tf2.BufferCore()
    b.set_transform(transform("map", "base", 10.0, (0.0, 0.0, 0.0), yaw_q(0.0)), "a")
    b.set_transform(transform("map", "base", 12.0, (2.0, 4.0, 0.0), yaw_q(1.0)), "a")
    xyz, q = xyz_q(b.lookup_transform_core("map", "base", rospy.Time(10, 500000000)))
    assert xyz == pytest.approx((0.5, 1.0, 0.0), abs=1e-12)
    assert q == pytest.approx(yaw_q(0.25), abs=1e-12)
    assert b.can_transform_core("map", "base", rospy.Time(11)) == (1, "")
    for t, word in ((rospy.Time(13), "future"), (rospy.Time(9), "past")):
        with pytest.raises(tf2.ExtrapolationException, match=word):
            b.lookup_transform_core("map", "base", t)
        ok, message = b.can_transform_core("map", "base", t)
        assert ok == 0 and word in message


@pytest.mark.parametrize("tf2", IMPLS)
def test_errors_of_bad_frames(tf2):
    b = tf2.BufferCore()
    b.set_transform(transform("map", "base", 10.0), "a")
    b.set_transform(transform("island", "rock", 10.0), "a")
    with pytest.raises(tf2.ConnectivityException):
        b.lookup_transform_core("map", "rock", rospy.Time(0))
    with pytest.raises(tf2.LookupException, match="does not exist"):
        b.lookup_transform_core("map", "nowhere", rospy.Time(0))
    for bad in ("", "/map"):
        with pytest.raises(tf2.InvalidArgumentException):
            b.lookup_transform_core(bad, "base", rospy.Time(0))
        assert b.can_transform_core(bad, "base", rospy.Time(0)) == (0, "")
    assert b.lookup_transform_core("x", "x", rospy.Time(3)).header.stamp == rospy.Time(3)
    assert b._frameExists("base") and not b._frameExists("nowhere")
    assert sorted(b._getFrameStrings()) == ["base", "island", "map", "rock"]
    assert "Frame base exists with parent map." in b.all_frames_as_string()


@pytest.mark.parametrize("tf2", IMPLS)
def test_ignores_invalid_and_old_transforms(tf2):
    b = tf2.BufferCore(rospy.Duration(5))
    b.set_transform(transform("map", "map", 10.0), "a")
    b.set_transform(transform("map", "base", 10.0, q=(0.0, 0.0, 0.0, 0.5)), "a")
    b.set_transform(transform("map", "base", 10.0, (math.nan, 0.0, 0.0)), "a")
    assert not b._frameExists("base")
    b.set_transform(transform("/map", "/base", 20.0, (1.0, 0.0, 0.0)), "a")  # '/' stripped
    b.set_transform(transform("map", "base", 10.0, (9.0, 0.0, 0.0)), "a")  # older than 5 s
    b.set_transform(transform("map", "base", 20.0, (9.0, 0.0, 0.0)), "a")  # repeated stamp
    msg = b.lookup_transform_core("map", "base", rospy.Time(0))
    assert (msg.header.stamp, msg.transform.translation.x) == (rospy.Time(20), 1.0)
    b.clear()
    assert b.can_transform_core("map", "base", rospy.Time(0))[0] == 0


@pytest.mark.parametrize("tf2", IMPLS)
def test_full_lookup_through_a_fixed_frame(tf2):
    b = tf2.BufferCore()
    b.set_transform(transform("odom", "base", 10.0, (0.0, 0.0, 0.0)), "a")
    b.set_transform(transform("odom", "base", 12.0, (2.0, 0.0, 0.0)), "a")
    # where base was at 10 s, seen from base at 12 s: 2 m behind
    msg = b.lookup_transform_full_core("base", rospy.Time(12), "base", rospy.Time(10), "odom")
    assert xyz_q(msg)[0] == pytest.approx((-2.0, 0.0, 0.0), abs=1e-12)
    assert msg.header.stamp == rospy.Time(12)
    assert b.can_transform_full_core("base", rospy.Time(12), "base", rospy.Time(10), "odom")[0]


def test_debians_tf2_ros_buffer_runs_on_this_pythons_tf2_py():
    """tf2_ros's own Buffer (Debian's Python code) on whichever tf2_py this Python has."""
    tf2_ros = pytest.importorskip("tf2_ros")
    buf = tf2_ros.Buffer(debug=False)
    buf.set_transform(transform("map", "base_link", 5.0, (1.0, 2.0, 0.0)), "test")
    t = buf.lookup_transform("map", "base_link", rospy.Time(0))
    assert (t.transform.translation.x, t.transform.translation.y) == (1.0, 2.0)
    with pytest.raises(tf2_ros.LookupException):
        buf.lookup_transform("map", "nowhere", rospy.Time(0))


# ------------------------------------------------------------- against the real tf2_py
def _random_q(rng, denormalise=0.0):
    q = [rng.gauss(0.0, 1.0) for _ in range(4)]
    n = math.sqrt(sum(x * x for x in q)) / (1.0 + denormalise)
    return tuple(x / n for x in q)


def _random_ops(rng):
    """Operations on a buffer: a random forest of frames f0..fn (a parent's index below its
    child's, so no loops), dynamic and static links with random stamps, some re-parented,
    invalid and old inputs, and a clear()."""
    n = rng.randint(3, 9)
    base = rng.choice((100.0, 1.7e9))  # small times, and ROS times of today
    ops, stamps = [], []
    for child in range(1, n):
        if rng.random() < 0.15:
            continue  # a root of its own
        parent = rng.randrange(child)
        if rng.random() < 0.3:
            ops.append(("static", "f%d" % parent, "f%d" % child, base + rng.uniform(-99, 99)))
            continue
        for _ in range(rng.randint(1, 6)):
            if rng.random() < 0.1:  # re-parented at some stamps
                parent = rng.randrange(child)
            stamp = base + rng.randrange(0, 8) + rng.random() * rng.choice((0.0, 1.0))
            ops.append(("dynamic", "f%d" % parent, "f%d" % child, stamp))
            stamps.append(stamp)
    rng.shuffle(ops)
    for _ in range(rng.randint(0, 4)):  # invalid inputs: each is ignored by both
        kind = rng.choice(("self", "empty_child", "empty_parent", "nan", "denormalised"))
        ops.insert(rng.randrange(len(ops) + 1), (kind, "f0", "f1", base))
    if rng.random() < 0.2:
        ops.insert(rng.randrange(len(ops) + 1), ("clear", "", "", 0.0))
    return n, ops, stamps or [base]


def _apply(buf, rng_state, ops):
    rng = random.Random(rng_state)  # the same transforms for both buffers
    for kind, parent, child, stamp in ops:
        if kind == "clear":
            buf.clear()
            continue
        xyz = tuple(rng.uniform(-5.0, 5.0) for _ in range(3))
        q = _random_q(rng, rng.choice((0.0, 0.0, 0.002)))
        if rng.random() < 0.1:
            parent, child = "/" + parent, "/" + child
        if kind == "self":
            child = parent
        elif kind == "empty_child":
            child = ""
        elif kind == "empty_parent":
            parent = ""
        elif kind == "nan":
            xyz = (math.nan,) + xyz[1:]
        elif kind == "denormalised":
            q = tuple(2.0 * x for x in q)
        setter = buf.set_transform_static if kind == "static" else buf.set_transform
        setter(transform(parent, child, stamp, xyz, q), "authority_%d" % (len(child) % 3))


def _time(rng, stamps):
    pick = rng.random()
    if pick < 0.25:
        return rospy.Time(0)
    if pick < 0.5:
        return rospy.Time.from_sec(rng.choice(stamps))
    if pick < 0.8:
        a, b = sorted(rng.sample(stamps, 2)) if len(stamps) > 1 else (stamps[0], stamps[0])
        return rospy.Time.from_sec(a + (b - a) * rng.random())
    return rospy.Time.from_sec(stamps[0] + rng.uniform(-10.0, 20.0))


def _outcome(call, *args):
    """What a call gave: ("ok", numbers, other fields) or ("raised", class name, message)."""
    try:
        out = call(*args)
    except Exception as exc:  # noqa: BLE001 - compared between the implementations
        return ("raised", type(exc).__name__, str(exc))
    if isinstance(out, TransformStamped):
        xyz, q = xyz_q(out)
        ids = (out.header.frame_id, out.child_frame_id, out.header.stamp.to_nsec())
        return ("ok", xyz + q, ids)
    if isinstance(out, rospy.Time):
        return ("ok", (), out.to_nsec())
    return ("ok", (), out)


def _same(a, b, what):
    assert a[0] == b[0] and a[2] == b[2] and (a[0] != "raised" or a[1] == b[1]), (what, a, b)
    if a[0] == "ok":
        assert len(a[1]) == len(b[1]), what
        for x, y in zip(a[1], b[1]):
            assert abs(x - y) <= 1e-9, (what, a, b)


@needs_real
@pytest.mark.parametrize("seed", range(60))
def test_same_results_as_the_real_tf2_py_on_random_trees(seed):
    rng = random.Random(seed)
    n, ops, stamps = _random_ops(rng)
    cache = rospy.Duration(rng.choice((3, 10)))
    bufs = [stand_in.BufferCore(cache), real.BufferCore(cache)]
    state = rng.random()
    for buf in bufs:
        _apply(buf, state, ops)
    frames = ["f%d" % k for k in range(n)]
    bad = ["", "/f0", "nowhere", "NO_PARENT"]
    for _ in range(200):
        target, source, fixed = (
            rng.choice(bad if rng.random() < 0.05 else frames) for _ in range(3)
        )
        t1, t2 = _time(rng, stamps), _time(rng, stamps)
        calls = [
            ("lookup_transform_core", (target, source, t1)),
            ("can_transform_core", (target, source, t1)),
            ("lookup_transform_full_core", (target, t1, source, t2, fixed)),
            ("can_transform_full_core", (target, t1, source, t2, fixed)),
            ("get_latest_common_time", (target, source)),
            ("_frameExists", (target,)),
        ]
        for name, args in calls:
            mine, theirs = (_outcome(getattr(buf, name), *args) for buf in bufs)
            _same(mine, theirs, (seed, name, args))
    for name in ("all_frames_as_string", "all_frames_as_yaml", "_getFrameStrings"):
        assert getattr(bufs[0], name)() == getattr(bufs[1], name)(), name


@needs_real
def test_same_exception_names_as_the_real_tf2_py():
    for name in EXCEPTIONS:
        mro = [c.__name__ for c in getattr(stand_in, name).__mro__]
        assert mro == [c.__name__ for c in getattr(real, name).__mro__]
    public = {n for n in dir(real.BufferCore) if not n.startswith("__")}
    assert public - set(dir(stand_in.BufferCore)) == {"_chain", "_allFramesAsDot"}
