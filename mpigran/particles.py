"""Structure-of-arrays particle storage for one rank.

Layout: owned particles occupy rows ``[0, n_owned)``, ghosts (copies of
neighbours' particles or periodic images) rows ``[n_owned, n_total)``.
Every field is a numpy buffer with spare capacity; growth multiplies the
capacity by GROWTH so that appending is amortised O(1) and no step copies
everything (1.25, not 2: at 1M particles every spare row costs ~0.45 kB).

Fields are declared in ``FIELDS`` with their per-particle shape and unit; a
scene allocates only the fields it needs (``Particles(dim, names)``).
Symmetric tensors are stored in Voigt order ``VOIGT = (xx, yy, zz, yz, xz,
xy)`` as 6 components in 2-D and 3-D alike (2-D is plane strain in x-z: the
constitutive code is written once for 3x3 tensors; docs/method.md §1).
"""
from __future__ import annotations

import numpy as np

# Particle kinds (``kind`` field).
GRANULAR = 0   # material particle, momentum solved (or element-test particle)
WALL = 1       # dummy boundary particle with prescribed motion (docs/walls.md)
IMPOSED = 2    # velocity imposed from the job, e.g. element-test buffer layers

GROWTH = 1.25      # capacity factor when rows run out

# Voigt order of symmetric 3x3 tensors: index -> (row, col).
VOIGT = ((0, 0), (1, 1), (2, 2), (1, 2), (0, 2), (0, 1))

# Map from 2-D vector index (x, z) to 3-D tensor index (x=0, y=1, z=2).
AXES_2D = (0, 2)


def _vec(dim):
    return (dim,)


def _mat(dim):
    return (dim, dim)


# name -> (shape-maker(dim), dtype, unit / meaning)
FIELDS = {
    "id":      (lambda d: (), np.int64, "global id, dense 0..N-1 at creation"),
    "kind":    (lambda d: (), np.int8, "GRANULAR / WALL / IMPOSED"),
    "m":       (lambda d: (), np.float64, "kg (per unit depth in 2-D: kg/m)"),
    "x":       (_vec, np.float64, "m  [particle, dim]"),
    "v":       (_vec, np.float64, "m/s  [particle, dim]"),
    "rho":     (lambda d: (), np.float64, "kg/m^3"),
    "sigma_h": (lambda d: (6,), np.float64, "Pa, frictional stress, Voigt, tension +"),
    "sigma":   (lambda d: (6,), np.float64, "Pa, total stress sigma_h + sigma_v, Voigt"),
    "L":       (lambda d: (3, 3), np.float64, "1/s, velocity gradient dv_a/dx_b (3-D embedding)"),
    "drho":    (lambda d: (), np.float64, "kg/m^3/s, continuity rate (eq. 20)"),
    "dv":      (_vec, np.float64, "m/s^2, acceleration (eq. 21)"),
    "dsigma_h": (lambda d: (6,), np.float64, "Pa/s, frictional stress rate (eq. 4)"),
    "x0":      (_vec, np.float64, "m, position at start of step (integrator)"),
    "v0":      (_vec, np.float64, "m/s, velocity at start of step (integrator)"),
    "rho0":    (lambda d: (), np.float64, "kg/m^3, density at start of step"),
    "sigma_h0": (lambda d: (6,), np.float64, "Pa, sigma_h at start of step"),
    "igs":     (lambda d: (6,), np.float64, "intergranular strain delta, Voigt (materials/intergranular.py)"),
    "digs":    (lambda d: (6,), np.float64, "1/s, rate of igs"),
    "igs0":    (lambda d: (6,), np.float64, "igs at start of step"),
    "sdamp":   (lambda d: (6,), np.float64, "Pa, small-strain damping stress, low-passed (materials/intergranular.py)"),
    "dsdamp":  (lambda d: (6,), np.float64, "Pa/s, rate of sdamp"),
    "sdamp0":  (lambda d: (6,), np.float64, "sdamp at start of step"),
    "wall_xi":  (lambda d: (d,), np.float64, "m, a Coulomb wall row's stick displacement (static friction, physics/wall_friction.py)"),
    "dwall_xi": (lambda d: (d,), np.float64, "m/s, rate of wall_xi"),
    "wall_xi0": (lambda d: (d,), np.float64, "wall_xi at start of step"),
    "x_ref":   (_vec, np.float64, "m, reference position (walls: position at t=0)"),
    "n_wall":  (_vec, np.float64, "unit wall normal into the granular side at t = 0 (frictional walls, docs/walls.md §3)"),
    "nfallback": (lambda d: (), np.int8, "1 where renormalisation fell back"),
    "sigma_v": (lambda d: (6,), np.float64, "Pa, collisional stress (diagnostic output)"),
    "grad_sigma_h": (lambda d: (6, d), np.float64, "Pa/m, renormalised gradient of sigma_h [particle, voigt, dim] (physics/stress_diffusion.py)"),
    "sdiff_ok": (lambda d: (), np.int8, "1 where grad_sigma_h exists (stress diffusion)"),
}


class Particles:
    """Per-rank SoA particle store (owned first, then ghosts)."""

    def __init__(self, dim: int, names, capacity: int = 16):
        if dim not in (2, 3):
            raise ValueError(f"dim must be 2 or 3, got {dim}")
        self.dim = dim
        self.n_owned = 0
        self.n_ghost = 0
        self._cap = max(int(capacity), 16)
        self._buf = {}
        self._own = {}           # name -> owned view; with the p.<name> views kept in __dict__,
        self._gho = {}           # cleared by _views_changed() whenever n_owned, n_ghost or a buffer
        self._all = []           # changes (a step asks for the same views ~150 times)
        for name in dict.fromkeys(["id", "kind", "m", "x", *names]):
            self.add_field(name)

    # -- declaration ---------------------------------------------------------
    def add_field(self, name: str):
        if name in self._buf:
            return
        if name not in FIELDS:
            raise KeyError(f"unknown particle field '{name}'")
        shape, dtype, _ = FIELDS[name]
        self._buf[name] = np.zeros((self._cap, *shape(self.dim)), dtype=dtype)
        self._views_changed()

    def _views_changed(self):
        """Forget the cached views (the counts or the buffers changed)."""
        self._own.clear()
        self._gho.clear()
        d = self.__dict__
        for name in self._all:
            d.pop(name, None)
        self._all.clear()

    @property
    def names(self):
        return tuple(self._buf)

    def has(self, name):
        return name in self._buf

    def shape_of(self, name):
        return self._buf[name].shape[1:]

    # -- sizes ---------------------------------------------------------------
    @property
    def n_total(self):
        return self.n_owned + self.n_ghost

    @property
    def capacity(self):
        return self._cap

    def reserve(self, n: int):
        """Make room for n rows in total (keeps the first n_total rows)."""
        if n <= self._cap:
            return
        cap = self._cap
        while cap < n:
            cap = int(cap * GROWTH) + 16
        nt = self.n_total
        for name, b in self._buf.items():
            nb = np.zeros((cap, *b.shape[1:]), dtype=b.dtype)
            nb[:nt] = b[:nt]
            self._buf[name] = nb
        self._cap = cap
        self._views_changed()

    # -- access --------------------------------------------------------------
    def __getattr__(self, name):
        # Views of owned + ghost rows; only for declared fields. Kept in __dict__ until the
        # next change, so later lookups are plain attribute reads.
        d = self.__dict__
        buf = d.get("_buf")
        if buf is not None and name in buf:
            v = d[name] = buf[name][: self.n_owned + self.n_ghost]
            self._all.append(name)
            return v
        raise AttributeError(name)

    def owned(self, name):
        v = self._own.get(name)
        if v is None:
            v = self._own[name] = self._buf[name][: self.n_owned]
        return v

    def ghosts(self, name):
        v = self._gho.get(name)
        if v is None:
            v = self._gho[name] = self._buf[name][self.n_owned: self.n_total]
        return v

    def all(self, name):
        return self._buf[name][: self.n_total]

    def buffer(self, name):
        """Full-capacity buffer (rows beyond n_total are scratch)."""
        return self._buf[name]

    # -- owned-set changes (ghosts are dropped: rebuild them afterwards) ------
    def clear_ghosts(self):
        if self.n_ghost:
            self.n_ghost = 0
            self._views_changed()

    def append_owned(self, data: dict):
        """Append owned particles; ``data`` maps field name -> array [k, ...].

        Fields missing from ``data`` are zero. Ghosts are dropped.
        """
        self.clear_ghosts()
        k = len(data["id"])
        self.reserve(self.n_owned + k)
        s = slice(self.n_owned, self.n_owned + k)
        for name, b in self._buf.items():
            if name in data:
                b[s] = data[name]
            else:
                b[s] = 0
        self.n_owned += k
        self._views_changed()

    def take_owned(self, idx):
        """Return a dict of copies of owned rows ``idx`` for every field."""
        return {name: b[idx].copy() for name, b in self._buf.items()}

    def keep_owned(self, mask):
        """Keep owned rows where mask is True (order preserved); drop ghosts."""
        self.clear_ghosts()
        keep = np.flatnonzero(mask)
        k = len(keep)
        if k == self.n_owned:          # nothing leaves (most steps): no field copies
            return
        for b in self._buf.values():
            b[:k] = b[keep]
        self.n_owned = k
        self._views_changed()

    def permute_owned(self, order):
        """Reorder owned rows (e.g. by cell, for locality); drops ghosts."""
        self.clear_ghosts()
        for b in self._buf.values():
            b[: self.n_owned] = b[order]

    # -- ghosts ----------------------------------------------------------------
    def set_ghost_count(self, k: int):
        self.reserve(self.n_owned + k)
        if k != self.n_ghost:
            self.n_ghost = k
            self._views_changed()

    def __repr__(self):
        return (f"Particles(dim={self.dim}, owned={self.n_owned}, "
                f"ghosts={self.n_ghost}, fields={list(self._buf)})")
