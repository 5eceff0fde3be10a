"""Shapes from job-file specs (mpigran/geometry/shapes.py, mesh.py, loading.py): the loaders and every refusal message."""
import json
import os

import numpy as np
import pytest
import trimesh

from mpigran.geometry import GeometryError, Mesh, Polygon2D, Prism, Box, load_shape

WHERE = "[[walls]] 2 'floor'"
SQUARE_HOLE = {"polygon": [[0, 0], [0.1, 0], [0.1, 0.08], [0, 0.08]],
               "holes": [[[0.03, 0.02], [0.07, 0.02], [0.05, 0.06]]]}


def refused(spec, dim, base=".", *words):
    with pytest.raises(GeometryError) as e:
        load_shape(spec, dim, base, WHERE)
    msg = str(e.value)
    assert msg.startswith(WHERE + ": "), msg
    for w in words:
        assert w in msg, msg
    return msg


def box_mesh(tmp_path, name="box.stl", faces=None, transform=None, extents=(0.05, 0.04, 0.03)):
    b = trimesh.creation.box(extents=extents, transform=transform)
    m = trimesh.Trimesh(b.vertices, b.faces if faces is None else faces(b.faces), process=False)
    path = tmp_path / name
    m.export(str(path))
    return path


# ------------------------------------------------------------------------------------------- loading

def test_box_2d_and_3d():
    b = load_shape({"box": [[0.0, 0.1], [0.2, 0.3]]}, 2)
    assert isinstance(b, Box) and b.measure() == pytest.approx(0.04)
    b3 = load_shape({"box": [[0, 0, 0], [1, 2, 3]]}, 3)
    assert b3.measure() == pytest.approx(6.0)
    assert b3.contains(np.array([[0.5, 1, 1], [1.0, 1, 1]])).tolist() == [True, False]   # half-open


def test_polygon_with_hole_inline():
    s = load_shape(SQUARE_HOLE, 2)
    assert isinstance(s, Polygon2D)
    assert s.measure() == pytest.approx(0.1 * 0.08 - 0.5 * 0.04 * 0.04)
    assert s.contains(np.array([[0.05, 0.03], [0.01, 0.01]])).tolist() == [False, True]


def test_polygon_files_agree(tmp_path):
    ring = [[0, 0], [0.1, 0], [0.1, 0.05], [0.04, 0.02], [0, 0.05]]
    (tmp_path / "a.csv").write_text("# x, z in m\n" + "\n".join(f"{x}, {z}" for x, z in ring) + "\n")
    (tmp_path / "b.txt").write_text("\n".join(f"{x} {z}   # vertex" for x, z in ring))
    wkt = "POLYGON ((" + ", ".join(f"{x} {z}" for x, z in ring + ring[:1]) + "))"
    (tmp_path / "c.wkt").write_text(wkt)
    geo = {"type": "Polygon", "coordinates": [ring + ring[:1]]}
    (tmp_path / "d.geojson").write_text(json.dumps(geo))
    (tmp_path / "e.geojson").write_text(json.dumps({"type": "FeatureCollection", "features": [
        {"type": "Feature", "properties": {}, "geometry": geo}]}))
    inline = load_shape({"polygon": ring}, 2)
    for f in ("a.csv", "b.txt", "c.wkt", "d.geojson", "e.geojson"):
        s = load_shape({"polygon_file": f}, 2, str(tmp_path), WHERE)
        assert s.geom.equals(inline.geom), f
        assert s.name.endswith(f)


def test_multipolygon_scale_translate(tmp_path):
    (tmp_path / "m.wkt").write_text("MULTIPOLYGON (((0 0, 1 0, 1 1, 0 1, 0 0)), ((2 0, 3 0, 3 1, 2 1, 2 0)))")
    s = load_shape({"polygon_file": "m.wkt", "scale": 0.01, "translate": [0.5, -0.2]}, 2, str(tmp_path))
    assert s.measure() == pytest.approx(2e-4)
    lo, hi = s.bounds()
    assert np.allclose(lo, [0.5, -0.2]) and np.allclose(hi, [0.53, -0.19])


def test_prism_from_polygon_in_3d():
    s = load_shape({"polygon": [[0, 0], [0.1, 0], [0, 0.1]], "extrude_y": [-0.02, 0.03]}, 3)
    assert isinstance(s, Prism)
    assert s.measure() == pytest.approx(0.005 * 0.05)
    lo, hi = s.bounds()
    assert np.allclose(lo, [0, -0.02, 0]) and np.allclose(hi, [0.1, 0.03, 0.1])


def test_mesh_stl_obj_scale_translate(tmp_path):
    stl = box_mesh(tmp_path)
    s = load_shape({"mesh_file": "box.stl"}, 3, str(tmp_path))
    assert isinstance(s, Mesh) and s.measure() == pytest.approx(0.05 * 0.04 * 0.03)
    trimesh.load(str(stl)).export(str(tmp_path / "box.obj"))
    s2 = load_shape({"mesh_file": "box.obj", "scale": 2.0, "translate": [1, 2, 3]}, 3, str(tmp_path))
    assert s2.measure() == pytest.approx(8 * 0.05 * 0.04 * 0.03)
    assert np.allclose(s2.bounds()[0], [1 - 0.05, 2 - 0.04, 3 - 0.03])


def test_committed_silo_mesh_is_closed():
    root = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
    s = load_shape({"mesh_file": "geometry/silo3d_D12mm.stl"}, 3, os.path.join(root, "jobs"))
    m = s.mesh
    assert m.is_watertight and m.is_winding_consistent and m.is_volume
    lo, hi = s.bounds()
    assert np.allclose(lo, [-0.038, -0.038, -0.008], atol=1e-7) and np.allclose(hi, [0.038, 0.038, 0.06], atol=1e-7)
    # floor ring + wall of a 48-gon: 24 sin(2 pi / 48) r^2 per unit height
    A = lambda r: 24 * np.sin(2 * np.pi / 48) * r * r
    V = (A(0.038) - A(0.006)) * 0.008 + (A(0.038) - A(0.03)) * 0.06
    assert s.measure() == pytest.approx(V, rel=1e-6)


def test_quarter_silo_mesh_is_the_closed_quarter_of_the_full_one():
    """silo_mesh(quarter=True): x, y >= 0, the two cut faces capped (a closed volume), a quarter
    of the full silo's volume with the same facets; the committed quarter job's D is twice its
    orifice line's gap (symmetry_planes = 2)."""
    from mpigran.geometry.jobspec import orifice_width
    from mpigran.geometry.mesh import mesh_defects
    from mpigran.geometry.silo import silo_mesh, interior_mesh
    from mpigran.jobfile import load_job
    full = silo_mesh(0.1, 0.02, 0.2, 0.04, 0.02, sections=48)
    q = silo_mesh(0.1, 0.02, 0.2, 0.04, 0.02, sections=48, quarter=True)
    assert mesh_defects(q) is None or mesh_defects(q) == ""
    assert q.is_watertight and q.is_winding_consistent and q.is_volume
    assert np.allclose(q.bounds, [[0, 0, -0.02], [0.12, 0.12, 0.2]], atol=1e-12)
    assert q.volume == pytest.approx(0.25 * full.volume, rel=1e-9)
    fill = interior_mesh(0.1, 0.16, sections=48, quarter=True)
    assert fill.is_volume and fill.volume == pytest.approx(0.25 * interior_mesh(0.1, 0.16).volume, rel=1e-9)
    root = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
    job = load_job(os.path.join(root, "jobs", "silo", "silo3d_q_D40.toml"))
    # the line runs 0.1 mm off the plane y = 0 (not on the wall's face), where the orifice's
    # 12-facet quarter circle is 3.3e-4 inside its radius
    assert orifice_width(job, job["sinks"][0]) == pytest.approx(0.04, rel=5e-4)


# ----------------------------------------------------------------------------------------- refusals

def test_refuses_missing_files(tmp_path):
    refused({"polygon_file": "nope.csv"}, 2, str(tmp_path), "polygon_file 'nope.csv'", "no such file")
    refused({"mesh_file": "nope.stl"}, 3, str(tmp_path), "mesh_file 'nope.stl'", "no such file",
            str(tmp_path / "nope.stl"))


def test_refuses_open_mesh(tmp_path):
    box_mesh(tmp_path, "open.stl", faces=lambda f: f[2:])           # one side of the box gone
    refused({"mesh_file": "open.stl"}, 3, str(tmp_path), "open.stl: mesh is not watertight (4 open edges)")


def test_refuses_inconsistent_and_inverted_winding(tmp_path):
    def flip_one(f):
        f = f.copy()
        f[0] = f[0][::-1]
        return f
    box_mesh(tmp_path, "flip.obj", faces=flip_one)
    refused({"mesh_file": "flip.obj"}, 3, str(tmp_path), "flip.obj", "inconsistent winding")
    box_mesh(tmp_path, "inv.stl", faces=lambda f: f[:, ::-1])
    refused({"mesh_file": "inv.stl"}, 3, str(tmp_path), "inv.stl", "inside out")


def test_refuses_unreadable_or_wrong_files(tmp_path):
    (tmp_path / "junk.stl").write_bytes(b"\x00\x01 not a mesh")
    refused({"mesh_file": "junk.stl"}, 3, str(tmp_path), "junk.stl")
    (tmp_path / "x.ply").write_text("ply")
    refused({"mesh_file": "x.ply"}, 3, str(tmp_path), "unknown mesh file type '.ply'")
    (tmp_path / "x.dxf").write_text("")
    refused({"polygon_file": "x.dxf"}, 2, str(tmp_path), "unknown polygon file type")
    (tmp_path / "l.wkt").write_text("LINESTRING (0 0, 1 1)")
    refused({"polygon_file": "l.wkt"}, 2, str(tmp_path), "expected a Polygon or MultiPolygon, got LineString")
    (tmp_path / "bad.csv").write_text("0 0\n1 0 5\n1 1\n")
    refused({"polygon_file": "bad.csv"}, 2, str(tmp_path), "bad.csv line 2: expected two columns")
    (tmp_path / "two.geojson").write_text(json.dumps({"type": "FeatureCollection", "features": []}))
    refused({"polygon_file": "two.geojson"}, 2, str(tmp_path), "exactly one feature")


def test_refuses_invalid_polygon():
    msg = refused({"polygon": [[0, 0], [1, 1], [1, 0], [0, 1]]}, 2, ".", "invalid polygon", "Self-intersection")
    assert "[0.5 0.5]" in msg                                       # shapely says where
    refused({"polygon": [[0, 0], [1, 0]]}, 2, ".", "at least 3 vertices")
    refused({"polygon": [[0, 0], [1, 0], [2, 0]]}, 2, ".", "invalid polygon")   # no area
    refused({"polygon": [[0, 0], [1, "a"], [2, 0]]}, 2, ".", "polygon must be numbers")


def test_refuses_wrong_dimension(tmp_path):
    box_mesh(tmp_path)
    refused({"mesh_file": "box.stl"}, 2, str(tmp_path), "3-D mesh; this scene is 2-D")
    refused({"polygon": [[0, 0], [1, 0], [0, 1]]}, 3, ".", "is 2-D (x, z)", "extrude_y")
    refused({"polygon": [[0, 0], [1, 0], [0, 1]], "extrude_y": [0, 1]}, 2, ".", "extrude_y makes a 3-D prism")
    refused({"box": [[0, 0], [1, 1]]}, 3, ".", "box corners have 2 coordinates; this scene is 3-D")


def test_refuses_empty_or_ambiguous_specs(tmp_path):
    box_mesh(tmp_path)
    refused({"box": [[0, 0], [1, 0]]}, 2, ".", "box is empty: z from 0.0 to 0.0 m")
    refused({"polygon": [[0, 0], [1, 0], [0, 1]], "extrude_y": [1, 1]}, 3, ".", "extrude_y is empty")
    refused({"box": [[0, 0], [1, 1]], "polygon": [[0, 0], [1, 0], [0, 1]]}, 2, ".", "exactly one of")
    refused({"thickness": 3}, 2, ".", "exactly one of")
    refused({"box": [[0, 0], [1, 1]], "holes": []}, 2, ".", "'holes' goes with polygon")
    refused({"mesh_file": "box.stl", "scale": -1}, 3, str(tmp_path), "scale must be a positive number")
    refused("floor", 2, ".", "must be a table")
