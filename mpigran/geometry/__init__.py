"""Geometry from job-file specs: shapes (boxes, polygons, meshes) and lattice fills (docs/geometry.md).

Pure (no MPI): a scene builds the same ``LatticeRegion`` on every rank from
per-column data and asks it for the positions of its own block of local
indices only.
"""
from .shapes import GeometryError, Shape, Box, Polygon2D, Prism, SHAPE_KEYS, MODIFIER_KEYS
from .mesh import Mesh
from .loading import load_shape
from .lattice import LatticeRegion
from .checks import check_inside, check_not_empty, gap_widths, gap_width, check_gap

__all__ = ["GeometryError", "Shape", "Box", "Polygon2D", "Prism", "Mesh", "load_shape", "SHAPE_KEYS",
           "MODIFIER_KEYS", "LatticeRegion", "check_inside", "check_not_empty", "gap_widths", "gap_width",
           "check_gap"]
