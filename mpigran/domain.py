"""The simulation box: bounds and periodicity per axis (no MPI here).

``lo``/``hi`` bound the region particles may occupy; along a periodic axis
positions wrap into [lo, hi) and the faces are a neighbour relation handled
by the halo exchange (design property 3, docs/parallel.md).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numba import njit


@njit(cache=True, fastmath=False)
def wrap_periodic(x, lo, hi, periodic):
    """Wrap x [n, dim] in place into [lo, hi) along the ``periodic`` [dim] axes:
    x - floor((x - lo) / L) L, then - L where round-off left x == hi."""
    for a in range(x.shape[1]):
        if periodic[a]:
            L = hi[a] - lo[a]
            for i in range(x.shape[0]):
                v = x[i, a]
                v = v - np.floor((v - lo[a]) / L) * L
                if v >= hi[a]:
                    v -= L
                x[i, a] = v


@dataclass(frozen=True)
class Domain:
    lo: np.ndarray          # [dim] m
    hi: np.ndarray          # [dim] m
    periodic: tuple         # [dim] bool

    def __post_init__(self):
        object.__setattr__(self, "lo", np.asarray(self.lo, dtype=np.float64))
        object.__setattr__(self, "hi", np.asarray(self.hi, dtype=np.float64))
        object.__setattr__(self, "periodic", tuple(bool(b) for b in self.periodic))
        if not (self.lo.shape == self.hi.shape == (len(self.periodic),)):
            raise ValueError("Domain: lo, hi, periodic must have one entry per axis")
        if np.any(self.hi <= self.lo):
            raise ValueError(f"Domain: hi {self.hi} must exceed lo {self.lo}")

    @property
    def dim(self):
        return len(self.periodic)

    @property
    def length(self):
        return self.hi - self.lo

    def wrap(self, x):
        """Wrap positions x [n, dim] into [lo, hi) along periodic axes, in place."""
        if any(self.periodic):
            wrap_periodic(x, self.lo, self.hi, np.array(self.periodic))
        return x

    def to_dict(self):
        return {"lo": self.lo.tolist(), "hi": self.hi.tolist(), "periodic": list(self.periodic)}

    @classmethod
    def from_dict(cls, d):
        return cls(np.array(d["lo"]), np.array(d["hi"]), tuple(d["periodic"]))
