"""Jaumann-rate linear elasticity (verification material)."""
import numpy as np
import pytest

from mpigran.materials.elastic import elastic_rates, p_wave_speed

VO = np.array([[0, 5, 4], [5, 1, 3], [4, 3, 2]])
VR = [0, 1, 2, 1, 0, 0]
VC = [0, 1, 2, 2, 2, 1]


def full(s):
    return s[..., VO]


def voigt(T):
    return T[..., VR, VC]


def rate(sig, L, K, G):
    out = np.empty_like(sig)
    elastic_rates(sig, L, K, G, out)
    return out


def test_rigid_rotation_keeps_invariants():
    rng = np.random.default_rng(20)
    n = 50
    T = rng.normal(size=(n, 3, 3)) * 1e3
    sig = voigt(T + T.transpose(0, 2, 1))
    Om = rng.normal(size=(n, 3, 3))
    L = Om - Om.transpose(0, 2, 1)               # pure spin
    K, G = 5.0e6, 3.0e6
    ds = full(rate(sig, L, K, G))
    S = full(sig)
    # instantaneous: d tr = 0, d (S:S) = 0, d det = det tr(S^-1 dS) = 0
    scale = np.abs(S).max() * np.abs(L).max()
    assert np.abs(np.trace(ds, axis1=1, axis2=2)).max() < 1e-12 * scale
    assert np.abs(np.einsum("nab,nab->n", S, ds)).max() < 1e-12 * scale * np.abs(S).max()
    cof = np.linalg.det(S)[:, None, None] * np.linalg.inv(S).transpose(0, 2, 1)
    assert np.abs(np.einsum("nab,nab->n", cof, ds)).max() < 1e-11 * scale * np.abs(S).max() ** 2
    # finite rotation: RK4 over a quarter turn about z reproduces R S R^T
    w = 2.0
    Lz = np.zeros((1, 3, 3))
    Lz[0, 0, 1], Lz[0, 1, 0] = -w, w            # v = w e_z x x
    s = sig[:1].copy()
    t_end = 0.25 * np.pi / w * 2
    nstep = 400
    dt = t_end / nstep
    for _ in range(nstep):
        k1 = rate(s, Lz, K, G)
        k2 = rate(s + 0.5 * dt * k1, Lz, K, G)
        k3 = rate(s + 0.5 * dt * k2, Lz, K, G)
        k4 = rate(s + dt * k3, Lz, K, G)
        s = s + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    c, sn = np.cos(w * t_end), np.sin(w * t_end)
    R = np.array([[c, -sn, 0], [sn, c, 0], [0, 0, 1]])
    expect = R @ full(sig[0]) @ R.T
    assert np.abs(full(s[0]) - expect).max() < 1e-8 * np.abs(expect).max()
    assert np.abs(np.linalg.eigvalsh(full(s[0])) - np.linalg.eigvalsh(full(sig[0]))).max() \
        < 1e-8 * np.abs(expect).max()


@pytest.mark.parametrize("axis", [0, 1, 2])
def test_uniaxial_strain_gives_p_wave_modulus(axis):
    K, G = 4e6, 1.5e6
    eps = 0.3
    L = np.zeros((1, 3, 3))
    L[0, axis, axis] = eps
    ds = full(rate(np.zeros((1, 6)), L, K, G))[0]
    Mmod = K + 4 * G / 3
    assert ds[axis, axis] == pytest.approx(Mmod * eps, rel=1e-14)
    others = [a for a in range(3) if a != axis]
    for a in others:
        assert ds[a, a] == pytest.approx((K - 2 * G / 3) * eps, rel=1e-14)
    assert np.all(ds[~np.eye(3, dtype=bool)] == 0.0)
    rho = 1600.0
    assert p_wave_speed(K, G, rho) == pytest.approx(np.sqrt(Mmod / rho), rel=1e-15)


def test_simple_shear_rate():
    """v_x = g z: dsig_xz = G g from zero stress, trace unchanged."""
    K, G, g = 4e6, 1.5e6, 0.2
    L = np.zeros((1, 3, 3))
    L[0, 0, 2] = g
    ds = rate(np.zeros((1, 6)), L, K, G)[0]
    assert ds[4] == pytest.approx(G * g, rel=1e-14)
    assert np.all(ds[[0, 1, 2, 3, 5]] == 0.0)
