#!/usr/bin/env python
"""Write a flat-bottomed cylindrical silo with a central orifice as one closed STL (docs/geometry.md).

    .venv/bin/python scripts/make_silo_mesh.py --radius 0.03 --wall 0.008 --height 0.06 \
        --orifice 0.012 --floor 0.008 --sections 48 --out jobs/geometry/silo3d_D12mm.stl \
        [--fill-out jobs/geometry/silo3d_D12mm_fill.stl [--fill-height H]]

The solid is the L-shaped (r, z) profile (a floor ring from the orifice's
radius to the outer radius, the wall up to ``height``) revolved about z with
``sections`` facets per turn (trimesh.creation.revolve; ``--quarter``: only x, y >= 0, the cut
faces capped, for a run between two symmetry planes): centred on x = y = 0, the floor's
top face at z = 0, the floor from z = -floor to 0. Lengths in metres.
``--fill-out`` also writes the inside (r < radius, 0 < z < fill height, default
the wall's height) with the same facets, for a [[fill]] region; a lower fill
is that region less a box above it. The script refuses to write a mesh that is
not a closed volume.
"""
import argparse
import os
import sys

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--radius", type=float, required=True, help="inner radius of the wall, m")
    ap.add_argument("--wall", type=float, required=True, help="wall thickness, m")
    ap.add_argument("--height", type=float, required=True, help="wall height above the floor's top, m")
    ap.add_argument("--orifice", type=float, required=True, help="orifice diameter D, m")
    ap.add_argument("--floor", type=float, required=True, help="floor thickness, m")
    ap.add_argument("--sections", type=int, default=48, help="facets around the axis (default 48)")
    ap.add_argument("--out", required=True, help="STL file to write")
    ap.add_argument("--fill-out", help="also write the inside as a closed STL")
    ap.add_argument("--fill-height", type=float, help="height of the inside mesh, m (default --height)")
    ap.add_argument("--quarter", action="store_true",
                    help="only the x >= 0, y >= 0 quarter (for a run between two symmetry planes), cut faces capped")
    a = ap.parse_args(argv)
    sys.path.insert(0, ROOT)
    from mpigran.geometry.mesh import mesh_defects
    from mpigran.geometry.silo import interior_mesh, silo_mesh

    if a.sections < 3:
        ap.error("--sections must be at least 3")
    try:
        meshes = [(a.out, silo_mesh(a.radius, a.wall, a.height, a.orifice, a.floor, a.sections,
                                       a.quarter))]
    except ValueError as e:
        ap.error(str(e))
    if a.fill_out:
        h = a.height if a.fill_height is None else a.fill_height
        if not h > 0.0:
            ap.error("--fill-height must be positive")
        meshes.append((a.fill_out, interior_mesh(a.radius, h, a.sections, a.quarter)))
    for path, mesh in meshes:
        why = mesh_defects(mesh)
        if why:
            sys.exit(f"{path}: {why}")
        os.makedirs(os.path.dirname(os.path.abspath(path)), exist_ok=True)
        mesh.export(path)
        print(f"{path}: {len(mesh.faces)} triangles, volume {mesh.volume:.6e} m^3, "
              f"bounds {mesh.bounds[0].round(6).tolist()} .. {mesh.bounds[1].round(6).tolist()} m")


if __name__ == "__main__":
    main()
