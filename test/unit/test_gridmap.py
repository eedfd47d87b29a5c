"""GridMap loading (map_server yaml, OccupancyGrid data, MovingAI), transforms, clearance."""

import logging
import math
import os

import cv2
import numpy as np
import pytest
from conftest import MAPS_DIR, shared_map_path

from polytope_planner.errors import InvalidMapError, InvalidParameterError, MapFileError
from polytope_planner.maps.gridmap import (
    GridMap,
    grid_from_image,
    grid_from_occupancy,
    load_map_yaml,
    load_movingai_map,
)


def write_map(tmp_path, img, name="m", **meta):
    path_img = str(tmp_path / (name + ".png"))
    cv2.imwrite(path_img, img)
    y = {
        "image": name + ".png",
        "resolution": 0.1,
        "origin": [1.0, 2.0, 0.0],
        "negate": 0,
        "occupied_thresh": 0.65,
        "free_thresh": 0.196,
    }
    y.update(meta)
    lines = []
    for k, v in y.items():
        lines.append("%s: %s" % (k, v))
    path = str(tmp_path / (name + ".yaml"))
    with open(path, "w") as f:
        f.write("\n".join(lines) + "\n")
    return path


# ---------------------------------------------------------------------- map_server maps
def test_shared_map_loads(shared_map_yaml):
    g = load_map_yaml(shared_map_yaml)
    img = cv2.imread(
        os.path.join(os.path.dirname(shared_map_yaml), _image_name(shared_map_yaml)),
        cv2.IMREAD_UNCHANGED,
    )
    assert g.shape == img.shape[:2]
    assert g.resolution > 0 and g.free.any() and g.occupied.any()
    # flipped: grid row 0 is the last image row
    import yaml

    with open(shared_map_yaml) as f:
        meta = yaml.safe_load(f)
    occ = (255.0 - img.astype(float)) / 255.0
    if int(meta.get("negate", 0)):
        occ = 1.0 - occ
    expect_occ = occ > float(meta["occupied_thresh"])
    expect_free = occ < float(meta["free_thresh"])
    assert np.array_equal(g.lethal, expect_occ[::-1])
    assert np.array_equal(~g.occupied, expect_free[::-1])
    assert np.array_equal(g.unknown, (~expect_occ & ~expect_free)[::-1])


def _image_name(yaml_path):
    import yaml

    with open(yaml_path) as f:
        return yaml.safe_load(f)["image"]


def test_tb3_world_metadata():
    g = load_map_yaml(shared_map_path("tb3_world"))
    assert g.shape == (384, 384) and g.resolution == 0.05
    assert g.origin == (-10.0, -10.0, 0.0) and g.frame_id == "map"


def test_trinary_negate_and_flip(tmp_path):
    img = np.full((4, 5), 254, np.uint8)
    img[0, 0] = 0  # top-left black: occupied, at the top row -> grid row 3
    img[3, 4] = 128  # between the thresholds: unknown
    g = load_map_yaml(write_map(tmp_path, img))
    assert g.occupied[3, 0] and g.unknown[0, 4] and g.occupied[0, 4]
    assert np.count_nonzero(g.occupied) == 2 and np.count_nonzero(g.unknown) == 1
    gn = load_map_yaml(write_map(tmp_path, img, name="n", negate=1))
    assert gn.free[3, 0] and gn.occupied[1, 1]  # white is occupied when negated
    gf = load_map_yaml(write_map(tmp_path, img, name="f"), unknown_as_obstacle=False)
    assert not gf.occupied[0, 4] and gf.unknown[0, 4]


def test_scale_and_raw_modes(tmp_path):
    img = np.array([[0, 100, 160, 254]], np.uint8)
    gs = load_map_yaml(write_map(tmp_path, img, name="s", mode="scale"))
    # occ = (255 - v) / 255: 1.0 (occupied), 0.61 (scale value 1 + 98 * (0.61-0.196)/0.454 =
    # 89), 0.37 (value 39 -> free under the 65 threshold), 0.004 (free)
    assert gs.occupied[0].tolist() == [True, True, False, False]
    assert not gs.unknown.any()
    raw = np.array([[0, 50, 100, 255]], np.uint8)
    gr = load_map_yaml(write_map(tmp_path, raw, name="r", mode="raw"))
    assert gr.occupied[0].tolist() == [False, False, True, True]
    assert gr.unknown[0].tolist() == [False, False, False, True]


def test_png_with_alpha_and_colour(tmp_path):
    # map_server (image_loader.cpp): the thresholds come first, alpha only decides between
    # unknown and a scale value in between them
    img = np.zeros((2, 3, 4), np.uint8)
    img[..., :3] = 254
    img[..., 3] = 255
    img[0, 0, :3] = 0  # opaque black: occupied
    img[1, 0, :3] = 0
    img[1, 0, 3] = 0  # transparent black: still 100
    img[1, 1, 3] = 0  # transparent white: still 0
    img[0, 2, :3] = 160  # opaque grey: a scale value (39: free)
    img[1, 2, :3] = 160
    img[1, 2, 3] = 0  # transparent grey: unknown
    g = load_map_yaml(write_map(tmp_path, img, name="a", mode="scale"))
    # grid row 1 is image row 0
    ratio = ((255 - 160) / 255.0 - 0.196) / (0.65 - 0.196)
    assert g.values.tolist() == [[100, 0, -1], [100, 0, int(1 + 98 * ratio)]]
    assert g.unknown.tolist() == [[False, False, True], [False, False, False]]
    assert g.occupied.tolist() == [[True, False, True], [True, False, False]]


def test_map_server_channel_quirks():
    # RGB without alpha: map_server still reads the last byte (blue) as alpha, so a pixel in
    # between the thresholds with blue 0 is unknown in scale mode; the mean of the channels is
    # a double: (90, 90, 92) -> 90.67 -> 97 (an integer mean, 90, would give 98)
    rgb = np.array([[[160, 160, 0], [90, 90, 92]]], np.uint8)
    g = grid_from_image(rgb, 0.05, mode="scale")
    assert g.values.tolist() == [[-1, 97]]
    # 16-bit images keep their high byte (libpng strip_16): 0x59FF -> 89 -> occ 0.651
    assert grid_from_image(np.array([[0x59FF]], np.uint16), 0.05).values.tolist() == [[100]]


def _spectrum(tmp_path, mode, name):
    """map_server's own test image (test/spectrum.png): 16 x 16 grey levels 0..255, top row
    240..255, with its test thresholds (occupied 0.65, free 0.1)."""
    img = np.arange(256, dtype=np.uint8).reshape(16, 16)[::-1]
    path_img = str(tmp_path / (name + ".pgm"))
    assert cv2.imwrite(path_img, img)
    path = tmp_path / (name + ".yaml")
    path.write_text(
        "image: %s.pgm\nresolution: 0.1\norigin: [0.0, 0.0, 0.0]\nnegate: 0\n"
        "occupied_thresh: 0.65\nfree_thresh: 0.1\nmode: %s\n" % (name, mode)
    )
    return img, load_map_yaml(str(path))


def test_scale_mode_keeps_map_server_values(tmp_path):
    img, g = _spectrum(tmp_path, "scale", "spec_scale")
    assert g.values.dtype == np.int8 and g.values.shape == (16, 16)
    # map_server, per pixel: occ = (255 - colour) / 255; 100 above occupied_thresh, 0 below
    # free_thresh, else (unsigned char)(1 + 98 * (occ - free) / (occupied - free))
    expect = np.empty((16, 16), dtype=int)
    for r in range(16):
        for c in range(16):
            occ = (255 - float(img[r, c])) / 255.0
            if occ > 0.65:
                expect[15 - r, c] = 100  # image rows are top-down, grid row 0 at the origin
            elif occ < 0.1:
                expect[15 - r, c] = 0
            else:
                expect[15 - r, c] = int(1 + 98 * (occ - 0.1) / (0.65 - 0.1))
    assert g.values.tolist() == expect.tolist()
    # the counts map_server's utest expects for this image and mode
    v = g.values.ravel()
    assert np.count_nonzero(v == 100) == 90 and np.count_nonzero(v == 0) == 26
    assert np.count_nonzero((v >= 1) & (v <= 99)) == 140
    # masks from the values: occupied from 65, no unknown cell
    assert np.array_equal(g.occupied, g.values >= 65) and not g.unknown.any()


def test_trinary_and_raw_modes_keep_map_server_values(tmp_path):
    _, g = _spectrum(tmp_path, "trinary", "spec_tri")
    v = g.values.ravel()
    assert np.count_nonzero(v == 100) == 90 and np.count_nonzero(v == 0) == 26
    assert np.count_nonzero(v == -1) == 140
    assert np.array_equal(g.unknown, g.values == -1)
    img, g = _spectrum(tmp_path, "raw", "spec_raw")
    # raw: the grey level itself, as the int8 of the message (128..255 wrap to -128..-1)
    assert np.array_equal(g.values, img[::-1].view(np.int8))
    assert np.array_equal(g.unknown, (g.values < 0) | (g.values > 100))


def test_values_of_occupancy_data_and_boolean_grids():
    data = np.array([0, 100, -1, 64, 65, 0], dtype=np.int8)
    g = grid_from_occupancy(data, 3, 2, 0.05)
    assert g.values.dtype == np.int8 and g.values.tolist() == [[0, 100, -1], [64, 65, 0]]
    data[0] = 7  # the grid keeps its own copy
    assert g.values[0, 0] == 0
    g2 = grid_from_occupancy([0, 300, -5, 50], 2, 2, 0.05)  # 300 fits no int8: kept as -1
    assert g2.values.tolist() == [[0, -1], [-5, 50]]
    assert g2.unknown.tolist() == [[False, True], [True, False]]
    b = GridMap(np.zeros((2, 3), bool), np.zeros((2, 3), bool), 0.05)
    assert b.values is None
    # identity semantics are unchanged: equal content is not equality, grids are hashable
    g3 = grid_from_occupancy(data, 3, 2, 0.05)
    assert g3 != grid_from_occupancy(data, 3, 2, 0.05) and g3 == g3
    assert len({g3, g, b}) == 3


def test_values_validated():
    occ = np.zeros((2, 3), bool)
    with pytest.raises(InvalidMapError, match="values has shape"):
        GridMap(occ, occ, 0.05, values=np.zeros((3, 2), np.int8))
    with pytest.raises(InvalidMapError, match="int8"):
        GridMap(occ, occ, 0.05, values=np.zeros((2, 3), float))
    with pytest.raises(InvalidMapError, match="-128..127"):
        GridMap(occ, occ, 0.05, values=np.full((2, 3), 200, np.int16))
    g = GridMap(occ, occ, 0.05, values=np.full((2, 3), 5, np.int16))
    assert g.values.dtype == np.int8 and g.values.tolist() == [[5] * 3] * 2


def test_origin_and_yaw(tmp_path):
    img = np.full((10, 20), 254, np.uint8)
    g = load_map_yaml(write_map(tmp_path, img, origin=[1.0, 2.0, math.pi / 2]))
    assert g.origin == (1.0, 2.0, pytest.approx(math.pi / 2))
    # cell (row 0, col 1) corner: one cell along x_cell -> +y in the world after the yaw
    assert np.allclose(g.cell_to_world([[0, 1]]), [[1.0, 2.1]])
    assert np.allclose(g.cell_to_world([[0.5, 0.5]]), [[0.95, 2.05]])


def test_absolute_missing_image_falls_back_beside_yaml(tmp_path, caplog):
    img = np.full((3, 3), 254, np.uint8)
    path = write_map(tmp_path, img, name="abs")
    text = open(path).read().replace("image: abs.png", "image: /nonexistent/dir/abs.png")
    open(path, "w").write(text)
    with caplog.at_level(logging.WARNING, logger="polytope_planner"):
        g = load_map_yaml(path)
    assert g.shape == (3, 3)
    assert any("abs.png" in r.getMessage() for r in caplog.records)


@pytest.mark.parametrize(
    "content, match",
    [
        ("image: [unclosed\n", "malformed"),
        ("- a\n- b\n", "not a mapping"),
        ("resolution: 0.05\norigin: [0, 0, 0]\n", "image"),
        ("image: m.png\norigin: [0, 0, 0]\n", "resolution"),
        ("image: missing.png\nresolution: 0.05\norigin: [0, 0, 0]\n", "missing.png"),
        ("image: m.png\nresolution: 0.05\norigin: [0, 0, 0]\nmode: fancy\n", "fancy"),
        ("image: m.png\nresolution: abc\norigin: [0, 0, 0]\n", "malformed value"),
    ],
)
def test_bad_yaml(tmp_path, content, match):
    cv2.imwrite(str(tmp_path / "m.png"), np.full((3, 3), 254, np.uint8))
    path = tmp_path / "bad.yaml"
    path.write_text(content)
    with pytest.raises(MapFileError, match=match):
        load_map_yaml(str(path))


def test_unknown_mode_lists_valid_modes(tmp_path):
    cv2.imwrite(str(tmp_path / "m.png"), np.full((3, 3), 254, np.uint8))
    path = tmp_path / "bad.yaml"
    path.write_text("image: m.png\nresolution: 0.05\norigin: [0, 0, 0]\nmode: fancy\n")
    with pytest.raises(MapFileError, match="trinary, scale, raw"):
        load_map_yaml(str(path))


def test_missing_yaml_and_unreadable_image(tmp_path):
    with pytest.raises(MapFileError, match="nope.yaml"):
        load_map_yaml(str(tmp_path / "nope.yaml"))
    (tmp_path / "m.png").write_bytes(b"not an image")
    path = tmp_path / "m.yaml"
    path.write_text("image: m.png\nresolution: 0.05\norigin: [0, 0, 0]\n")
    with pytest.raises(MapFileError, match="m.png"):
        load_map_yaml(str(path))


def test_bad_resolution_in_yaml(tmp_path):
    path = write_map(tmp_path, np.full((3, 3), 254, np.uint8), name="z", resolution=0)
    with pytest.raises(InvalidMapError, match="resolution"):
        load_map_yaml(path)


# ---------------------------------------------------------------------- OccupancyGrid data
def test_grid_from_occupancy_order_and_thresholds():
    data = [0, 100, -1, 64, 65, 0]  # width 3, height 2, row 0 first (at the origin)
    g = grid_from_occupancy(data, 3, 2, 0.05, (0.0, 0.0, 0.0))
    assert g.occupied.tolist() == [[False, True, True], [False, True, False]]
    assert g.unknown.tolist() == [[False, False, True], [False, False, False]]
    g2 = grid_from_occupancy(data, 3, 2, 0.05, unknown_as_obstacle=False)
    assert not g2.occupied[0, 2]


@pytest.mark.parametrize(
    "args, match",
    [
        (([], 0, 0, 0.05), "empty"),
        (([0] * 4, 2, 2, 0.0), "resolution"),
        (([0] * 4, 2, 2, -0.1), "-0.1"),
        (([0] * 4, 2, 2, float("nan")), "resolution"),
        (([0] * 4, 2, 2, 0.05, (float("nan"), 0.0, 0.0)), "nan"),
        (([0] * 4, 2, 2, 0.05, (0.0, 0.0, float("inf"))), "inf"),
        (([0] * 4, 2, 2, 0.05, (0.0,)), "origin"),
        (([0] * 5, 2, 2, 0.05), "5 values"),
        (([0] * 4, "a", 2, 0.05), "width"),
    ],
)
def test_grid_from_occupancy_bad_input(args, match):
    with pytest.raises(InvalidMapError, match=match):
        grid_from_occupancy(*args)


def test_validation_messages_name_the_value():
    with pytest.raises(InvalidMapError, match=r"resolution must be a number > 0 \(m/cell\)"):
        grid_from_occupancy([0] * 4, 2, 2, "abc")
    with pytest.raises(InvalidMapError, match="origin yaw"):
        grid_from_occupancy([0] * 4, 2, 2, 0.05, (0.0, 0.0, "x"))
    with pytest.raises(InvalidMapError, match="origin"):
        grid_from_occupancy([0] * 4, 2, 2, 0.05, 3.0)
    g = grid_from_occupancy([0] * 4, 2, 2, "0.5", ("1", 2))  # numbers as strings, no yaw
    assert g.resolution == 0.5 and g.origin == (1.0, 2.0, 0.0)
    with pytest.raises(InvalidParameterError, match="occupied_thresh.*<= 100, got 101"):
        grid_from_occupancy([0] * 4, 2, 2, 0.05, occupied_thresh=101)


def test_gridmap_validation():
    with pytest.raises(InvalidMapError, match="non-empty"):
        GridMap(np.zeros((0, 3), bool), np.zeros((0, 3), bool), 0.05)
    with pytest.raises(InvalidMapError, match="shape"):
        GridMap(np.zeros((2, 3), bool), np.zeros((3, 2), bool), 0.05)
    with pytest.raises(InvalidMapError, match="resolution"):
        GridMap(np.zeros((2, 3), bool), np.zeros((2, 3), bool), -1)


def test_image_mode_validated():
    with pytest.raises(MapFileError, match="trinary, scale, raw"):
        grid_from_image(np.zeros((2, 2), np.uint8), 0.05, mode="bogus")


# ---------------------------------------------------------------------- transforms
def test_world_cell_round_trip():
    g = GridMap(np.zeros((5, 7), bool), np.zeros((5, 7), bool), 0.2, (3.0, -1.0, 0.4))
    rc = np.random.default_rng(0).uniform(0, 5, (50, 2))
    assert np.allclose(g.world_to_cell(g.cell_to_world(rc)), rc)
    # corner of cell (0, 0) is the origin; the x axis of the grid is rotated by yaw
    assert np.allclose(g.cell_to_world([[0, 0]]), [[3.0, -1.0]])
    assert np.allclose(
        g.cell_to_world([[0, 1]]), [[3.0 + 0.2 * math.cos(0.4), -1.0 + 0.2 * math.sin(0.4)]]
    )


# ---------------------------------------------------------------------- clearance
def test_clearance_matches_brute_force():
    rng = np.random.default_rng(3)
    occ = rng.random((30, 40)) < 0.08
    g = GridMap(occ, np.zeros_like(occ), 0.1, (0.5, 0.25, 0.3))
    pts_cells = rng.uniform([-1, -1], [41, 31], (400, 2))
    world = g.cells_to_world(pts_cells)
    got = g.clearance(world)
    # brute force in cell units: distance to every occupied square and to the grid outside
    rows, cols = np.nonzero(occ)
    exp = np.empty(len(pts_cells))
    for k, (x, y) in enumerate(pts_cells):
        if not (0 <= x <= 40 and 0 <= y <= 30):
            exp[k] = 0.0
            continue
        dx = np.maximum(np.abs(x - (cols + 0.5)) - 0.5, 0)
        dy = np.maximum(np.abs(y - (rows + 0.5)) - 0.5, 0)
        d = np.hypot(dx, dy).min() if len(rows) else np.inf
        exp[k] = min(d, x, 40 - x, y, 30 - y)
    assert np.allclose(got, exp * 0.1, atol=1e-9)


def test_clearance_zero_in_obstacle_and_outside():
    occ = np.zeros((10, 10), bool)
    occ[5, 5] = True
    g = GridMap(occ, np.zeros_like(occ), 1.0)
    c = g.clearance([[5.5, 5.5], [-1.0, 3.0], [3.0, 5.5], [np.nan, 1.0]])
    assert c.tolist() == [0.0, 0.0, 2.0, 0.0]
    assert g.is_free([[5.5, 5.5], [3.0, 3.0], [20.0, 3.0]]).tolist() == [False, True, False]


def test_distance_field():
    occ = np.zeros((5, 5), bool)
    occ[2, 2] = True
    g = GridMap(occ, np.zeros_like(occ), 0.5)
    d = g.distance_field()
    assert d[2, 2] == 0.0 and d[2, 3] == pytest.approx(0.5) and d[0, 0] == pytest.approx(0.5)


def brute_clearance_cells(occ, pts):
    """Exact clearance in cells by brute force (every occupied square, the grid outside)."""
    h, w = occ.shape
    rows, cols = np.nonzero(occ)
    out = np.empty(len(pts))
    for k, (x, y) in enumerate(pts):
        if not (np.isfinite(x) and np.isfinite(y) and 0 <= x <= w and 0 <= y <= h):
            out[k] = 0.0
            continue
        dx = np.maximum(np.abs(x - (cols + 0.5)) - 0.5, 0)
        dy = np.maximum(np.abs(y - (rows + 0.5)) - 0.5, 0)
        d = np.hypot(dx, dy).min() if len(rows) else np.inf
        out[k] = min(d, x, w - x, y, h - y)
    return out


def adversarial_points(occ, rng):
    """Cell corners, edge midpoints and centres of the grid and a ring outside it, each also
    nudged by +-1e-9 and +-1e-6 cells, plus points inside obstacle cells and non-finite ones."""
    h, w = occ.shape
    xs, ys = np.meshgrid(np.arange(-1.0, w + 1.5, 0.5), np.arange(-1.0, h + 1.5, 0.5))
    lattice = np.column_stack([xs.ravel(), ys.ravel()])
    nudges = [np.zeros(2)] + [
        e * np.array(v) for e in (1e-9, 1e-6) for v in ((1, 0), (0, 1), (-1, -1), (1, -1))
    ]
    pts = [lattice + n for n in nudges]
    rows, cols = np.nonzero(occ)
    pts.append(np.column_stack([cols, rows]) + rng.random((len(rows), 2)))
    pts.append(np.array([[np.nan, 1.0], [np.inf, 2.0], [1.0, -np.inf]]))
    return np.vstack(pts)


@pytest.mark.parametrize("seed, density", [(0, 0.02), (1, 0.08), (2, 0.3)])
def test_clearance_lower_bound_is_safe_and_within_1_62_cells(seed, density):
    """The cheap bound never exceeds the exact clearance (random and adversarial points: cell
    corners, edges, centres, just beside them, inside obstacles, outside the grid), and it is
    useful: at most 2 sqrt(1/2) + (sqrt(1/2) - 1/2) cells below it inside the grid."""
    rng = np.random.default_rng(seed)
    occ = rng.random((23, 31)) < density
    occ[8:14, 10:13] = True  # a block: long straight edges and convex corners
    g = GridMap(occ, np.zeros_like(occ), 0.05, (0.3, -0.2, 0.7))
    pts = np.vstack([rng.uniform([-2, -2], [33, 25], (3000, 2)), adversarial_points(occ, rng)])
    exact = brute_clearance_cells(occ, pts)
    assert np.allclose(g.clearance_cells(pts), exact, atol=1e-12)
    lb = g.clearance_lower_bound_cells(pts)
    assert lb.shape == exact.shape and np.all(lb <= exact)
    inside = np.all(np.isfinite(pts), axis=1)
    inside &= (pts[:, 0] >= 0) & (pts[:, 0] <= 31) & (pts[:, 1] >= 0) & (pts[:, 1] <= 23)
    assert np.all(exact[inside] - lb[inside] <= 2 * math.sqrt(0.5) + math.sqrt(0.5) - 0.5 + 1e-4)


def test_min_clearance_is_the_exact_minimum_and_its_first_point():
    """``min_clearance`` gives ``clearance(xy).min()`` and its first minimiser, on random
    paths, on point sets whose minimum is repeated (ties) and whose minimum is exactly at an
    obstacle corner or on an edge."""
    rng = np.random.default_rng(7)
    occ = rng.random((40, 50)) < 0.05
    g = GridMap(occ, np.zeros_like(occ), 0.1, (1.0, 2.0, -0.4))
    cases = []
    for _ in range(40):  # polylines sampled half a cell apart, as the certificate's samples
        a, b = rng.uniform([0, 0], [50, 40], (2, 2))
        n = int(np.hypot(*(b - a)) / 0.5) + 2
        cases.append(a + np.linspace(0, 1, n)[:, None] * (b - a))
    r, c = np.argwhere(occ)[0]
    corner = np.array([[c + 1.0, r + 1.0]])
    line = np.column_stack([np.linspace(0.3, 49.7, 200), np.full(200, 17.3)])
    cases += [
        np.vstack([line, corner, line[::-1], corner]),  # a tie: the corner twice (0 clearance)
        np.vstack([line[:50], line[:50]]),  # every value twice
        np.repeat(line[:1], 30, axis=0),  # one point repeated
        rng.uniform([-5, -5], [55, 45], (500, 2)),
    ]
    for pts in cases:
        exact = g.clearance_cells(pts)
        m, i = g.min_clearance_cells(pts)
        assert m == exact.min() and i == int(np.argmin(exact))
        world = g.cells_to_world(pts)
        mw, iw = g.min_clearance(world)
        assert mw == g.clearance(world).min() and iw == i
    with pytest.raises(ValueError):
        g.min_clearance_cells(np.zeros((0, 2)))


def test_min_clearance_decides_a_threshold_as_the_exact_clearance():
    """On the threshold itself and 1e-12 around it, ``min >= t`` agrees with the exact
    clearance of every sample (the certificate's decision)."""
    rng = np.random.default_rng(11)
    occ = rng.random((30, 30)) < 0.06
    g = GridMap(occ, np.zeros_like(occ), 1.0)
    for _ in range(30):
        pts = rng.uniform(0, 30, (300, 2))
        exact = brute_clearance_cells(occ, pts)
        m, _ = g.min_clearance_cells(pts)
        for t in (exact.min(), np.median(exact), exact.max()):
            for e in (-1e-12, 0.0, 1e-12):
                assert (m >= t + e) == bool(np.all(exact >= t + e))


# ---------------------------------------------------------------------- MovingAI
def test_movingai_map():
    path = os.path.join(MAPS_DIR, "movingai_room_32room_000", "32room_000.map")
    if not os.path.exists(path):
        pytest.skip("MovingAI map not found at %s" % path)
    g = load_movingai_map(path, resolution=0.1)
    assert g.shape == (512, 512) and g.resolution == 0.1
    with open(path) as f:
        lines = f.read().splitlines()
    first_row = lines[4][:512]
    # the first text row is the top of the map: grid row 511
    assert g.occupied[511].tolist() == [ch not in ".GS" for ch in first_row]


def test_movingai_malformed(tmp_path):
    p = tmp_path / "x.map"
    p.write_text("type octile\nheight 3\nwidth 4\nmap\n....\n..\n")
    with pytest.raises(MapFileError, match="3 rows of 4"):
        load_movingai_map(str(p))
    p.write_text("type octile\nmap\n....\n")
    with pytest.raises(MapFileError, match="height/width"):
        load_movingai_map(str(p))


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_an_inherited_clearance_bound_stays_safe_over_chained_edits(seed):
    """A costmap version seeds its clearance bound from the previous version's, loosened at
    the changed windows (obstacles added and removed): after every one of 12 chained edits the
    bound is still below the exact clearance (brute force) at random and adversarial points,
    and the exact minimum along paths is the fresh grid's."""
    rng = np.random.default_rng(seed)
    h, w = 23, 31
    occ = rng.random((h, w)) < 0.05
    g = GridMap(occ, np.zeros_like(occ), 0.05, (0.3, -0.2, 0.7))
    g.clearance_lower_bound_cells(np.zeros((1, 2)))  # compute the first field
    for _ in range(12):
        x0, y0 = int(rng.integers(0, w - 3)), int(rng.integers(0, h - 3))
        x1, y1 = x0 + int(rng.integers(1, 6)), y0 + int(rng.integers(1, 6))
        new = g.occupied.copy()
        new[y0:y1, x0:x1] = rng.random(new[y0:y1, x0:x1].shape) < 0.5  # adds and removes
        nxt = GridMap(new, np.zeros_like(new), g.resolution, g.origin)
        assert nxt.inherit_clearance_bound(g, [(x0, y0, x1, y1)])
        pts = np.vstack([rng.uniform([-2, -2], [33, 25], (1500, 2)), adversarial_points(new, rng)])
        exact = brute_clearance_cells(new, pts)
        assert np.all(nxt.clearance_lower_bound_cells(pts) <= exact)
        fresh = GridMap(new, np.zeros_like(new), g.resolution, g.origin)
        for _ in range(10):
            a, b = rng.uniform([0, 0], [w, h], (2, 2))
            line = a + np.linspace(0, 1, 60)[:, None] * (b - a)
            assert nxt.min_clearance_cells(line) == fresh.min_clearance_cells(line)
        g = nxt
    # a field is not inherited from a grid that has none, nor onto one of another shape
    other = GridMap(np.zeros((5, 5), bool), np.zeros((5, 5), bool), 0.05)
    assert not other.inherit_clearance_bound(GridMap(occ, np.zeros_like(occ), 0.05), [])
    assert not other.inherit_clearance_bound(g, [])
