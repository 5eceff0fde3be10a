"""Coulomb wall friction, several wall bodies, table motion (issue 18 item 2; docs/walls.md §3, §4).

Kernel level: where the material sticks the friction kernels give the no-slip numbers bit
for bit, where it slips the dummy velocity keeps the tangential part and the force every
wall particle exerts in the momentum pass (stress and artificial viscosity) lies on the
Coulomb cone |F_t| = mu F_n (checked through physics.pairs.momentum itself).
Scene level: a granular layer (periodic along the slope, Table 4 sand) on frictional floors
under gravity tilted by theta: the measured acceleration against g (sin theta - mu cos theta),
a stuck layer, no-slip unchanged, a body with a table motion, and 1 vs 2 ranks by id.
"""
import math

import numpy as np
import pytest

import mpigran
from mpigran.neighbours import find_pairs
from mpigran.particles import GRANULAR, WALL
from mpigran.physics import boundaries as bnd
from mpigran.physics import wall_friction as fric
from mpigran.physics.pairs import momentum, pair_kernel
from mpigran.physics.wall_motion import WallMotion
from mpigran.physics.walls import NO_SPRING, WallBody, WallSet
from mpigran.physics.wall_traction import NO_NORMALS

import _block_scene as B

DX = 0.01
H = 1.3 * DX
RHO = 1500.0
G = 9.81


# -- table motion -------------------------------------------------------------------------

TABLE = [(0.0, 0.0, 0.0), (0.1, 0.02, -0.01), (0.25, 0.02, 0.03), (0.4, -0.01, 0.03)]
ANGLES = [(0.05, 0.0), (0.2, 0.3), (0.3, 0.1)]


def test_table_motion_positions_and_derivatives():
    """Offsets and angles linear between the rows, constant outside; velocity = d position/dt
    and acceleration = d velocity/dt inside every interval (central differences); rigid()
    is the same velocity field; max_speed bounds every sampled speed."""
    c = (0.05, 0.1)
    mot = WallMotion("table", table=TABLE, angle_table=ANGLES, center=c)
    rng = np.random.default_rng(3)
    x_ref = rng.normal(size=(6, 2)) * 0.1
    # at the rows and outside the tables (the angle table starts later and ends earlier)
    assert mot.theta(0.1) == pytest.approx(0.1) and mot.omega_at(0.1) == pytest.approx(2.0)
    for t, d, th in ((-1.0, (0.0, 0.0), 0.0), (0.1, (0.02, -0.01), 0.1), (0.25, (0.02, 0.03), 0.2),
                     (9.0, (-0.01, 0.03), 0.1)):
        ct, st = math.cos(th), math.sin(th)
        r = x_ref - c
        expect = np.column_stack([c[0] + ct * r[:, 0] - st * r[:, 1], c[1] + st * r[:, 0] + ct * r[:, 1]]) + d
        np.testing.assert_allclose(mot.position(x_ref, t), expect, atol=1e-14)
    assert np.all(mot.velocity(mot.position(x_ref, 9.0), 9.0) == 0.0)
    e = 1e-7
    vmax = mot.max_speed(mot.position(x_ref, 0.0), x_ref)
    for t in (0.02, 0.07, 0.15, 0.22, 0.27, 0.35):
        x = mot.position(x_ref, t)
        vfd = (mot.position(x_ref, t + e) - mot.position(x_ref, t - e)) / (2 * e)
        np.testing.assert_allclose(mot.velocity(x, t), vfd, rtol=0, atol=1e-7)
        u, cc, om = mot.rigid(t, 2)
        vr = np.column_stack([u[0] - om * (x[:, 1] - cc[1]), u[1] + om * (x[:, 0] - cc[0])])
        np.testing.assert_allclose(vr, mot.velocity(x, t), atol=1e-15)
        afd = (mot.velocity(mot.position(x_ref, t + e), t + e)
               - mot.velocity(mot.position(x_ref, t - e), t - e)) / (2 * e)
        np.testing.assert_allclose(mot.acceleration(x, t), afd, rtol=0, atol=1e-5)
        assert np.sqrt((mot.velocity(x, t) ** 2).sum(1)).max() <= vmax * (1 + 1e-12)
    # 3-D: the offset has three components, the rotation is in x-z about the line through c
    m3 = WallMotion("table", table=[(0.0, 0.0, 0.0, 0.0), (1.0, 0.1, 0.2, 0.3)])
    np.testing.assert_allclose(m3.position(np.zeros((1, 3)), 0.5), [[0.05, 0.1, 0.15]])
    np.testing.assert_allclose(m3.velocity(np.zeros((1, 3)), 0.5), [[0.1, 0.2, 0.3]])


@pytest.mark.parametrize("kw, what", [
    ({"table": [(0.0, 0.0, 0.0), (0.0, 1.0, 1.0)]}, "increase strictly"),
    ({"table": [(0.0, 0.0, 0.0), (1.0, 1.0)]}, "columns"),
    ({"table": [(0.0, 1.0)]}, "columns"),
    ({}, "needs table rows"),
    ({"angle_table": [(0.0, 0.0), (1.0, 1.0)]}, "center"),
])
def test_table_motion_refusals(kw, what):
    with pytest.raises(ValueError, match=what):
        WallMotion("table", **kw)


def test_table_rejected_for_other_kinds_and_bodies_validated():
    with pytest.raises(ValueError, match="takes no table"):
        WallMotion("translate", velocity=(1.0, 0.0), table=TABLE)
    with pytest.raises(ValueError, match="friction must be >= 0"):
        WallBody("w", (0, 1), WallMotion(), 0.01, 1.0, friction=-0.1)
    with pytest.raises(ValueError, match="friction must be >= 0"):
        WallBody("w", (0, 1), WallMotion(), 0.01, 1.0, friction=float("nan"))
    assert WallBody("w", (0, 1), WallMotion(), 0.01, 1.0).friction == math.inf


# -- kernels ---------------------------------------------------------------------------------

def layer_on_floor(dim, nx=8, nz=6, nw=4, ny=4):
    """Granular lattice z in (0, nz dx) over a wall floor of nw rows (wider by 3 columns)."""
    def grid(lo, hi):
        axes = [np.arange(a, b) * DX + 0.5 * DX for a, b in zip(lo, hi)]
        return np.stack(np.meshgrid(*axes, indexing="ij"), -1).reshape(-1, dim)
    mid = [] if dim == 2 else [ny]
    xg = grid([0] + [0] * (dim - 2) + [0], [nx] + mid + [nz])
    xw = grid([-3] + [-3] * (dim - 2) + [-nw], [nx + 3] + [m + 3 for m in mid] + [0])
    x = np.vstack([xg, xw])
    kind = np.r_[np.full(len(xg), GRANULAR), np.full(len(xw), WALL)].astype(np.int8)
    return x, kind


def rotate(a, alpha):
    """Vectors a [n, dim] rotated by alpha in the x-z plane (the code's sense)."""
    out = a.copy()
    c, s = math.cos(alpha), math.sin(alpha)
    out[:, 0] = c * a[:, 0] - s * a[:, -1]
    out[:, -1] = s * a[:, 0] + c * a[:, -1]
    return out


def rotate_voigt(sig, alpha, dim):
    """Voigt stresses rotated by alpha in the x-z plane (R sigma R^T)."""
    c, s = math.cos(alpha), math.sin(alpha)
    R = np.array([[c, 0, -s], [0, 1, 0], [s, 0, c]])
    idx = ((0, 0), (1, 1), (2, 2), (1, 2), (0, 2), (0, 1))
    out = np.empty_like(sig)
    for k, s6 in enumerate(sig):
        S = np.zeros((3, 3))
        for q, (a, b) in enumerate(idx):
            S[a, b] = S[b, a] = s6[q]
        S = R @ S @ R.T
        out[k] = [S[a, b] for a, b in idx]
    return out


def state(dim, ratio, alpha=0.0, seed=0):
    """Positions, kinds, a sheared geostatic stress (sigma_xz = ratio |sigma_zz|), velocities
    sliding along +x with noise, rotated by alpha; fields as the friction kernels read them."""
    x, kind = layer_on_floor(dim)
    n = len(x)
    rng = np.random.default_rng(seed)
    z = x[:, -1]
    szz = -RHO * G * (6 * DX - z)
    sig = np.zeros((n, 6))
    sig[:, 2] = szz
    sig[:, 0] = sig[:, 1] = 0.5 * szz
    sig[:, 4] = ratio * np.abs(szz)
    sig += rng.normal(size=(n, 6)) * 20.0
    sig[kind == WALL] = np.nan
    v = np.zeros((n, dim))
    v[:, 0] = 0.3
    if dim == 3:
        v[:, 1] = 0.1
    v[:, -1] += rng.normal(size=n) * 0.01         # normal noise: approaching pairs (Pi > 0)
    v[kind == WALL] = 0.0
    gma = np.zeros((n, dim))
    gma[:, -1] = -G
    nref = np.zeros((n, dim))
    nref[kind == WALL, -1] = 1.0
    L = rng.normal(size=(n, 3, 3)) * 2.0
    return (rotate(x, alpha), kind, rotate(v, alpha), rotate_voigt(sig, alpha, dim), rotate(gma, alpha),
            nref, L)


def wall_pair_list(x, kind):
    pi, pj = find_pairs(x, len(x), 2 * H)
    wi, wj = np.empty(len(pi), np.int32), np.empty(len(pi), np.int32)
    ww = np.empty(len(pi))
    k = bnd.wall_pairs(pi, pj, x, H, kind, wi, wj, ww)
    return wi[:k], wj[:k], ww[:k]


@pytest.mark.parametrize("dim", [2, 3])
def test_stick_is_the_no_slip_arithmetic(dim):
    """A row that sticks gets exactly the no-slip kernels' v_b and sigma_b (bit for bit)."""
    x, kind, v, sig, gma, nref, L = state(dim, 0.1)
    n = len(x)
    wi, wj, ww = wall_pair_list(x, kind)
    u, c, om = WallMotion().rigid(0.0, dim)
    v_ns, v_fr = v.copy(), v.copy()
    bnd.wall_velocity(wi, wj, ww, kind, x, v_ns, n, u, c, om, v_ns)
    slip, vrel = np.zeros(n, np.int8), np.zeros((n, dim))
    m = np.full(n, RHO * DX ** dim)
    fric.wall_velocity_friction(wi, wj, ww, kind, x, v_fr, m, n, u, c, om, nref, 1.0, 0.0, False, H, 0.5, v_fr,
                               slip, vrel)
    assert (slip <= 0).all()                            # state 0 (v_b = v_wall): stick
    assert np.array_equal(v_ns, v_fr)
    s_ns, s_fr = sig.copy(), sig.copy()
    m, rho = np.full(n, RHO * DX ** dim), np.full(n, RHO)
    bnd.wall_stress(wi, wj, ww, kind, x, rho, s_ns, n, gma, NO_NORMALS)
    st = np.full((n, dim), 7.0)
    k = fric.wall_stress_friction(wi, wj, ww, kind, x, v_fr, m, rho, s_fr, n, gma, nref, 1.0, 0.0, 1e9, slip,
                                 vrel, H, 40.0, 0.1, 0.0, L, 0.5, st, NO_NORMALS, 0.0, NO_SPRING, NO_SPRING, NO_SPRING)
    assert k == 0 and np.array_equal(s_ns, s_fr, equal_nan=True)
    assert np.all(st[kind == WALL] == 0.0)


@pytest.mark.parametrize("dim", [2, 3])
def test_free_slip_velocity_mirrors_the_normal_part_only(dim):
    x, kind, v, *_ , nref, _ = state(dim, 0.1)
    n = len(x)
    v[kind == GRANULAR] = [0.3, 0.2, -0.1][:dim]
    wi, wj, ww = wall_pair_list(x, kind)
    mot = WallMotion("translate", velocity=[0.05, 0.0, 0.0][:dim])
    u, c, om = mot.rigid(1.0, dim)
    slip, vrel = np.zeros(n, np.int8), np.zeros((n, dim))
    vb = v.copy()
    m = np.full(n, RHO * DX ** dim)
    fric.wall_velocity_friction(wi, wj, ww, kind, x, v, m, n, u, c, om, nref, 1.0, 0.0, True, H, 0.5, vb, slip, vrel)
    wb = (kind == WALL) & (slip == 1)
    assert wb.sum() > 0
    rel = np.array([0.25, 0.2, -0.1][:dim])             # v_f - v_wall
    expect = np.array([0.05, 0.0, 0.0][:dim]) + rel * np.r_[np.ones(dim - 1), -1.0]
    np.testing.assert_allclose(vb[wb], np.tile(expect, (wb.sum(), 1)), atol=1e-14)


@pytest.mark.parametrize("dim, alpha", [(2, 0.0), (2, 0.7), (3, 0.0), (3, -0.4)])
def test_slipping_wall_force_lies_on_the_coulomb_cone(dim, alpha):
    """Material sliding along +x (3-D: and +y) with a shear ratio 0.4 > mu = 0.25: every wall row
    slips, and the total force of the walls on the material in the momentum pass (stress and
    both viscosities, from physics.pairs.momentum) has |F_t| = mu F_n, F_t against the slip.
    alpha != 0: the whole scene rotated in x-z, the reference normal (0, 1) rotated by the
    kernel."""
    mu = 0.25
    x, kind, v, sig, gma, nref, L = state(dim, 0.4, alpha)
    n = len(x)
    wi, wj, ww = wall_pair_list(x, kind)
    u, c, om = WallMotion().rigid(0.0, dim)
    # the slip state of a previous evaluation: v_b = v_wall + the material's slip velocity
    v[kind == WALL] = rotate(np.tile([0.3, 0.1, 0.0][:dim] if dim == 3 else [0.3, 0.0], ((kind == WALL).sum(), 1)),
                             alpha)
    slip, vrel = np.zeros(n, np.int8), np.zeros((n, dim))
    ca, sa = math.cos(alpha), math.sin(alpha)
    m = np.full(n, RHO * DX ** dim)
    fric.wall_velocity_friction(wi, wj, ww, kind, x, v, m, n, u, c, om, nref, ca, sa, False, H, 0.5, v, slip, vrel)
    wb = (kind == WALL) & (slip == 1)
    # every row under the layer slips; rows beyond its ends, whose material lies more than 60 deg
    # off their normal, are held no-slip (slip = -1)
    under = (kind == WALL) & (vrel != 0).any(1) & (x @ rotate(np.eye(dim)[:1], alpha)[0] > 0) \
        & (x @ rotate(np.eye(dim)[:1], alpha)[0] < 8 * DX)
    if dim == 3:
        under &= (x[:, 1] > 0) & (x[:, 1] < 4 * DX)
    assert wb[under].all() and (slip[(kind == WALL) & ~wb & (vrel != 0).any(1)] == -1).all()
    m, rho = np.full(n, RHO * DX ** dim), np.full(n, RHO)
    st = np.zeros((n, dim))
    k = fric.wall_stress_friction(wi, wj, ww, kind, x, v, m, rho, sig, n, gma, nref, ca, sa, mu, slip, vrel,
                                 H, 40.0, 0.1, 0.05, L, 0.5, st, NO_NORMALS, 0.0, NO_SPRING, NO_SPRING, NO_SPRING)
    assert k == wb.sum() > 0
    g = kind == GRANULAR
    nrm = rotate(np.eye(dim)[-1:], alpha)[0]
    slip_dir = rotate(np.array([[0.3, 0.1, 0.0]]) if dim == 3 else np.array([[1.0, 0.0]]), alpha)[0]
    slip_dir /= np.linalg.norm(slip_dir)
    total = np.zeros(2)
    for b in np.flatnonzero(wb):                        # the force of each wall row on the material
        sel = (wi == b) | (wj == b)
        dv = np.zeros((n, dim))
        momentum(wi[sel], wj[sel], x, v, m, rho, sig, 40.0, H, 0.1, 0.05, n, dv, L, 0.5)
        F = (m[g, None] * dv[g]).sum(0)
        Fn = F @ nrm
        Ft = F - Fn * nrm
        # pushing rows (F_n > 0): on the cone against the slip; a row that pulls (the top
        # corners beyond the layer's ends, |F| ~ 1e-3 N) has no friction
        np.testing.assert_allclose(Ft, -mu * max(Fn, 0.0) * slip_dir, rtol=0, atol=1e-9 * np.abs(F).max())
        total += [Fn, np.linalg.norm(Ft)]
    print(f"dim {dim} alpha {alpha}: {wb.sum()} slipping rows, F_n {total[0]:.4g} N, "
          f"|F_t|/F_n {total[1] / total[0]:.6f}")
    assert total[0] > 0
    # and the stored slip state is the material's tangential slip velocity
    np.testing.assert_allclose(st[wb] @ slip_dir, np.linalg.norm(st[wb], axis=1), rtol=1e-12)


def test_frictional_body_needs_unit_normals():
    from mpigran.particles import Particles

    class Halo:
        def refresh(self, p, f):
            pass

    x, kind = layer_on_floor(2)
    p = Particles(2, ["v", "rho", "m", "sigma"])
    p.append_owned({"id": np.arange(len(x)), "kind": kind, "x": x, "v": np.zeros_like(x),
                    "rho": np.full(len(x), RHO), "m": np.full(len(x), RHO * DX * DX)})
    body = WallBody("floor", (int((kind == GRANULAR).sum()), len(x)), WallMotion(), 0.008, 1.0, friction=0.3)
    from mpigran.physics.rates import Timers
    ws = WallSet([body], 2, H, np.array([0.0, -G]), Halo(), Timers(), True, {"c": 40.0})
    pi, pj = find_pairs(p.x, p.n_owned, 2 * H)
    with pytest.raises(ValueError, match="no particle field 'n_wall'"):
        ws.velocity(p, pi, pj, 0.0, 0.0)
    p.add_field("n_wall")
    ws._checked = False
    with pytest.raises(ValueError, match="n_wall of wall particle id"):
        ws.velocity(p, pi, pj, 0.0, 0.0)
    p.owned("n_wall")[kind == WALL] = [0.0, 1.0]
    ws._checked = False
    ws.velocity(p, pi, pj, 0.0, 0.0)
    # bodies of different friction are different groups
    other = WallBody("lid", (0, 0), WallMotion(), 0.008, 1.0)
    assert len(WallSet([body, other], 2, H, np.zeros(2), Halo(), Timers(), True, {}).groups) == 2


def test_rotating_body_rotates_its_normals():
    """A frictional body on a rotating motion (theta(t) = 0.6 rad): the scene turned with it and
    the material moving relative to it by U t + V n in the turned frame; free slip (mu_w = 0)
    gives v_b = v_wall + U t - V n, a sticking row (mu_w = 0.3, state v_b = v_wall) the
    no-slip v_wall - U t - V n: WallSet hands the kernels the body's angle."""
    from mpigran.particles import Particles
    from mpigran.physics.rates import Timers

    class Halo:
        def refresh(self, p, f):
            pass

    mot = WallMotion("rotate", center=(0.02, -0.3), omega=1.2, ramp_time=0.0)
    t = 0.5
    x_ref, kind = layer_on_floor(2)
    x = mot.position(x_ref, t)
    tt, nn = rotate(np.array([[1.0, 0.0], [0.0, 1.0]]), mot.theta(t))
    U, V = 0.2, -0.05
    v = mot.velocity(x, t) + U * tt + V * nn
    nw = int((kind == GRANULAR).sum())
    for mu, expect in ((0.0, U * tt - V * nn), (0.3, -U * tt - V * nn)):
        p = Particles(2, ["v", "rho", "m", "n_wall"])
        vv = v.copy()
        vv[kind == WALL] = mot.velocity(x[kind == WALL], t)
        p.append_owned({"id": np.arange(len(x)), "kind": kind, "x": x, "v": vv, "rho": np.full(len(x), RHO),
                        "m": np.full(len(x), RHO * DX * DX), "n_wall": np.where((kind == WALL)[:, None], [0.0, 1.0], 0.0)})
        ws = WallSet([WallBody("drum", (nw, len(x)), mot, 0.008, 1.0, friction=mu)], 2, H, np.zeros(2), Halo(),
                     Timers(), True, {"c": 40.0})
        pi, pj = find_pairs(p.x, p.n_owned, 2 * H)
        ws.velocity(p, pi, pj, t, 0.0)
        wb = (kind == WALL) & (ws._vrel != 0).any(1) & (ws._slip >= 0)   # rows facing the material
        assert wb.sum() >= 16
        np.testing.assert_allclose(p.v[wb] - mot.velocity(x[wb], t), np.tile(expect, (wb.sum(), 1)), atol=1e-13)


# -- scenes: a layer sliding on frictional floors -----------------------------------------

T_END = 0.25                 # s of sliding (from rest; 500 steps of 5e-4 s)
WINDOW = (0.05, T_END)       # s: the fit window, after the start-up (the layer's shear relaxes
                             # from tan(theta) to mu within ~0.02 s)
A_TOL = 5e-3                 # relative tolerance on the acceleration, see test_sliding_acceleration
STICK_SPEED = 1e-3           # m/s, bound on the stuck layer's mean |u| after 0.05 s: it starts from the
                             # continuum's equilibrium, not the discrete one, and rings at ~1e-3 m/s
                             # (0.1 % of the 0.84 m/s it would reach sliding freely by 0.25 s)
# table: the floor rises 3 mm from 0.05 s to 0.2 s, (1 - cos) sampled at 11 rows (speed <= 0.031 m/s)
LIFT = [(0.05 + 0.015 * k, 0.0, 0.0015 * (1.0 - math.cos(math.pi * k / 10))) for k in range(11)]


U0 = 0.3                     # m/s, the thrown layer's initial speed


def analytic(theta, mu):
    th = math.radians(theta)
    return G * (math.sin(th) - mu * math.cos(th))


def _job():
    # Table 4 sand at e_ss as the incline jobs (phi 25 deg: the collapse set's 22 deg creeps
    # by itself at 20 deg on a no-slip floor, 1.6 mm/s), the collapse_quick numerics
    return B.job_dict(T_END, T_END / 2, material={"preset": "table4", "e0": 0.8966})


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    """The scenes of the scene tests, run once: theta -> (summary, history, path)."""
    mp = pytest.MonkeyPatch()
    out = {}
    specs = {
        "25": (25.0, [("free", 0.0, None), ("mu02", 0.2, None)]),
        "30": (30.0, [("mu02", 0.2, None)]),
        # thrown down a 10 deg slope at 0.3 m/s on mu_w = 0.4: decelerates, stops, sticks
        "10": (10.0, [("dec", 0.4, None)], {"u0": U0}),
        # several bodies: a fixed frictional floor, a sliding one and one lifted by a table
        "20": (20.0, [("stick", 0.7, None), ("mu02", 0.2, None),
                      ("lift", 0.7, WallMotion("table", table=LIFT))]),
        # the same with the stuck layers' floors at the default friction (no-slip, the old kernels)
        "20ns": (20.0, [("stick", None, None), ("mu02", 0.2, None),
                        ("lift", None, WallMotion("table", table=LIFT))]),
    }
    for key, (theta, layers, *kw) in specs.items():
        path = tmp_path_factory.mktemp("block") / key
        s, h = B.run_block(_job(), path, mp, theta, layers, **(kw[0] if kw else {}))
        mp.undo()
        out[key] = (s, h, path)
    return out


@pytest.mark.parametrize("key, layer, theta, mu", [("25", "free", 25.0, 0.0), ("25", "mu02", 25.0, 0.2),
                                                   ("30", "mu02", 30.0, 0.2), ("20", "mu02", 20.0, 0.2)])
def test_sliding_acceleration(runs, key, layer, theta, mu):
    """a = g (sin theta - mu cos theta) from the layer's mean velocity, fitted over 0.05-0.25 s,
    within 0.5 %: the Coulomb relation holds exactly for the wall's pair forces (the repulsion,
    the only force outside it, is off: no particle comes within 0.8 dx of a wall row), so the
    error is the fit over the layer's elastic oscillation (measured -0.01 ... -0.1 %); mu off
    by 0.01 moves a by 3-6 %."""
    s, h, _ = runs[key]
    assert s["status"] == "completed"
    a = B.slope(h["t"], h[f"u_{layer}"], *WINDOW)
    an = analytic(theta, mu)
    print(f"theta {theta} deg, mu_w {mu}: a = {a:.5f} m/s^2, analytic {an:.5f} ({a / an - 1:+.2e})")
    assert abs(a / an - 1) < A_TOL


def test_thrown_layer_decelerates_and_sticks(runs):
    """u0 = 0.3 m/s down 10 deg on mu_w = 0.4: a = g (sin - mu cos) = -2.16 m/s^2 until it stops at
    u0/|a| = 0.139 s (the slip state reverses), then it sticks: the arrest rings (~1e-2 m/s,
    decaying) but does not creep. Fit over 0.01 s .. 0.8 t_stop, within 1 % (a shorter window
    than the sliding tests, and the arrest's wave reaches back into it)."""
    s, h, _ = runs["10"]
    t, u = h["t"], h["u_dec"]
    an = analytic(10.0, 0.4)
    t_stop = U0 / -an
    a = B.slope(t, u, 0.01, 0.8 * t_stop)
    after = t > 1.2 * t_stop
    last = t > T_END - 0.05
    print(f"thrown: a = {a:.4f} m/s^2, analytic {an:.4f} ({a / an - 1:+.2e}); first u <= 0 at "
          f"{t[np.argmax(u <= 0)]:.4f} s (analytic {t_stop:.4f}); after 1.2 t_stop mean |u| "
          f"{np.abs(u[after]).mean():.2e} m/s, last 0.05 s mean u {u[last].mean():.2e}")
    assert abs(a / an - 1) < 2 * A_TOL
    assert abs(t[np.argmax(u <= 0)] - t_stop) < 0.05 * t_stop
    assert np.abs(u[after]).mean() < 5 * STICK_SPEED and abs(u[last].mean()) < 2 * STICK_SPEED


def test_layer_sticks_below_the_friction_angle(runs):
    """mu_w = 0.7 at 20 deg (tan = 0.36): the layer on the fixed floor stays put (no creep), next
    to a layer sliding on mu_w = 0.2 (not held by the others) and one on a floor a table lifts
    by 3 mm, which rises with it."""
    s, h, _ = runs["20"]
    t = h["t"]
    late = t >= WINDOW[0]
    u = h["u_stick"]
    moved = float(np.sum(0.5 * (u[1:] + u[:-1]) * np.diff(t)))
    last = t >= T_END - 0.1
    creep = float(np.sum(0.5 * (u[1:] + u[:-1]) * np.diff(t) * last[1:])) / 0.1
    print(f"stick: mean |u| after 0.05 s {np.abs(u[late]).mean():.2e} m/s, max {np.abs(u[late]).max():.2e}, "
          f"displacement {moved:.2e} m, mean u over the last 0.1 s {creep:.2e} m/s")
    assert np.abs(u[late]).mean() < STICK_SPEED
    assert abs(moved) < 0.02 * DX and abs(creep) < 0.2 * STICK_SPEED
    z = h["z_lift"] - h["z_lift"][0]
    rise = LIFT[-1][2]
    print(f"lift: mean height change {z[-1] * 1e3:.3f} mm (the floor's {rise * 1e3:.1f} mm), "
          f"mean |u| after 0.05 s {np.abs(h['u_lift'][late]).mean():.2e} m/s")
    assert abs(z[-1] - rise) < 0.05 * DX
    assert abs(B.slope(t, h["u_mu02"], *WINDOW) / analytic(20.0, 0.2) - 1) < A_TOL


def test_no_slip_unchanged(runs):
    """The stuck layers (mu_w = 0.7: on the fixed floor and on the lifted one) never slip: the
    run is bit for bit the one with those floors at the default friction (no-slip, the kernels
    of before) in every field, the sliding layer on mu_w = 0.2 included."""
    a = mpigran.open_run(str(runs["20"][2]))[-1]
    b = mpigran.open_run(str(runs["20ns"][2]))[-1]
    assert a.attrs["step"] == b.attrs["step"] > 400
    for f in ("x", "v", "rho", "sigma", "sigma_h"):
        assert np.array_equal(np.asarray(a[f]), np.asarray(b[f])), f


def test_restart_continues_the_slip_state(tmp_path):
    """The slip state lives in the wall particles' v and the normals in n_wall, both in the
    checkpoint: 200 steps at 25 deg (a sliding and a stuck layer) and 100 + 100 restarted
    give the same particles bit for bit."""
    mp = pytest.MonkeyPatch()
    layers = [("mu02", 0.2, None), ("stick", 0.7, None)]
    d = B.job_dict(1.0, 1.0, material={"preset": "table4", "e0": 0.8966})
    d["time"]["max_steps"] = 200
    B.run_block(d, tmp_path / "full", mp, 25.0, layers, read=False)
    mp.undo()
    B.run_restarted(d, tmp_path / "half", mp, 25.0, layers, 200)
    mp.undo()
    a, b = (mpigran.open_run(str(tmp_path / k))[-1] for k in ("full", "half"))
    assert a.attrs["step"] == b.attrs["step"] == 200
    for f in ("x", "v", "rho", "sigma", "sigma_h"):
        assert np.array_equal(np.asarray(a[f]), np.asarray(b[f])), f


@pytest.mark.mpi
def test_sliding_layer_rank_invariant(tmp_path):
    """theta 25 deg, a layer on mu_w = 0.2, 200 steps (0.1 s, sliding from ~0.005 s) at 1 and 2
    ranks, the cut across the layer and the floor: the same particles by id within 1e-10 of
    each field's largest value."""
    rel = B.rank_difference(tmp_path, (25, 200), 200)
    assert max(rel.values()) <= 1e-10, rel


def test_wall_pairs_buffers_sized_to_the_wall_pairs():
    """A buffer shorter than the wall pairs gets a prefix and the full count back (the caller
    then grows it to that count: physics/walls.py sizes it to the wall pairs, not the list)."""
    rng = np.random.default_rng(4)
    x = rng.uniform(0.0, 10 * H, (400, 2))
    kind = np.where(x[:, 1] < 2 * H, WALL, GRANULAR).astype(np.int8)
    full = wall_pair_list(x, kind)
    n = len(full[0])
    assert 0 < n < len(find_pairs(x, len(x), 2 * H)[0])
    pi, pj = find_pairs(x, len(x), 2 * H)
    wi, wj, ww = np.empty(n // 3, np.int32), np.empty(n // 3, np.int32), np.empty(n // 3)
    assert bnd.wall_pairs(pi, pj, x, H, kind, wi, wj, ww) == n
    assert np.array_equal(wi, full[0][:n // 3]) and np.array_equal(wj, full[1][:n // 3])
    assert np.array_equal(ww, full[2][:n // 3])
