"""Job-file specs -> shapes: ``load_shape(spec, dim, base, where)`` turns one spec dict
(box, polygon, polygon_file, mesh_file and their modifiers) into a ``Shape``; ``base`` is the
folder relative file paths are read from (the job file's), ``where`` names the job key and
starts every error message.
"""
from __future__ import annotations

import json
import os

import numpy as np

from .mesh import Mesh
from .shapes import AXES, MODIFIER_KEYS, SHAPE_KEYS, Box, Polygon2D, Prism, fail


def _numbers(value, shape, where, what):
    """value as a finite float array of ``shape`` (-1: any length >= 0), or a GeometryError."""
    try:
        a = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError):
        fail(where, f"{what} must be numbers of shape {_shape_text(shape)}, got {value!r}")
    if a.ndim != len(shape) or any(s != -1 and s != n for s, n in zip(shape, a.shape)):
        fail(where, f"{what} must have shape {_shape_text(shape)}, got {list(a.shape)}")
    if not np.all(np.isfinite(a)):
        fail(where, f"{what} holds a number that is not finite")
    return a


def _shape_text(shape):
    return "[" + ", ".join("n" if s == -1 else str(s) for s in shape) + "]"


def _resolve(path, base, where, key):
    if not isinstance(path, str) or not path:
        fail(where, f"{key} must be a file name, got {path!r}")
    full = path if os.path.isabs(path) else os.path.join(base or ".", path)
    shown = os.path.relpath(full) if not os.path.relpath(full).startswith("..") else os.path.abspath(full)
    if not os.path.isfile(full):
        fail(where, f"{key} '{path}': no such file ({os.path.abspath(full)})")
    if not os.access(full, os.R_OK):
        fail(where, f"{key} '{path}': file is not readable ({os.path.abspath(full)})")
    return full, shown


def _valid_polygon(geom, where, name):
    import shapely
    if geom.is_empty or geom.geom_type not in ("Polygon", "MultiPolygon"):
        fail(where, f"{name}: expected a Polygon or MultiPolygon, got {geom.geom_type}"
              + (" (empty)" if geom.is_empty else ""))
    if not geom.is_valid:
        fail(where, f"{name}: invalid polygon: {shapely.is_valid_reason(geom)}")
    if geom.area <= 0.0:
        fail(where, f"{name}: polygon has no area")
    return geom


def _ring(value, where, what):
    v = _numbers(value, (-1, 2), where, what)
    if len(v) < 3:
        fail(where, f"{what} needs at least 3 vertices [x, z], got {len(v)}")
    return v


def _read_polygon_file(full, shown, where):
    import shapely
    import shapely.geometry
    ext = os.path.splitext(full)[1].lower()
    try:
        text = open(full, encoding="utf-8").read()
    except OSError as e:
        fail(where, f"{shown}: cannot be read: {e}")
    if ext in (".csv", ".txt"):
        rows = []
        for n, line in enumerate(text.splitlines(), 1):
            line = line.split("#", 1)[0].replace(",", " ").split()
            if not line:
                continue
            if len(line) != 2:
                fail(where, f"{shown} line {n}: expected two columns x z, got {len(line)}")
            try:
                rows.append([float(line[0]), float(line[1])])
            except ValueError:
                fail(where, f"{shown} line {n}: not a number: {' '.join(line)}")
        return shapely.Polygon(_ring(rows, where, shown))
    if ext == ".wkt":
        try:
            return shapely.from_wkt(text.strip())
        except Exception as e:                               # shapely's GEOSException and kin
            fail(where, f"{shown}: not well-known text: {e}")
    if ext in (".geojson", ".json"):
        try:
            g = json.loads(text)
        except json.JSONDecodeError as e:
            fail(where, f"{shown}: not JSON: {e}")
        if isinstance(g, dict) and g.get("type") == "FeatureCollection":
            feats = g.get("features") or []
            if len(feats) != 1:
                fail(where, f"{shown}: a FeatureCollection must hold exactly one feature, it holds {len(feats)}")
            g = feats[0]
        if isinstance(g, dict) and g.get("type") == "Feature":
            g = g.get("geometry")
        if not isinstance(g, dict) or g.get("type") not in ("Polygon", "MultiPolygon"):
            fail(where, f"{shown}: expected a GeoJSON Polygon or MultiPolygon")
        try:
            return shapely.geometry.shape(g)
        except Exception as e:
            fail(where, f"{shown}: bad GeoJSON geometry: {e}")
    fail(where, f"{shown}: unknown polygon file type '{ext}' (use .csv, .txt, .wkt or .geojson)")


def _read_mesh_file(full, shown, where):
    import trimesh
    ext = os.path.splitext(full)[1].lower()
    if ext not in (".stl", ".obj"):
        fail(where, f"{shown}: unknown mesh file type '{ext}' (use .stl or .obj)")
    try:
        mesh = trimesh.load(full, force="mesh")              # merges duplicate vertices (STL stores none shared)
    except Exception as e:                                   # trimesh raises many kinds on a bad file
        fail(where, f"{shown}: cannot be read as a mesh: {e}")
    if not isinstance(mesh, trimesh.Trimesh):
        fail(where, f"{shown}: holds no triangle mesh")
    return mesh


def load_shape(spec, dim, base=".", where=""):
    """The Shape of one job-file spec dict (lengths in metres, files relative to ``base``).

    Exactly one of SHAPE_KEYS: ``box`` [[lo], [hi]] (dim coordinates each),
    ``polygon`` [[x, z], ...] (+ ``holes`` [[[x, z], ...], ...]), ``polygon_file``
    (.csv/.txt two columns x z, .wkt, .geojson), ``mesh_file`` (.stl/.obj, 3-D);
    ``extrude_y`` [y0, y1] makes a 2-D polygon a prism in 3-D; ``scale`` (float,
    about the origin, first) and ``translate`` [dim] for the files. Other keys of
    ``spec`` are left to the caller. Raises GeometryError starting with ``where``.
    """
    if dim not in (2, 3):
        raise ValueError(f"dim must be 2 or 3, got {dim}")
    if not isinstance(spec, dict):
        fail(where, f"a shape must be a table with one of {', '.join(SHAPE_KEYS)}, got {spec!r}")
    kinds = [k for k in SHAPE_KEYS if k in spec]
    if len(kinds) != 1:
        fail(where, f"give exactly one of {', '.join(SHAPE_KEYS)}" + (f", got {', '.join(kinds)}" if kinds else ""))
    kind = kinds[0]
    for mod, allowed in MODIFIER_KEYS.items():
        if mod in spec and kind not in allowed:
            fail(where, f"key '{mod}' goes with {' or '.join(allowed)}, not with {kind}")
    if "extrude_y" in spec and dim != 3:
        fail(where, "extrude_y makes a 3-D prism; this scene is 2-D")
    ax = AXES[dim]

    if kind == "box":
        b = _numbers(spec["box"], (2, -1), where, "box")
        if b.shape[1] != dim:
            fail(where, f"box corners have {b.shape[1]} coordinates; this scene is {dim}-D ({', '.join(ax)})")
        if np.any(b[1] <= b[0]):
            a = int(np.flatnonzero(b[1] <= b[0])[0])
            fail(where, f"box is empty: {ax[a]} from {b[0, a]} to {b[1, a]} m (the second corner must be larger)")
        return Box(b[0], b[1])

    if kind == "mesh_file":
        if dim != 3:
            fail(where, f"mesh_file '{spec['mesh_file']}' is a 3-D mesh; this scene is 2-D "
                         f"(use polygon or polygon_file)")
        full, shown = _resolve(spec["mesh_file"], base, where, "mesh_file")
        mesh = _read_mesh_file(full, shown, where)
        if "scale" in spec:
            mesh.apply_scale(_positive(spec["scale"], where))
        if "translate" in spec:
            mesh.apply_translation(_numbers(spec["translate"], (3,), where, "translate"))
        return Mesh(mesh, shown, where)

    import shapely
    import shapely.affinity
    if kind == "polygon":
        holes = [_ring(h, where, f"holes[{i}]") for i, h in enumerate(spec.get("holes", []) or [])]
        geom = shapely.Polygon(_ring(spec["polygon"], where, "polygon"), holes)
        name = "polygon"
    else:
        full, name = _resolve(spec["polygon_file"], base, where, "polygon_file")
        geom = _read_polygon_file(full, name, where)
        if "scale" in spec:
            s = _positive(spec["scale"], where)
            geom = shapely.affinity.scale(geom, s, s, origin=(0.0, 0.0))
        if "translate" in spec:
            t = _numbers(spec["translate"], (dim,), where, "translate")
            geom = shapely.affinity.translate(geom, t[0], t[-1])   # (x, z); a y shift is extrude_y's
    section = Polygon2D(_valid_polygon(geom, where, name), name)
    if dim == 2:
        return section
    if "extrude_y" not in spec:
        fail(where, f"{name} is 2-D (x, z); in a 3-D scene give extrude_y = [y0, y1] to make it a prism")
    y = _numbers(spec["extrude_y"], (2,), where, "extrude_y")
    if "translate" in spec:
        y = y + _numbers(spec["translate"], (3,), where, "translate")[1]
    if y[1] <= y[0]:
        fail(where, f"extrude_y is empty: y from {y[0]} to {y[1]} m")
    return Prism(section, y[0], y[1], name)


def _positive(value, where):
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not np.isfinite(value) or value <= 0:
        fail(where, f"scale must be a positive number, got {value!r}")
    return float(value)
