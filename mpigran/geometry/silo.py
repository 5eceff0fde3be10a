"""Closed meshes of a flat-bottomed cylindrical silo and of its interior (scripts/make_silo_mesh.py).

Both are surfaces of revolution about the z axis (trimesh.creation.revolve of
an (r, z) profile, counter-clockwise so the normals point out), centred on
x = y = 0 with the floor's top face at z = 0: the granular fill stands on
z >= 0, the orifice runs through the floor from z = -floor to 0.
"""
from __future__ import annotations

import numpy as np


def silo_profile(radius, wall, height, orifice, floor):
    """[6, 2] (r, z) vertices, counter-clockwise, of the L-shaped half-section of the silo's solid.

    radius: inner radius of the wall; wall, floor: thicknesses; height: the wall's
    top above the floor's top face; orifice: diameter of the central hole.
    """
    a = 0.5 * orifice
    if not (0.0 < a < radius and wall > 0.0 and floor > 0.0 and height > 0.0):
        raise ValueError("silo needs 0 < orifice < 2 radius and positive wall, floor and height")
    R = radius + wall
    return np.array([[a, -floor], [R, -floor], [R, height], [radius, height], [radius, 0.0], [a, 0.0]])


def revolved(profile, sections, quarter=False):
    """Closed trimesh of the (r, z) polygon ``profile`` [n, 2] (counter-clockwise) revolved about z:
    a full turn, or (``quarter``) from the +x to the +y axis with the two cut faces capped
    (triangulated by mapbox-earcut), the x >= 0, y >= 0 quarter between symmetry planes.
    ``sections``: facets per full turn."""
    import trimesh
    closed = np.vstack([profile, profile[:1]])              # revolve closes only a closed line string
    if quarter:
        mesh = trimesh.creation.revolve(closed, angle=0.5 * np.pi, cap=True, sections=max(int(sections) // 4, 1))
    else:
        mesh = trimesh.creation.revolve(closed, sections=int(sections))
    mesh.merge_vertices()
    return mesh


def silo_mesh(radius, wall, height, orifice, floor, sections=48, quarter=False):
    """The silo's solid (floor ring with a central orifice, cylindrical wall) as one closed trimesh."""
    return revolved(silo_profile(radius, wall, height, orifice, floor), sections, quarter)


def interior_mesh(radius, height, sections=48, quarter=False):
    """The silo's inside, r < radius and 0 < z < height, with the same sections (it meets the wall's facets)."""
    return revolved(np.array([[0.0, 0.0], [radius, 0.0], [radius, height], [0.0, height]]), sections, quarter)
