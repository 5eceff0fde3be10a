"""Wendland C6 kernel (docs/method/kernel_and_operators.md §1): normalisation, derivative, lattice sums."""
import numpy as np
import pytest

from mpigran.kernels import alpha_d, dw_c6, dw_over_r_c6, w_c6


def _w(r, h, dim):
    return np.array([w_c6(float(x), h, dim) for x in r])


@pytest.mark.parametrize("dim", [2, 3])
@pytest.mark.parametrize("h", [0.37, 1.0, 2.5])
def test_normalisation(dim, h):
    # W is a degree-11 polynomial in r on [0, 2h]: 20-point Gauss is exact
    t, wt = np.polynomial.legendre.leggauss(20)
    r = h * (t + 1.0)                      # map [-1, 1] -> [0, 2h]
    shell = 2 * np.pi * r if dim == 2 else 4 * np.pi * r**2
    integral = h * np.sum(wt * shell * _w(r, h, dim))
    assert abs(integral - 1.0) < 1e-10


@pytest.mark.parametrize("dim", [2, 3])
def test_compact_support_and_peak(dim):
    h = 0.8
    assert w_c6(2.0 * h, h, dim) == 0.0
    assert w_c6(2.5 * h, h, dim) == 0.0
    assert dw_c6(2.0 * h, h, dim) == 0.0
    assert w_c6(0.0, h, dim) == pytest.approx(alpha_d(h, dim), rel=1e-15)
    assert dw_c6(0.0, h, dim) == 0.0


@pytest.mark.parametrize("dim", [2, 3])
def test_derivative_vs_finite_difference(dim):
    h = 0.7
    eps = 1e-6 * h
    for r in np.linspace(0.05, 1.95, 25) * h:
        fd = (w_c6(r + eps, h, dim) - w_c6(r - eps, h, dim)) / (2 * eps)
        d = dw_c6(r, h, dim)
        assert d < 0.0
        assert abs(d - fd) <= 1e-7 * abs(alpha_d(h, dim) / h)
        assert dw_over_r_c6(r, h, dim) * r == pytest.approx(d, rel=1e-13)


@pytest.mark.parametrize("dim", [2, 3])
def test_lattice_sum(dim):
    """sum_j V_j W_ij on a square/cubic lattice: close to 1, closer at larger h/dx."""
    dx = 0.01
    k = np.arange(-4, 5)
    g = np.stack(np.meshgrid(*([k] * dim), indexing="ij"), -1).reshape(-1, dim) * dx
    r = np.sqrt((g**2).sum(1))
    errs = []
    for ratio in (1.2, 1.3, 1.5):
        s = np.sum(_w(r, ratio * dx, dim)) * dx**dim
        print(f"dim={dim} h/dx={ratio}: sum_j V_j W_ij = {s:.6f}")
        errs.append(abs(s - 1.0))
    assert max(errs) < 0.035
    assert errs[0] > errs[1] > errs[2]
