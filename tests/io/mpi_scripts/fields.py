"""Deterministic particle fields as functions of the global id (shared by MPI scripts and tests)."""
import numpy as np


def make_fields(ids, dim, t=0.0):
    """Fields of the particles ``ids`` [n] at time t; every value encodes its id."""
    i = np.asarray(ids, dtype=np.float64)  # [n]
    x = np.stack([i * 1e-3 + k + t for k in range(dim)], axis=1)  # [n, dim]
    v = np.stack([np.sin(i + k) + t for k in range(dim)], axis=1)  # [n, dim]
    sig = -np.stack([i + 0.1 * k + t for k in range(6)], axis=1)  # [n, 6] Voigt
    return {"x": x, "v": v, "rho": 1500.0 + i + t, "e": 0.8 + 1e-6 * i,
            "p": -sig[:, :3].mean(axis=1), "sigma": sig,
            "kind": (np.asarray(ids) % 3).astype(np.int8)}


def owned_ids(n, rank, size, seed=7):
    """A scattered (non-contiguous) ownership: random permutation split in blocks."""
    perm = np.random.default_rng(seed).permutation(n)
    return perm[n * rank // size: n * (rank + 1) // size].astype(np.int64)
