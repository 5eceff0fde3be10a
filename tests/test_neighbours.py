"""Cell-list half pair list vs brute force (degenerate inputs of docs/method/robustness.md included)."""
import numpy as np
import pytest

from mpigran.neighbours import NeighbourGridError, PairFinder, cell_order, find_pairs


def brute(x, n_owned, radius):
    """Set of (i, j), i owned, i < j, |x_i - x_j| < radius (same r^2 arithmetic)."""
    n, dim = x.shape
    out = set()
    for i in range(n_owned):
        d = x[i] - x[i + 1:]
        r2 = np.zeros(len(d))
        for a in range(dim):
            r2 += d[:, a] * d[:, a]
        for j in np.flatnonzero(r2 < radius**2) + i + 1:
            out.add((i, int(j)))
    return out


def check(x, n_owned, radius, pf=None):
    pi, pj = (pf.find(x, n_owned, radius) if pf else find_pairs(x, n_owned, radius))
    assert pi.dtype == np.int32 and pj.dtype == np.int32
    assert np.all(pi < n_owned)            # the owned one first
    assert np.all(pi != pj)
    got = [(min(i, j), max(i, j)) for i, j in zip(pi.tolist(), pj.tolist())]
    assert len(got) == len(set(got)), "a pair is listed twice"
    assert set(got) == brute(x, n_owned, radius)
    return len(got)


@pytest.mark.parametrize("dim", [2, 3])
def test_random_cloud(dim):
    rng = np.random.default_rng(1)
    n = 600 if dim == 2 else 800
    x = rng.uniform(-1.0, 2.0, size=(n, dim))
    pf = PairFinder(dim, pair_capacity=4)     # forces the buffer-growth path
    for n_owned in (n, 400, 1):
        assert check(x, n_owned, 0.3, pf) > 0 or n_owned == 1


@pytest.mark.parametrize("dim", [2, 3])
@pytest.mark.parametrize("frac", [0.5, 1.0])
def test_lattice_on_cell_edges(dim, frac):
    """Spacing radius/2 and radius: many distances exactly on the cutoff and cell faces."""
    radius = 0.25
    k = np.arange(7 if dim == 2 else 5) * (radius * frac)
    x = np.stack(np.meshgrid(*([k] * dim), indexing="ij"), -1).reshape(-1, dim).copy()
    n = len(x)
    check(x, n, radius)
    check(x, n // 2, radius)


@pytest.mark.parametrize("dim", [2, 3])
def test_clustered(dim):
    rng = np.random.default_rng(2)
    x = np.concatenate([rng.normal(0.0, 1e-3, size=(300, dim)),     # one cell
                        rng.uniform(-1, 1, size=(100, dim))])
    x[5] = x[6]                                                     # coincident pair
    npair = check(x, len(x), 0.1)
    assert npair >= 300 * 299 // 2


@pytest.mark.parametrize("dim", [2, 3])
def test_empty_and_single(dim):
    x0 = np.zeros((0, dim))
    pi, pj = find_pairs(x0, 0, 0.1)
    assert len(pi) == 0 and len(pj) == 0
    x1 = np.ones((1, dim))
    pi, _ = find_pairs(x1, 1, 0.1)
    assert len(pi) == 0
    assert cell_order(x0, 0.1).shape == (0,)
    assert cell_order(x1, 0.1).tolist() == [0]


@pytest.mark.parametrize("dim", [2, 3])
def test_all_ghosts_but_one(dim):
    rng = np.random.default_rng(3)
    x = rng.uniform(0, 1, size=(300, dim))
    n = check(x, 1, 0.3)
    assert n > 0
    pi, pj = find_pairs(x, 0, 0.3)      # no owned rows: nothing at all
    assert len(pi) == 0


def test_far_particle_raises_with_row():
    rng = np.random.default_rng(4)
    x = rng.uniform(0, 1, size=(1000, 2))
    x[137] = [1e9, -3.0]
    with pytest.raises(NeighbourGridError) as err:
        find_pairs(x, 500, 0.01)
    assert err.value.row == 137
    assert "137" in str(err.value)
    assert err.value.position.tolist() == [1e9, -3.0]
    # a far particle that still fits the cell budget is handled normally
    x[137] = [50.0, -3.0]
    check(x, 1000, 0.05)


def test_non_finite_position_raises():
    x = np.zeros((10, 3))
    x[4, 1] = np.nan
    with pytest.raises(NeighbourGridError) as err:
        find_pairs(x, 10, 0.1)
    assert err.value.row == 4


@pytest.mark.parametrize("dim", [2, 3])
def test_cell_order_is_sorting_permutation(dim):
    rng = np.random.default_rng(5)
    x = rng.uniform(0, 1, size=(500, dim))
    radius = 0.1
    order = cell_order(x, radius)
    assert sorted(order.tolist()) == list(range(len(x)))
    xs = x[order]
    cell = np.floor((xs - x.min(0)) / (radius * (1 + 1e-9))).astype(int)
    ncell = np.floor((x.max(0) - x.min(0)) / (radius * (1 + 1e-9))).astype(int) + 1
    flat = np.ravel_multi_index(tuple(cell.T), tuple(ncell))
    assert np.all(np.diff(flat) >= 0)
    # pairs are unchanged by the permutation (as sets of particle identities)
    pa = brute(x, len(x), radius)
    pb = {tuple(sorted((int(order[i]), int(order[j])))) for i, j in brute(xs, len(x), radius)}
    assert pa == pb


def test_bad_arguments():
    x = np.zeros((5, 2))
    with pytest.raises(ValueError):
        find_pairs(x, 6, 0.1)
    with pytest.raises(ValueError):
        find_pairs(x, 5, 0.0)
