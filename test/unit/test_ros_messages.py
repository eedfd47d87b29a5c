"""The messages the package builds on (needs the catkin devel space; skipped without it)."""

import pytest

UPSTREAM_POLYGON_ARRAY_MD5 = "709b37d39871cfdbbfbd5c41cf9bc2be"  # jsk_recognition_msgs


def test_polygon_array_is_wire_compatible_with_upstream():
    msg = pytest.importorskip("jsk_recognition_msgs.msg", reason="no catkin devel space")
    assert msg.PolygonArray._md5sum == UPSTREAM_POLYGON_ARRAY_MD5
    assert msg.PolygonArray._type == "jsk_recognition_msgs/PolygonArray"
    assert msg.PolygonArray.__slots__ == ["header", "polygons", "labels", "likelihood"]


def test_own_messages_generate_and_import():
    msg = pytest.importorskip("polytope_planner.msg", reason="no catkin devel space")
    srv = pytest.importorskip("polytope_planner.srv", reason="no catkin devel space")
    assert msg.PolytopeMap._type == "polytope_planner/PolytopeMap"
    assert "map_stamp" in srv.PlanPathResponse.__slots__
    assert "use_goal_heading" in srv.PlanPathRequest.__slots__
