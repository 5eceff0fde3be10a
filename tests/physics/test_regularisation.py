"""First-order MLS stress filter (docs/method/stabilisers.md §2): linear exactness, zig-zag damping, skips."""
import numpy as np
import pytest

from mpigran.kernels import w_c6
from mpigran.neighbours import find_pairs
from mpigran.particles import GRANULAR, IMPOSED, WALL
from mpigran.physics.pairs import pair_kernel
from mpigran.physics.regularisation import MlsScratch, mls_filter

DX = 0.01
H = 1.3 * DX
RHO = 1500.0


def lattice(dim, nside):
    k = np.arange(nside) * DX
    return np.stack(np.meshgrid(*([k] * dim), indexing="ij"), -1).reshape(-1, dim).copy()


def setup(x, n_owned=None, kind=None, rng=None):
    n, dim = x.shape
    n_owned = n if n_owned is None else n_owned
    m = np.full(n, RHO * DX**dim)
    rho = np.full(n, RHO)
    if rng is not None:          # non-uniform volumes: exactness must not depend on them
        rho *= rng.uniform(0.9, 1.1, n)
    kind = np.zeros(n, np.int8) if kind is None else kind
    pi, pj = find_pairs(x, n_owned, 2 * H)
    w, _ = pair_kernel(x, pi, pj, H, dim)
    return dict(pi=pi, pj=pj, w=w, x=x, m=m, rho=rho, kind=kind, n_owned=n_owned)


def run(s, sigma, **kw):
    kw = {"cond_max": 1.0e4, "weight": "sph", **kw}     # the filter's own settings unless given
    return mls_filter(s["pi"], s["pj"], s["w"], s["x"], s["m"], s["rho"], s["kind"],
                      sigma, s["n_owned"], H, **kw)


def linear_field(x, rng):
    a = rng.normal(size=6) * 1e3                       # Pa
    B = rng.normal(size=(6, x.shape[1])) * 1e3 / DX    # Pa/m
    return a + x @ B.T


@pytest.mark.parametrize("weight", ["sph", "hat"])
@pytest.mark.parametrize("dim,nside,jitter", [(2, 10, 0.0), (2, 10, 0.15), (3, 6, 0.1)])
def test_linear_field_exact_everywhere(dim, nside, jitter, weight):
    rng = np.random.default_rng(dim + nside)
    x = lattice(dim, nside) + rng.uniform(-jitter, jitter, (nside**dim, dim)) * DX
    s = setup(x, rng=rng)
    sig = linear_field(x, rng)
    exact = sig.copy()
    n_skip = run(s, sig, weight=weight)
    assert n_skip == 0                                   # corners and faces filtered too
    assert np.abs(sig - exact).max() <= 1e-10 * np.abs(exact).max()


def test_shepard_is_not_linear_exact_at_surface():
    """The zeroth-order average (never used, stabilisers.md §2) fails where MLS is exact."""
    rng = np.random.default_rng(1)
    x = lattice(2, 10)
    s = setup(x)
    sig = linear_field(x, rng)
    exact = sig.copy()
    n = len(x)
    V = s["m"] / s["rho"]
    num = (V * w_c6(0.0, H, 2))[:, None] * sig           # self terms
    den = V * w_c6(0.0, H, 2)
    for i, j, wk in zip(s["pi"], s["pj"], s["w"]):
        num[i] += V[j] * wk * sig[j]
        den[i] += V[j] * wk
        num[j] += V[i] * wk * sig[i]
        den[j] += V[i] * wk
    shepard = num / den[:, None]
    scale = np.abs(exact).max()
    corner = np.flatnonzero(np.all(x == 0.0, axis=1))[0]
    assert np.abs(shepard[corner] - exact[corner]).max() > 1e-3 * scale
    run(s, sig)
    assert np.abs(sig[corner] - exact[corner]).max() <= 1e-10 * scale
    assert n == len(sig)


def lattice_response(dim, mode, weight):
    """Nyquist response of one filter pass at a bulk lattice particle, computed
    directly from the weight function (MLS = Shepard there by symmetry)."""
    R = 3
    g = lattice(dim, 2 * R + 1) / DX - R
    r = np.sqrt((g**2).sum(1)) * DX
    if weight == "sph":
        wt = np.array([w_c6(rr, H, dim) for rr in r])
    else:
        wt = np.maximum(0.0, 1.0 - r / (2 * H))
    sign = (-1.0) ** (g[:, -1] if mode == "layer" else g.sum(1))
    return (wt * sign).sum() / wt.sum()


@pytest.mark.parametrize("weight", ["sph", "hat"])
@pytest.mark.parametrize("mode", ["layer", "checker"])
@pytest.mark.parametrize("dim,nside", [(2, 12), (3, 8)])
def test_zigzag_damping(dim, nside, mode, weight):
    x = lattice(dim, nside)
    s = setup(x)
    k = np.rint(x / DX).astype(int)
    amp = 50.0
    sign = (-1.0) ** (k[:, -1] if mode == "layer" else k.sum(1))
    sig = np.zeros((len(x), 6))
    sig[:, 2] = -1000.0 + amp * sign                      # sigma_zz zig-zag on a mean
    assert run(s, sig, weight=weight) == 0
    bulk = np.all((k >= 3) & (k <= nside - 4), axis=1)
    assert bulk.sum() > 0
    resp = (sig[bulk, 2] + 1000.0) / (amp * sign[bulk])   # remaining fraction per particle
    np.testing.assert_allclose(resp, lattice_response(dim, mode, weight), rtol=0, atol=1e-9)
    if weight == "hat":
        assert np.abs(resp).max() < 0.1                   # > 90 % removed in one pass
    else:
        # C6 at h = 1.3 dx is too peaked: measured 0.45 (2-D layer) ... 0.07 (3-D checker)
        assert np.abs(resp).max() < 0.5


def test_too_few_neighbours_and_singular_are_skipped():
    # a 2-D line (all z equal: M_i singular), two isolated particles far apart,
    # and a regular 6x6 block that must be filtered
    line = np.column_stack([np.arange(8) * DX, np.full(8, 1.0)])
    lone = np.array([[5.0, 5.0], [5.0 + DX, 5.0]])
    block = lattice(2, 6)
    x = np.vstack([block, line, lone])
    s = setup(x)
    rng = np.random.default_rng(3)
    sig = linear_field(x, rng)
    before = sig.copy()
    sc = MlsScratch()
    n_skip = run(s, sig, scratch=sc)
    nb = len(block)
    assert n_skip == len(line) + len(lone)
    np.testing.assert_array_equal(sig[nb:], before[nb:])  # skipped rows unchanged
    assert np.abs(sig[:nb] - before[:nb]).max() <= 1e-10 * np.abs(before).max()
    # the cond threshold is a real argument: an absurdly strict one skips everything
    sig = before.copy()
    assert run(s, sig, cond_max=1.0 + 1e-12, scratch=sc) == len(x)
    np.testing.assert_array_equal(sig, before)


def test_walls_ignored_and_unchanged_ghosts_consistent():
    rng = np.random.default_rng(4)
    x = lattice(2, 10)
    n = len(x)
    kind = np.full(n, GRANULAR, np.int8)
    kind[x[:, 1] < 0.5 * DX] = WALL                 # bottom row: walls
    kind[x[:, 0] < 0.5 * DX] = IMPOSED              # left column: imposed
    sig = linear_field(x, rng)
    exact = sig.copy()
    sig[kind != GRANULAR] = 1e9                     # garbage that must not leak in
    garbage = sig.copy()
    full = setup(x, kind=kind)
    s1 = sig.copy()
    run(full, s1)
    g = kind == GRANULAR
    np.testing.assert_array_equal(s1[~g], garbage[~g])
    assert np.abs(s1[g] - exact[g]).max() <= 1e-10 * np.abs(exact).max()
    # the same rows split into owned + ghosts give the same owned result
    n_owned = 60
    half = setup(x, n_owned=n_owned, kind=kind)
    s2 = sig.copy()
    run(half, s2)
    np.testing.assert_allclose(s2[:n_owned], s1[:n_owned], rtol=0, atol=1e-9)
    np.testing.assert_array_equal(s2[n_owned:], garbage[n_owned:])   # ghosts untouched
