"""The stress diffusion (physics/stress_diffusion.py): zero for a linear stress field, also at a
free surface and beside a wall, and it damps a 2 dx pattern between rows."""
import numpy as np
import pytest

from mpigran.kernels import kernel_constants
from mpigran.neighbours import find_pairs
from mpigran.particles import GRANULAR, WALL
from mpigran.physics.stress_diffusion import _diffuse, sigma_gradient

DX = 0.004
H = 2.0 * DX
RHO = 585.0


def _block(dim, n=(12, 6, 10), walls=2, jitter=0.1, seed=3):
    """A granular block on a floor of `walls` wall rows (z < 0), free on every other side."""
    rng = np.random.default_rng(seed)
    axes = [np.arange(k) * DX + 0.5 * DX for k in (n if dim == 3 else (n[0], n[2]))]
    axes[-1] = np.arange(-walls, axes[-1].size) * DX + 0.5 * DX
    x = np.stack(np.meshgrid(*axes, indexing="ij"), -1).reshape(-1, dim)
    kind = np.where(x[:, -1] < 0.0, WALL, GRANULAR).astype(np.int8)
    g = kind == GRANULAR
    x[g] += rng.uniform(-jitter, jitter, (g.sum(), dim)) * DX
    m = np.full(len(x), RHO * DX ** dim)
    rho = np.full(len(x), RHO) * (1.0 + 0.01 * rng.uniform(-1, 1, len(x)))
    return x, m, rho, kind


def _rate(x, m, rho, kind, s, coef=1.0, corrected=True):
    n, dim = x.shape
    pi, pj = find_pairs(x, n, 2.0 * H)
    inv_h, fac = kernel_constants(H, dim)
    grad = np.zeros((n, 6, dim))
    ok = np.zeros(n, dtype=np.int8)
    sigma_gradient(pi, pj, x, m, rho, kind, s, n, inv_h, fac, grad, ok)
    if not corrected:
        grad[:] = 0.0
    ds = np.zeros((n, 6))
    _diffuse(pi, pj, x, m, rho, kind, s, grad, ok, n, coef, inv_h, fac, ds)
    return ds, ok, grad


@pytest.mark.parametrize("dim", [2, 3])
def test_linear_stress_gets_no_rate(dim):
    x, m, rho, kind = _block(dim)
    rng = np.random.default_rng(7)
    a = rng.normal(size=6) * 1e3
    b = rng.normal(size=(6, dim)) * 1e4        # Pa/m: a general linear field, every component
    s = a + x @ b.T
    s[kind == WALL] = -7e5                      # a wall's dummy stress is not material: no flux
    ds, ok, grad = _rate(x, m, rho, kind, s)
    g = kind == GRANULAR
    # corners of the block (a quarter of the support) have a near-singular A_g: no gradient there
    assert ok[g].mean() > 0.85
    o = g & (ok == 1)
    assert np.allclose(grad[o], b[None], rtol=0, atol=1e-9 * np.abs(b).max())   # exact gradient
    scale = np.abs(b).max() * DX / (DX * DX)   # a flux the size of the field's change over dx, per m^2
    assert np.abs(ds[g]).max() <= 1e-9 * scale, np.abs(ds[g]).max() / scale
    # the same pairs without the gradient correction: a linear field diffuses at the surfaces
    ds0, _, _ = _rate(x, m, rho, kind, s, corrected=False)
    assert np.abs(ds0[g]).max() > 1e-2 * scale


def test_row_pattern_is_damped():
    """sigma_zz alternating between rows (the deposit's pattern, docs/rest_state.md §3) on top of a
    linear overburden: the rate is against the pattern in the interior, at a rate of order 1/h^2."""
    x, m, rho, kind = _block(2, n=(14, 1, 12), jitter=0.0)
    g = kind == GRANULAR
    row = np.rint(x[:, 1] / DX - 0.5).astype(int)
    pattern = np.where(row % 2 == 0, 1.0, -1.0) * 100.0
    s = np.zeros((len(x), 6))
    s[:, 2] = -RHO * 9.81 * (12 * DX - x[:, 1]) + pattern
    ds, ok, _ = _rate(x, m, rho, kind, s)
    inner = g & (x[:, 0] > 3 * DX) & (x[:, 0] < 11 * DX) & (x[:, 1] > 3 * DX) & (x[:, 1] < 9 * DX)
    assert inner.sum() > 20
    rate = ds[inner, 2] / pattern[inner]        # per unit coef: m^-2
    assert (rate < 0).all()
    assert 1.0 / H ** 2 < -rate.mean() < 100.0 / H ** 2
