import numpy as np
import pytest

from mpigran.materials import params as P
from mpigran.materials.hypoplastic import (apply_rankine_cutoff, apply_tension_cutoff, density_function,
                                           hypoplastic_rate, hypoplastic_rates)
from mpigran.materials.voigt import from_33_array, to_33_array

MAT = P.material_from_preset("table1", e0=0.8)
PRM = P.pack(MAT)


def _reference_rate(t, l, e, m):
    """Independent numpy transcription of paper eqs. 3-7 (docs/method/constitutive_model.md §2-3)."""
    d, w = 0.5 * (l + l.T), 0.5 * (l - l.T)
    tr = np.trace(t)
    s = abs(tr)
    a = m["q1"] + m["q2"] * np.exp(m["q3"] * s)
    ecrt = max(m["p1"] + m["p2"] * np.exp(m["p3"] * s), m["e_min"] + m["eps_crt"])
    ie = (a - 1.0) * (ecrt - e) / (ecrt - m["e_min"]) + 1.0
    ts = t - tr / 3.0 * np.eye(3)
    tj = (m["c1"] * tr * d + m["c2"] * np.trace(t @ d) * t / tr
          + (m["c3"] * t @ t / tr + m["c4"] * ts @ ts / tr) * np.linalg.norm(d) * ie)
    return tj + w @ t - t @ w


def _random_state(rng, p=1e5):
    a = rng.normal(size=(3, 3))
    return -(p * np.eye(3) + 0.2 * p * (a @ a.T) / 3.0)


def test_rate_matches_independent_formula():
    rng = np.random.default_rng(3)
    out = np.empty((3, 3))
    for _ in range(20):
        t, l, e = _random_state(rng), rng.normal(size=(3, 3)), rng.uniform(0.6, 0.95)
        hypoplastic_rate(t, l, e, PRM, out)
        ref = _reference_rate(t, l, e, MAT)
        assert np.allclose(out, ref, rtol=1e-12, atol=1e-9 * np.abs(ref).max())


def test_array_kernel_equals_point_kernel():
    rng = np.random.default_rng(4)
    t = np.array([_random_state(rng) for _ in range(7)])
    l = rng.normal(size=(7, 3, 3))
    e = rng.uniform(0.6, 0.9, 7)
    dsig = np.empty((7, 6))
    hypoplastic_rates(from_33_array(t), l, e, PRM, dsig)
    out = np.empty((3, 3))
    for k in range(7):
        hypoplastic_rate(t[k], l[k], e[k], PRM, out)
        assert np.allclose(dsig[k], from_33_array(out[None])[0], rtol=1e-14, atol=1e-9)


def test_rigid_rotation_keeps_invariants():
    """Antisymmetric L: D = 0, so dT/dt = W T - T W; RK4 over a quarter turn."""
    rng = np.random.default_rng(5)
    t = _random_state(rng)
    omega = 1.0
    l = np.zeros((3, 3))
    l[0, 2], l[2, 0] = omega, -omega
    out = np.empty((3, 3))
    hypoplastic_rate(t, l, 0.8, PRM, out)
    w = l
    assert np.allclose(out, w @ t - t @ w, rtol=0, atol=1e-12 * np.abs(t).max())

    def f(x):
        r = np.empty((3, 3))
        hypoplastic_rate(x, l, 0.8, PRM, r)
        return r
    n, dt = 2000, (np.pi / 2) / 2000
    x = t.copy()
    for _ in range(n):
        k1 = f(x); k2 = f(x + 0.5 * dt * k1); k3 = f(x + 0.5 * dt * k2); k4 = f(x + dt * k3)
        x = x + dt / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)
    inv = lambda a: np.array([np.trace(a), np.trace(a @ a), np.linalg.det(a)])
    i0, i1 = inv(t), inv(x)
    assert np.all(np.abs(i1 - i0) <= 1e-12 * np.abs(i0))
    q = np.array([[0.0, 0, 1], [0, 1, 0], [-1, 0, 0]])   # exp(W pi/2)
    assert np.allclose(x, q @ t @ q.T, rtol=0, atol=1e-12 * np.abs(t).max())


def test_ecrt_guard_and_finite_everywhere():
    # beyond the crossing (|tr T| > 1058 kPa) e_crt,eff = e_min + eps_crt
    ie = density_function(-3e6, 0.8, PRM)
    eps = MAT["eps_crt"]
    a = MAT["q1"] + MAT["q2"] * np.exp(MAT["q3"] * 3e6)
    assert ie == pytest.approx((a - 1.0) * (eps - 0.8 + MAT["e_min"]) / eps + 1.0, rel=1e-12)
    out = np.empty((3, 3))
    l = np.array([[0.1, 0, 1.0], [0, 0, 0], [0.3, 0, -0.2]])
    for t in (np.zeros((3, 3)), -1e-40 * np.eye(3), 1e3 * np.eye(3), -1e9 * np.eye(3),
              np.diag([1.0, -1.0, 0.0])):
        for e in (0.1, 0.597, 0.598, 5.0):
            hypoplastic_rate(t, l, e, PRM, out)
            assert np.all(np.isfinite(out))
    hypoplastic_rate(np.zeros((3, 3)), l, 0.8, PRM, out)
    assert np.all(out == 0.0)


def test_tension_cutoff_resets_to_seed_not_zero():
    s = np.array([[-100.0, -100, -100, 0, 0, 0],     # fine
                  [-0.2, -0.2, -0.2, 0, 0, 0],       # tr T >= -p_tol
                  [-100.0, 10.0, -100, 0, 0, 0],     # tensile principal
                  [-100.0, -100, -100, 0, 150.0, 0],  # tensile principal via shear
                  [np.nan, -1, -1, 0, 0, 0]])
    n = apply_tension_cutoff(s, 1.0, 0.5)
    assert n == 4
    assert np.array_equal(s[0], [-100.0, -100, -100, 0, 0, 0])
    assert np.all(s[1:] == np.array([-0.5, -0.5, -0.5, 0, 0, 0]))
    assert apply_tension_cutoff(s, 1.0, 0.5) == 0      # 3 p_seed > p_tol: not cut again


def test_rankine_cutoff_keeps_major_compression():
    """tension_cutoff = "rankine": tensile principal values -> K_a l1 in the same axes, the rest kept."""
    k_a = 0.455
    rot = np.array([[np.cos(0.3), 0, -np.sin(0.3)], [0, 1, 0], [np.sin(0.3), 0, np.cos(0.3)]])
    lam = np.array([-60.0, -20.0, 5.0])          # stretched sideways, loaded vertically
    t = rot @ np.diag(lam) @ rot.T
    s = from_33_array(np.stack([t, -0.2 * np.eye(3), np.diag([np.inf, -1.0, -1.0]),
                                -100.0 * np.eye(3)]))
    keep = s[3].copy()
    clipped, reset = apply_rankine_cutoff(s, 1.0, 0.5, k_a)
    assert (clipped, reset) == (1, 2)
    want = rot @ np.diag([-60.0, -20.0, k_a * -60.0]) @ rot.T
    assert np.allclose(to_33_array(s[0]), want, rtol=0, atol=1e-12)
    assert np.all(s[1:3] == np.array([-0.5, -0.5, -0.5, 0, 0, 0]))     # nothing to keep: the seed
    assert np.array_equal(s[3], keep)                                   # not a cut-off point
    assert apply_rankine_cutoff(s, 1.0, 0.5, k_a) == (0, 0)              # admissible afterwards


def test_seed_recovers_stress_under_compression():
    """The seed is not absorbing: isotropic compression makes |tr T| grow (constitutive_model.md §6.2)."""
    t = -1e-3 * np.eye(3)
    l = -0.1 * np.eye(3)
    r = np.empty((3, 3))
    dt = 1e-3
    for _ in range(1000):                      # 10 % volumetric strain, explicit Euler
        hypoplastic_rate(t, l, 0.8, PRM, r)
        t = t + dt * r
    assert -np.trace(t) > 10 * 3e-3 and np.all(np.isfinite(t))
