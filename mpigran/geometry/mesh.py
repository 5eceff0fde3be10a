"""A closed triangle mesh (trimesh) as a 3-D ``Shape``: the checks that refuse an open or
inside-out mesh (``mesh_defects``), and the ray queries the lattice fill and the checks ask
(conventions: ``shapes.py``).
"""
from __future__ import annotations

import numpy as np

from .shapes import GOLDEN, GeometryError, Shape, fail, union_intervals, unit_rows


def mesh_defects(mesh):
    """What keeps a trimesh from being a closed solid, in words ('' if nothing)."""
    import trimesh
    if len(mesh.faces) == 0:
        return "mesh holds no triangles"
    if not mesh.is_watertight:
        once = len(trimesh.grouping.group_rows(mesh.edges_sorted, require_count=1))
        counts = np.unique(trimesh.grouping.hashable_rows(mesh.edges_sorted), return_counts=True)[1]
        many = int(np.sum(counts > 2))
        what = [f"{once} open edges"] if once else []
        what += [f"{many} edges shared by more than 2 faces"] if many else []
        return f"mesh is not watertight ({', '.join(what) or 'edges not paired'})"
    if not mesh.is_winding_consistent:
        return "mesh has inconsistent winding (neighbouring faces disagree on which side is out)"
    vol = float(mesh.volume)
    if not np.isfinite(vol) or vol == 0.0:
        return "mesh encloses no volume"
    if vol < 0.0:
        return f"mesh is inside out (signed volume {vol:.3e} m^3 < 0: its normals point in; flip the faces)"
    if not mesh.is_volume:
        return "mesh is not a volume (trimesh is_volume is false)"
    return ""


class Mesh(Shape):
    """A closed, consistently wound triangle mesh (trimesh.Trimesh) in 3-D."""

    def __init__(self, mesh, name="mesh", where=""):
        why = mesh_defects(mesh)
        if why:
            fail(where, f"{name}: {why}")
        self.mesh = mesh
        self.dim = 3
        self.name = name
        self._near = None                                   # (centre [3], scale) of the proximity copy

    def bounds(self):
        b = np.asarray(self.mesh.bounds, dtype=np.float64)
        return b[0].copy(), b[1].copy()

    def measure(self):
        return float(self.mesh.volume)

    def contains(self, points):
        return np.asarray(self.mesh.contains(np.asarray(points, dtype=np.float64)), dtype=bool)

    def inside(self, points):
        """[k] bool: in the solid by the vertical-ray test of the lattice fill (one ray per distinct (x, y)).

        Much faster than trimesh's contains for lattice points, which share columns;
        a point on a horizontal face is inside on the face's lower side only ([z0, z1)).
        """
        p = np.asarray(points, dtype=np.float64).reshape(-1, 3)
        xy, inv = np.unique(p[:, :2], axis=0, return_inverse=True)
        inv = inv.reshape(-1)
        col, z0, z1 = self.column_intervals(xy, 1e-9 * self._extent())   # sorted by column, then z
        first = np.searchsorted(col, inv, side="left")      # [k] first interval of each point's column
        end = np.searchsorted(col, inv, side="right")
        out = np.zeros(len(p), dtype=bool)
        for m in range(int((end - first).max()) if len(p) else 0):
            j = first + m
            ok = j < end
            jj = np.where(ok, j, 0)
            out |= ok & (z0[jj] <= p[:, 2]) & (p[:, 2] < z1[jj])
        return out

    def ray_intervals(self, origins, direction):
        """Inside stretches along rays from ``origins`` [r, 3] (outside the mesh) along unit ``direction`` [3].

        Returns (ray [m], t0 [m], t1 [m]) and bad [r] (rays whose crossings did not
        balance: a hit lost on an edge). Each hit enters (face normal against the
        ray) or leaves; hits on one ray closer than 1e-9 x the mesh size are one
        crossing of their net sign (two faces sharing the edge the ray went
        through); inside is where the running count of crossings is positive.
        """
        from trimesh.ray.ray_triangle import ray_triangle_id
        o = np.asarray(origins, dtype=np.float64)
        r = len(o)
        dirs = np.broadcast_to(np.asarray(direction, dtype=np.float64), o.shape)
        # every hit, duplicates on shared edges included (mesh.ray.intersects_location keeps one of
        # them, which unbalances a ray through a silhouette edge); the same numpy engine on every rank
        tri, ray, loc = ray_triangle_id(self.mesh.triangles, o, dirs, triangles_normal=self.mesh.face_normals,
                                        tree=self.mesh.triangles_tree, multiple_hits=True)
        loc = np.asarray(loc, dtype=np.float64).reshape(-1, 3)   # [h, 3] (a flat empty array when no hit)
        ray, tri = np.asarray(ray, dtype=np.int64), np.asarray(tri, dtype=np.int64)
        s = self.mesh.face_normals[tri] @ np.asarray(direction, dtype=np.float64)   # [h] < 0: entering
        keep = np.abs(s) > 1e-12                            # a face along the ray is no crossing
        ray, s = ray[keep].astype(np.int64), s[keep]
        t = np.einsum("ij,ij->i", loc[keep] - o[ray], dirs[ray])
        step = np.where(s < 0.0, 1, -1)                     # [h] +1 in, -1 out
        order = np.lexsort((-step, t, ray))
        ray, t, step = ray[order], t[order], step[order]
        tol = 1e-9 * self._extent()
        new = np.ones(len(t), dtype=bool)                   # first hit of a crossing
        new[1:] = (ray[1:] != ray[:-1]) | (t[1:] - t[:-1] > tol)
        first = np.flatnonzero(new)
        ray, t = ray[first], t[first]
        net = np.add.reduceat(step, first) if len(first) else step[:0]
        step = np.sign(net)
        wind = np.cumsum(step)                              # rays are consecutive and should each sum to 0
        start = np.ones(len(ray), dtype=bool)
        start[1:] = ray[1:] != ray[:-1]
        base = np.maximum.accumulate(np.where(start, np.arange(len(ray)), 0))
        before = np.where(base > 0, wind[base - 1], 0) if len(ray) else wind
        w = wind - before                                    # [h] crossings count after hit h on its ray
        bad = np.zeros(r, dtype=bool)
        last = np.ones(len(ray), dtype=bool)
        last[:-1] = ray[1:] != ray[:-1]
        bad[ray[last & (w != 0)]] = True
        bad[ray[w < 0]] = True
        # stretches between consecutive hits of one ray where the count is positive
        inside = (w > 0) & ~last
        i = np.flatnonzero(inside)
        ok = ~bad[ray[i]]
        i = i[ok]
        return ray[i], t[i], t[i + 1], bad

    def column_intervals(self, cols, snap):
        c = np.asarray(cols, dtype=np.float64)
        lo, hi = self.bounds()
        pad = 0.01 * self._extent() + 1e-6
        o = np.empty((len(c), 3))
        o[:, 2] = lo[2] - pad
        off = 2.0 * snap * np.array([1.0, 1.0 + GOLDEN])    # right limit, off every lattice diagonal
        out = [], [], []
        todo = np.arange(len(c))
        for attempt in range(4):                            # an unbalanced ray is cast again a little aside
            o_try = o[todo]
            o_try[:, :2] = c[todo] + off * (1.0 + 0.37 * attempt)
            ray, t0, t1, bad = self.ray_intervals(o_try, np.array([0.0, 0.0, 1.0]))
            for lst, v in zip(out, (todo[ray], o_try[ray, 2] + t0, o_try[ray, 2] + t1)):
                lst.append(v)
            todo = todo[bad]
            if len(todo) == 0:
                break
        else:
            raise GeometryError(f"{self.name}: ray test failed in the columns at (x, y) = "
                                f"{c[todo[:3]].tolist()} (a mesh defect the watertight checks missed?)")
        col, z0, z1 = (np.concatenate(v) for v in out)
        order = np.lexsort((z0, col))
        return col[order].astype(np.int64), z0[order], z1[order]

    def line_intervals(self, p0, p1):
        p0, p1 = np.asarray(p0, dtype=np.float64), np.asarray(p1, dtype=np.float64)
        L = float(np.linalg.norm(p1 - p0))
        if L == 0.0:
            return np.array([[0.0, 1.0]]) if self.contains(p0[None])[0] else np.empty((0, 2))
        u = (p1 - p0) / L
        lo, hi = self.bounds()
        back = float(np.linalg.norm(hi - lo)) + float(np.linalg.norm(p0 - 0.5 * (lo + hi))) + 1.0
        start = p0 - back * u                                # outside the mesh: the count starts at 0
        ray, t0, t1, bad = self.ray_intervals(start[None], u)
        if bad[0]:
            raise GeometryError(f"{self.name}: ray test failed along the line {p0.tolist()} -> {p1.tolist()}")
        t = np.clip(np.stack([t0 - back, t1 - back], axis=1) / L, 0.0, 1.0)
        return union_intervals(t)

    def eroded(self, d):
        raise GeometryError(f"{self.name}: a shell (wall thickness) of a mesh is not available: "
                            f"give the wall as a closed solid mesh of its own thickness")

    def nearest(self, points):
        import trimesh
        p = np.asarray(points, dtype=np.float64)            # [k, 3]
        if self._near is None:
            # trimesh.proximity.closest_point breaks near-ties between faces with an absolute
            # tolerance on squared distances (1e-8 m^2): at millimetre scale it then picks a
            # neighbouring face's point up to ~0.1 mm off. Query a copy of size ~1000 instead.
            lo, hi = self.bounds()
            self._near = (0.5 * (lo + hi), 1000.0 / self._extent())
            self._near_mesh = trimesh.Trimesh((self.mesh.vertices - self._near[0]) * self._near[1],
                                              self.mesh.faces, process=False)
        c, s = self._near
        q, dist, tri = trimesh.proximity.closest_point(self._near_mesh, (p - c) * s)
        q, dist = q / s + c, dist / s
        inside = self.inside(p)
        d = np.where(inside[:, None], q - p, p - q)
        on = dist <= 1e-12 * self._extent()
        return q, unit_rows(np.where(on[:, None], 0.0, d), self._near_mesh.face_normals[tri])
