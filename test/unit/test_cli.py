"""The polytope-plan command line: plans, JSON, figure, polytope files, errors."""

import json

import numpy as np
import pytest
from conftest import SHARED_MAPS, shared_map_path

from polytope_planner.app.cli import main
from polytope_planner.planner import PlannerConfig, PolytopePlanner

JSON_KEYS = {
    "polytopes",
    "regions",
    "sequence",
    "start_used",
    "goal_used",
    "degree",
    "method",
    "control_points",
    "path",
    "length",
    "min_clearance",
    "status",
    "message",
    "timings_ms",
}


def test_demo_plan_json_and_plot(tmp_path, capsys):
    out, png = tmp_path / "r.json", tmp_path / "r.png"
    assert main(["--demo", "--json", str(out), "--plot", str(png), "--hulls"]) == 0
    text = capsys.readouterr().out
    assert "polytope map" in text and "path" in text and "timings" in text
    assert len(text.splitlines()) < 25  # one screen
    res = json.loads(out.read_text())
    assert JSON_KEYS <= set(res)
    assert set(res["timings_ms"]) >= {"map", "sequence", "optimisation", "total"}
    assert res["path_timings_ms"] and all(v >= 0 for v in res["path_timings_ms"].values())
    assert res["status"] == 0 and res["method"] == "bezier_guarantee"
    path = np.array(res["path"])
    np.testing.assert_allclose(path[0], res["start_used"], atol=1e-9)
    np.testing.assert_allclose(path[-1], res["goal_used"], atol=1e-9)
    assert res["length"] > 0 and res["min_clearance"] >= 0.2 - 0.05
    assert png.stat().st_size > 10000 and png.read_bytes()[:4] == b"\x89PNG"


def test_headings_degree_method_options(tmp_path):
    out = tmp_path / "r.json"
    args = [
        "--demo",
        "--start",
        "0.6",
        "3.6",
        "0.0",
        "--goal",
        "9.3",
        "6.8",
        "1.0",
        "--degree",
        "4",
        "--method",
        "bspline_guarantee",
        "--json",
        str(out),
    ]
    assert main(args) == 0
    res = json.loads(out.read_text())
    assert res["degree"] == 4 and res["requested_method"] == "bspline_guarantee"
    assert res["start_heading_honoured"] in (True, False)


@pytest.mark.parametrize("name", sorted(SHARED_MAPS))
def test_every_shared_map(name, tmp_path, capsys):
    yaml_path = shared_map_path(name)
    npz, out = tmp_path / "p.npz", tmp_path / "r.json"
    assert main([yaml_path, "--save-polytopes", str(npz), "--json", str(out)]) == 0
    res = json.loads(out.read_text())
    assert res["sequence"] is None and res["path"] is None  # map only: keys are null
    assert len(res["polytopes"]) > 0
    # plan between the centroids of the two largest primary-region polytopes, reusing the file
    planner = PolytopePlanner.from_yaml(yaml_path, PlannerConfig())
    prim = [p for p in planner.pmap.polytopes if p.region == planner.pmap.primary_region]
    a, b = sorted(prim, key=lambda p: -p.area)[:2]
    assert a.contains(a.centroid) and b.contains(b.centroid)
    args = [
        yaml_path,
        "--load-polytopes",
        str(npz),
        "--json",
        str(out),
        "--start",
        str(a.centroid[0]),
        str(a.centroid[1]),
        "--goal",
        str(b.centroid[0]),
        str(b.centroid[1]),
    ]
    assert main(args) == 0
    res = json.loads(out.read_text())
    assert res["status"] == 0 and len(res["path"]) > 1


def test_errors_are_one_line_and_non_zero(tmp_path, capsys):
    code = main([str(tmp_path / "missing.yaml")])
    err = capsys.readouterr().err
    assert code != 0 and err.count("\n") == 1 and "missing.yaml" in err
    code = main(["--demo", "--start", "0.6", "3.6", "--goal", "nan", "1"])
    err = capsys.readouterr().err
    assert code != 0 and err.count("\n") == 1 and "not finite" in err
    code = main(["--demo", "--degree", "9", "--start", "0.6", "3.6", "--goal", "9.3", "6.8"])
    err = capsys.readouterr().err
    assert code != 0 and "degree" in err


def test_every_cli_option_reaches_the_plan(tmp_path):
    """Flags generated from the option tables (here ones added with them: --max-move,
    --time-limit) set the options the plan uses."""
    out = tmp_path / "r.json"
    args = ["--demo", "--json", str(out), "--time-limit", "2.5", "--max-move", "0.5"]
    args += ["--decomposition", "triangles", "--degree", "2"]
    assert main(args) == 0
    res = json.loads(out.read_text())
    assert res["map_params"]["decomposition"] == "triangles" and res["degree"] == 2
    code = main(["--demo", "--time-limit", "-1"])
    assert code != 0


def test_summary_prints_the_timings_the_core_reports(capsys):
    assert main(["--demo"]) == 0
    text = capsys.readouterr().out
    line = [t for t in text.splitlines() if t.startswith("timings (ms)")][0]
    for key in ("sequence", "optimisation", "total", "map"):
        assert key in line
