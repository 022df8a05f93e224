"""Tests of the reference examples, the JSON case format and the command line."""
import json
from pathlib import Path

import numpy as np
import pytest

from anisomesh import metric as am
from anisomesh.errors import ExpressionError, GeometryError, MetricError, NoRegionError
from anisomesh.examples import CASES
from anisomesh.jsonio import CaseError, load_case
from anisomesh.__main__ import EXIT_INPUT, EXIT_OK, build_parser, main, _options
from anisomesh.metric.tensors import tensor_to_sizes

ROOT = Path(__file__).resolve().parents[1]
EXAMPLES = sorted((ROOT / "examples").glob("*.json"))

SQUARE = [{"type": "segment", "p0": [0, 0], "p1": [1, 0]},
          {"type": "segment", "p0": [1, 0], "p1": [1, 1]},
          {"type": "segment", "p0": [1, 1], "p1": [0, 1]},
          {"type": "segment", "p0": [0, 1], "p1": [0, 0]}]


def case(**over):
    doc = {"curves": [dict(c) for c in SQUARE], "metric": {"type": "constant", "h1": 0.2, "h2": 0.1}}
    doc.update(over)
    return doc


# ----------------------------------------------------------------------------- examples
@pytest.mark.parametrize("name, lo, hi", [
    ("shock", 400, 900), ("boundary_layer_hole", 1500, 4000), ("curves", 2000, 4000),
    ("uniform_iso", 15000, 21000), ("plate_with_hole", 2500, 6000)])
def test_reference_cases_build_and_ask_for_sensible_counts(name, lo, hi):
    domain, metric = CASES[name]()
    assert len(domain.regions) == 1
    assert lo < am.expected_count(metric, domain) < hi


def test_scale_divides_sizes():
    d1, m1 = CASES["shock"]()
    d2, m2 = CASES["shock"](scale=2.0)
    p = np.array([[0.3, 0.2], [0.9, 0.7]])
    assert np.allclose(m2(p), 4.0 * m1(p))
    assert m2.h_min == pytest.approx(0.0025)
    _, fine = CASES["shock_fine"]()
    assert np.allclose(fine(p), 100.0 * m1(p))


def test_shock_sizes_follow_the_definition():
    _, m = CASES["shock"]()
    y = np.array([0.0, 0.25, 0.6])
    xs = 0.5 + 0.25 * np.sin(2 * np.pi * y)
    h1, h2, _ = tensor_to_sizes(m(np.column_stack([xs, y])))
    assert np.allclose(h2, 0.005) and np.allclose(h1, 0.1)      # on the shock
    # at (0.6, 0.5): phi = 0.1, |grad phi| = hypot(1, pi/2); at (0, 0.5) beyond the cap
    h1, h2, ang = tensor_to_sizes(m(np.array([[0.6, 0.5], [0.0, 0.5]])))
    d = 0.1 / np.hypot(1, np.pi / 2)
    assert np.allclose(h2, [0.005 + 0.095 * d / 0.25, 0.1]) and np.allclose(h1, 0.1)
    # the small size is along grad phi = (1, pi/2): h1 (largest) is across it
    assert np.allclose(np.tan(ang[0]), -1 / (np.pi / 2))


def test_holes_by_the_nesting_rule():
    domain, _ = CASES["boundary_layer_hole"]()
    assert domain.area == pytest.approx(8.0 - np.pi * 0.25, rel=1e-9)
    domain, _ = CASES["curves"]()
    assert domain.regions[0].interiors  # the internal circle is a hole


# ----------------------------------------------------------------------------- JSON format
@pytest.mark.parametrize("path", EXAMPLES, ids=[p.name for p in EXAMPLES])
def test_shipped_examples_load(path):
    domain, metric, options = load_case(path)
    assert domain.area > 0 and am.expected_count(metric, domain) > 100
    assert options["min_angle"] == 20.0


def test_all_curve_and_metric_types():
    doc = {
        "curves": [
            {"type": "segment", "p0": [0, 0], "p1": [2, 0]},
            {"type": "arc", "center": [2, 0.5], "radius": 0.5, "start": -90, "end": 90, "units": "deg"},
            {"type": "bezier", "control_points": [[2, 1], [1.5, 1.5], [0.5, 0.8], [0, 1]]},
            {"type": "bspline", "control_points": [[0, 1], [-0.2, 0.6], [0.1, 0.3], [0, 0]],
             "knots": [0, 0, 0, 0.5, 1, 1, 1], "degree": 2, "weights": [1, 2, 1, 1]},
            {"type": "circle", "id": "hole", "center": [1, 0.5], "radius": 0.2},
            {"type": "ellipse_arc", "center": [1.7, 0.5], "a": 0.15, "b": 0.1, "rotation": 0.3,
             "start": 0, "end": 6.283185307179586, "comment": "second hole"},
        ],
        "points": [[0.4, 0.5]],
        "metric": {"type": "intersect", "metrics": [
            {"type": "sizes", "h1": "0.1", "h2": "0.02 + 0.1*abs(y - 0.5)", "angle": 90, "units": "deg"},
            {"type": "boundary_layer", "curves": ["hole", 0], "h_normal": 0.01, "h_tangent": 0.1},
            {"type": "constant", "h1": 0.3, "h2": 0.3}]},
        "options": {"min_angle": 25, "gradation": None, "max_sites": 5000},
    }
    domain, metric, options = load_case(doc)
    assert len(domain.curves) == 6 and len(domain.points) == 1
    assert len(domain.regions[0].interiors) == 2
    assert options == {"min_angle": 25.0, "gradation": None, "max_sites": 5000}
    # the sizes metric alone: h2 across (direction 0 = x, since h1 is along 90 degrees)
    sizes = load_case(case(metric=doc["metric"]["metrics"][0]))[1]
    h1, h2, ang = tensor_to_sizes(sizes(np.array([[0.3, 0.5], [0.3, 0.9]])))
    assert np.allclose(h2, [0.02, 0.06]) and np.allclose(h1, 0.1)
    assert np.allclose(np.abs(ang), np.pi / 2)
    M = metric(np.array([[1.0, 0.3]]))         # 0.2 below the hole's centre: on the hole
    assert 1 / np.sqrt(np.linalg.eigvalsh(M)[0, 1]) == pytest.approx(0.01, rel=1e-6)


@pytest.mark.parametrize("mutate, error, pattern", [
    (lambda d: d["curves"].append({"type": "circle", "center": [0.5, 0.5], "radius": -1}),
     CaseError, r"^curves\[4\]\.radius: must be > 0"),
    (lambda d: d["curves"][1].update(type="spline"), CaseError, r"^curves\[1\]\.type: unknown curve type"),
    (lambda d: d["curves"][2].pop("p1"), CaseError, r"^curves\[2\]: missing key 'p1'"),
    (lambda d: d["curves"][2].update(p1=[1, "a"]), CaseError, r"^curves\[2\]\.p1: must be a point"),
    (lambda d: d["curves"][0].update(radius=1), CaseError, r"^curves\[0\]\.radius: unknown key"),
    (lambda d: d["curves"].append({"type": "bspline", "control_points": [[0, 0], [1, 1], [2, 0]],
                                   "knots": [0, 0, 1, 1], "degree": 2}),
     CaseError, r"^curves\[4\]\.knots: needs len\(control_points\) \+ degree \+ 1 = 6"),
    (lambda d: d["curves"].append({"type": "bezier", "control_points": [[0, 0]]}),
     CaseError, r"^curves\[4\]\.control_points: needs at least 2"),
    (lambda d: d["curves"].append({"type": "arc", "center": [0, 0], "radius": 1, "start": 0,
                                   "end": 1, "units": "grad"}), CaseError, r"^curves\[4\]\.units"),
    (lambda d: d["curves"].__setitem__(3, {"type": "segment", "p0": [0, 1], "p1": [0, 1]}),
     GeometryError, r"^curves\[3\]: zero-length segment"),
    (lambda d: d["curves"].pop(), NoRegionError, "no closed region"),
    (lambda d: d.update(metric={"type": "constant", "h1": 0, "h2": 1}), CaseError, r"^metric\.h1: must be > 0"),
    (lambda d: d.update(metric={"type": "sizes", "h1": "0.1", "h2": "x.real"}),
     ExpressionError, r"^metric\.h2: .*attribute access"),
    (lambda d: d.update(metric={"type": "boundary_layer", "curves": ["nope"], "h_normal": 0.1,
                                "h_tangent": 1}), CaseError, r"^metric\.curves\[0\]: no curve has id 'nope'"),
    (lambda d: d.update(metric={"type": "boundary_layer", "curves": [7], "h_normal": 0.1,
                                "h_tangent": 1}), CaseError, r"^metric\.curves\[0\]: must be a curve index 0\.\.3"),
    (lambda d: d.update(metric={"type": "boundary_layer", "curves": [0], "h_normal": 0.1,
                                "h_tangent": 1, "growth": 0.5}), CaseError, r"^metric\.growth: must be >= 1"),
    (lambda d: d.update(metric={"type": "intersect", "metrics": [{"type": "constant", "h1": 1, "h2": 1},
                                                                 {"type": "foo"}]}),
     CaseError, r"^metric\.metrics\[1\]\.type: unknown metric type"),
    (lambda d: d.update(options={"min_angle": 70}), CaseError, r"^options\.min_angle: must be below 60"),
    (lambda d: d.update(options={"max_sites": 2.5}), CaseError, r"^options\.max_sites: must be an integer"),
    (lambda d: d.update(options={"gradation": 0.5}), CaseError, r"^options\.gradation: must be >= 1"),
    (lambda d: d.update(options={"min_angel": 20}), CaseError, r"^options\.min_angel: unknown key"),
    (lambda d: d.update(point=[[0.5, 0.5]]), CaseError, r"^point: unknown key"),
    (lambda d: d.update(points=[[0.5]]), CaseError, r"^points\[0\]: must be a point"),
    (lambda d: d.pop("metric"), CaseError, "missing key 'metric'"),
])
def test_errors_name_the_json_path(mutate, error, pattern):
    doc = case()
    mutate(doc)
    with pytest.raises(error, match=pattern):
        load_case(doc)


def test_curve_errors_keep_the_curve_index():
    doc = case()
    doc["curves"][3] = {"type": "segment", "p0": [0, 1], "p1": [0, 1]}
    with pytest.raises(GeometryError) as info:
        load_case(doc)
    assert info.value.curve == 3


def test_metric_errors_from_builders_are_prefixed():
    doc = case(metric={"type": "boundary_layer", "curves": [0], "h_normal": 0.1, "h_tangent": 1.0})
    assert load_case(doc)[1] is not None
    bad = case(metric={"type": "sizes", "h1": "x - 0.5", "h2": "0.1"})
    metric = load_case(bad)[1]                       # sizes are checked where evaluated
    with pytest.raises(MetricError, match="point 0"):
        metric(np.array([[0.1, 0.1]]))


def test_bad_json_file(tmp_path):
    path = tmp_path / "bad.json"
    path.write_text('{"curves": [}')
    with pytest.raises(CaseError, match="invalid JSON at line 1, column 13"):
        load_case(path)
    with pytest.raises(CaseError, match="cannot read"):
        load_case(tmp_path / "missing.json")


# ----------------------------------------------------------------------------- command line
def test_parser_and_option_merge():
    parser = build_parser()
    args = parser.parse_args(["mesh", "in.json", "-o", "out.vtk", "--png", "p.png",
                              "--min-angle", "25", "--gradation", "none", "--max-sites", "100"])
    assert (args.command, args.input, args.output, args.png) == ("mesh", "in.json", "out.vtk", "p.png")
    assert _options(args, {"min_angle": 20.0, "gradation": 1.3}) == \
        {"min_angle": 25.0, "gradation": None, "max_sites": 100}
    args = parser.parse_args(["example", "shock", "-o", "o.npz"])
    assert args.scale == 1.0 and _options(args, {"gradation": 1.3}) == {"gradation": 1.3}
    for bad in (["mesh", "a.json"], ["mesh", "a.json", "-o", "x.npz", "--min-angle", "70"],
                ["mesh", "a.json", "-o", "x.npz", "--gradation", "0.5"],
                ["mesh", "a.json", "-o", "x.npz", "--max-sites", "0"], ["example", "nope", "-o", "x.npz"]):
        with pytest.raises(SystemExit) as info:
            parser.parse_args(bad)
        assert info.value.code == 2


def test_cli_bad_inputs_exit_2(tmp_path, capsys):
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps(case(metric={"type": "constant", "h1": -1, "h2": 1})))
    assert main(["mesh", str(bad), "-o", str(tmp_path / "o.npz"), "-q"]) == EXIT_INPUT
    assert "metric.h1: must be > 0" in capsys.readouterr().err
    assert main(["mesh", str(bad), "-o", str(tmp_path / "o.stl")]) == EXIT_INPUT
    assert "unsupported output" in capsys.readouterr().err


def test_cli_list(capsys):
    assert main(["list"]) == EXIT_OK
    out = capsys.readouterr().out
    assert all(name in out for name in CASES)


def test_cli_budget_exceeded_exits_2(tmp_path, capsys):
    pytest.importorskip("anisomesh.engine")
    good = tmp_path / "sq.json"
    good.write_text(json.dumps(case()))
    code = main(["mesh", str(good), "-o", str(tmp_path / "o.npz"), "--max-sites", "2", "-q"])
    assert code == EXIT_INPUT and "max_sites" in capsys.readouterr().err
    assert not (tmp_path / "o.npz").exists()


def test_cli_meshes_json_and_example(tmp_path, capsys):
    pytest.importorskip("anisomesh.engine")
    pytest.importorskip("anisomesh.verify")
    pytest.importorskip("matplotlib")
    good = tmp_path / "sq.json"
    good.write_text(json.dumps(case(options={"min_angle": 20})))
    out, png = tmp_path / "sq.npz", tmp_path / "sq.png"
    assert main(["mesh", str(good), "-o", str(out), "--png", str(png), "-q"]) == EXIT_OK
    text = capsys.readouterr().out
    assert "triangles" in text and "OK" in text
    data = np.load(out)
    assert data["triangles"].shape[1] == 3 and len(data["points"]) > 20
    assert png.stat().st_size > 1000
    ex = tmp_path / "iso.npz"
    assert main(["example", "uniform_iso", "--scale", "0.25", "-o", str(ex), "-q"]) == EXIT_OK
    tri = np.load(ex)["triangles"]
    assert 700 < len(tri) < 2000    # h = 0.08 on the unit disk asks for about 1.1k


def test_cli_writes_meshio_formats(tmp_path):
    pytest.importorskip("anisomesh.engine")
    pytest.importorskip("anisomesh.verify")
    meshio = pytest.importorskip("meshio")
    good = tmp_path / "sq.json"
    good.write_text(json.dumps(case()))
    out = tmp_path / "sq.vtk"
    assert main(["mesh", str(good), "-o", str(out), "-q"]) == EXIT_OK
    assert len(meshio.read(out).cells_dict["triangle"]) > 20


def test_plot_mesh_with_metric_angle_colours(tmp_path):
    pytest.importorskip("matplotlib")
    from anisomesh.mesh import Mesh
    from anisomesh.plot import metric_angles, plot_mesh
    pts = np.array([[0, 0], [1, 0], [1, 1], [0, 1], [0.5, 0.5]], dtype=float)
    tri = np.array([[0, 1, 4], [1, 2, 4], [2, 3, 4], [3, 0, 4]])
    edges = np.array([[0, 1], [1, 2], [2, 3], [3, 0]])
    mesh = Mesh(points=pts, triangles=tri, regions=np.zeros(4, dtype=np.int64), edges=edges,
                edge_curve=np.arange(4), edge_params=np.tile([0.0, 1.0], (4, 1)),
                exempt=np.zeros(4, dtype=bool))
    centroids = pts[tri].mean(axis=1)
    ang = metric_angles(am.constant(1.0, 0.1, 0.3), centroids)
    assert np.allclose(ang, 0.3)
    out = tmp_path / "m.png"
    plot_mesh(mesh, out, title="four triangles", values=ang, values_label="metric angle (rad)")
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    with pytest.raises(ValueError, match="one entry per triangle"):
        plot_mesh(mesh, out, values=ang[:2])


def test_cli_example_with_a_graded_metric_verifies(tmp_path, capsys):
    """A case whose metric gradation changes: verified against the metric it was made for."""
    out = tmp_path / "shock.npz"
    assert main(["example", "shock", "--scale", "0.5", "-o", str(out), "-q"]) == EXIT_OK
    assert out.exists()
