"""The messages the package builds on and the conversions of ros/conversions.py (need the
catkin devel space; skipped without it)."""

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
    assert "safety_offset" in msg.PolytopeMap.__slots__


@pytest.fixture(scope="module")
def conv():
    pytest.importorskip("rospy")
    pytest.importorskip("polytope_planner.msg", reason="no catkin devel space")
    from polytope_planner.ros import conversions

    return conversions


@pytest.fixture(scope="module")
def demo():
    from polytope_planner.maps.mapgen import demo_map
    from polytope_planner.options import MapBuildOptions
    from polytope_planner.planner import PlannerConfig, PolytopePlanner

    planner = PolytopePlanner(demo_map(), PlannerConfig(map=MapBuildOptions(safety_offset=0.25)))
    return planner, planner.plan((0.6, 3.6), (9.3, 6.8))


def test_polytope_map_round_trip_keeps_the_safety_offset(conv, demo):
    from std_msgs.msg import Header

    pmap = demo[0].pmap
    msg = conv.polytope_map_to_msg(pmap, Header(frame_id="map"))
    assert msg.safety_offset == 0.25
    back = conv.msg_to_polytope_map(msg)
    assert back.safety_offset == 0.25 and len(back) == len(pmap)
    assert [p.region for p in back.polytopes] == [p.region for p in pmap.polytopes]


def test_an_old_polytope_map_message_has_the_offset_in_its_params(conv, demo):
    """A message of the definition without safety_offset (e.g. from a bag)."""
    import json
    from types import SimpleNamespace

    from std_msgs.msg import Header

    new = conv.polytope_map_to_msg(demo[0].pmap, Header(frame_id="map"))
    old = SimpleNamespace(**{k: getattr(new, k) for k in new.__slots__ if k != "safety_offset"})
    old.params_json = json.dumps({"safety_offset": 0.3})
    assert conv.msg_to_polytope_map(old).safety_offset == 0.3


def test_plan_path_response_of_a_result(conv, demo):
    from polytope_planner.results import query_to_dict

    planner, result = demo
    fields = query_to_dict(result, planner.map_ms, message="ok")
    resp = conv.dict_to_plan_path_response(fields)
    assert resp.status == 0 and resp.message == "ok"
    assert list(resp.sequence) == list(result.sequence.indices)
    assert resp.length == result.path.length and resp.method == result.path.method
    assert resp.map_ms == planner.map_ms
    assert resp.optimisation_ms == result.timings_ms["optimisation"]
    assert len(resp.control_points) == len(result.path.control_points)
    np = pytest.importorskip("numpy")
    np.testing.assert_allclose(
        conv.point_msgs_to_points(resp.control_points), result.path.control_points
    )
    failed = conv.dict_to_plan_path_response(query_to_dict(status=21, message="too far"))
    assert failed.status == 21 and failed.length == 0.0 and not failed.sequence
    assert (resp.start_moved, resp.goal_moved, resp.goal_other_region) == (0.0, 0.0, False)
    assert not failed.goal_other_region and failed.goal_moved == 0.0


def test_occupancy_grid_larger_than_max_cells_is_refused_before_reading(conv):
    from polytope_planner.errors import InvalidMapError
    from polytope_planner.maps.mapgen import demo_map

    msg = conv.gridmap_to_occupancy_grid(demo_map())
    cells = msg.info.width * msg.info.height
    assert conv.occupancy_grid_to_gridmap(msg, max_cells=cells).occupied.size == cells
    with pytest.raises(InvalidMapError, match="max_cells"):
        conv.occupancy_grid_to_gridmap(msg, max_cells=cells - 1)
    msg.info.width, msg.info.height = 100000, 100000  # 1e10 cells, data not even looked at
    with pytest.raises(InvalidMapError, match="max_cells"):
        conv.occupancy_grid_to_gridmap(msg, max_cells=25000000)


def test_plan_path_request_overrides(conv):
    from polytope_planner.srv import PlanPathRequest

    assert conv.plan_path_request_to_options(PlanPathRequest()) == {}
    req = PlanPathRequest(degree=4, method="bezier_min", time_limit=-1.0)
    assert conv.plan_path_request_to_options(req) == {"degree": 4, "method": "bezier_min"}


def test_symmetric_pose_and_path_conversions(conv):
    np = pytest.importorskip("numpy")
    from std_msgs.msg import Header

    xy, yaw = conv.pose_to_xy_yaw(conv.xy_yaw_to_pose((1.0, 2.0), 0.5))
    np.testing.assert_allclose(xy, [1.0, 2.0])
    assert abs(yaw - 0.5) < 1e-12
    poses = np.array([[0.0, 0.0, 0.1], [1.0, 0.5, -0.2]])
    np.testing.assert_allclose(
        conv.path_msg_to_poses(conv.poses_to_path_msg(poses, Header())), poses
    )
    pts = np.array([[1.0, 2.0], [3.0, 4.0]])
    np.testing.assert_allclose(conv.marker_to_points(conv.points_to_marker(pts, Header())), pts)
