"""Stress-point driver: one material point under an imposed L(t) (docs/method/constitutive_model.md; docs/method/scenes.md §1-2).

The 6 Voigt components of T = sigma_h are integrated with
scipy.integrate.solve_ivp (default Radau: the stress ODE is stiff, stiffness
~ max|c_k| ||D||, docs/method/constitutive_model.md §7). The total stress sigma_h + sigma_v(D) is
evaluated at the output times (sigma_v is algebraic, docs/method/constitutive_model.md §1).

Tension cut-off (docs/method/constitutive_model.md §6.2) is a terminal *event*: integration stops exactly
where tr T = -p_tol or the largest principal stress reaches 0, T is reset to
the seed -p_seed I and integration restarts. Because eq. 3 is homogeneous of
degree 1 in D and the element scenes keep the direction of L fixed, T depends
on the shear strain gamma only; a segment that starts at the seed and is cut
again is therefore repeated exactly in gamma. After one such full cycle the
driver extends it periodically (gasified regime) instead of restarting the
solver ~1e5 times during a fast ramp; ``n_cutoffs`` counts all cuts.
"""
from __future__ import annotations

import csv
import os

import numpy as np
from numba import njit
from scipy.integrate import solve_ivp
from scipy.optimize import minimize_scalar

from ..materials.bagnold import bagnold_stresses
from ..materials.hypoplastic import hypoplastic_rate, needs_cutoff
from ..materials.params import pack
from ..materials.voigt import VI, VJ, from_33, to_33
from . import loading

CSV_HEADER = ["t", "gamma", "sigma_xx", "sigma_yy", "sigma_zz", "sigma_xz", "p", "q", "e"]
MAX_SEGMENTS = 10000   # bound on solver restarts (no hang)


@njit(cache=True, fastmath=False)
def _rate6(y, l33, e, prm):
    """dT/dt as Voigt [6] from T Voigt [6]."""
    t33 = np.empty((3, 3))
    r33 = np.empty((3, 3))
    out = np.empty(6)
    to_33(y, t33)
    hypoplastic_rate(t33, l33, e, prm, r33)
    from_33(r33, out)
    return out


def _max_principal(y):
    t33 = np.empty((3, 3))
    t33[VI, VJ] = y
    t33[VJ, VI] = y
    return np.linalg.eigvalsh(t33)[-1]


def _invariants(sig):
    """p = -tr/3 and q = sqrt(3 J2) of Voigt [n,6]."""
    tr = sig[:, 0] + sig[:, 1] + sig[:, 2]
    dev = sig.copy()
    dev[:, :3] -= tr[:, None] / 3.0
    j2 = 0.5 * (dev[:, 0] ** 2 + dev[:, 1] ** 2 + dev[:, 2] ** 2) + (dev[:, 3:] ** 2).sum(axis=1)
    return -tr / 3.0, np.sqrt(3.0 * j2)


def integrate_point(material: dict, scene: dict, t_end, method="Radau", rtol=1e-8,
                    atol=1e-6, n_out=1000, stress0=None) -> dict:
    """Integrate sigma_h of one point to t_end; returns a dict of arrays.

    Keys: t [n], gamma [n], sigma_h, sigma_v, sigma [n,6] Voigt (Pa, tension +),
    p, q, e [n]; n_cutoffs, gasified (bool), sigma_h_at (callable t -> [6]).
    """
    prm = pack(material)
    e0 = float(material["e0"])
    p_tol = float(material.get("p_tol", 1.0))
    p_seed = float(material.get("p_seed", 1.0))
    seed = np.array([-p_seed, -p_seed, -p_seed, 0.0, 0.0, 0.0])
    y = np.array(loading.initial_stress(scene) if stress0 is None else stress0, dtype=np.float64)
    n_cut = 0
    if needs_cutoff(y, p_tol):
        y, n_cut = seed.copy(), 1

    def rhs(t, yy):
        return _rate6(yy, loading.velocity_gradient(scene, t), e0, prm)

    def ev_trace(t, yy):
        return yy[0] + yy[1] + yy[2] + p_tol
    ev_trace.terminal, ev_trace.direction = True, 1.0

    def ev_tensile(t, yy):
        return _max_principal(yy)
    ev_tensile.terminal, ev_tensile.direction = True, 1.0

    segments = []          # (t0, t1, dense solution)
    cycle = None           # (t0, t1) of a seed-to-cut segment, repeated in gamma
    t, from_seed = 0.0, n_cut > 0
    while t < t_end:
        if len(segments) >= MAX_SEGMENTS:
            raise RuntimeError(f"stress point: more than {MAX_SEGMENTS} solver restarts by t={t}")
        sol = solve_ivp(rhs, (t, t_end), y, method=method, rtol=rtol, atol=atol,
                        events=(ev_trace, ev_tensile), dense_output=True)
        if sol.status < 0:
            raise RuntimeError(f"stress point: solve_ivp failed at t={sol.t[-1]}: {sol.message}")
        segments.append((t, float(sol.t[-1]), sol.sol))
        if sol.status == 0:
            break
        n_cut += 1
        if from_seed:
            cycle = (t, float(sol.t[-1]))
            break
        t, y, from_seed = float(sol.t[-1]), seed.copy(), True

    g = lambda tt: loading.shear_strain(scene, tt)
    if cycle is not None:
        tc = np.linspace(cycle[0], cycle[1], 2001)
        gc = np.array([g(x) for x in tc]) - g(cycle[0])
        dg = gc[-1]
        if not dg > 0.0:
            raise RuntimeError("stress point: zero-strain cut-off cycle")
        n_cut += int((g(t_end) - g(cycle[1])) // dg)

    def sigma_h_at(tt):
        for t0, t1, s in segments:
            if tt <= t1:
                return s(max(tt, t0))
        phase = (g(tt) - g(cycle[1])) % dg     # periodic gasified regime
        return segments[-1][2](np.interp(phase, gc, tc))

    t_out = np.linspace(0.0, float(t_end), int(n_out))
    sig_h = np.array([sigma_h_at(tt) for tt in t_out])              # [n, 6]
    l_out = np.array([loading.velocity_gradient(scene, tt) for tt in t_out])  # [n, 3, 3]
    sig_v = np.zeros_like(sig_h)
    bagnold_stresses(l_out, sig_h, prm, sig_v)
    sig = sig_h + sig_v
    p, q = _invariants(sig)
    return dict(t=t_out, gamma=np.array([g(tt) for tt in t_out]), sigma_h=sig_h,
                sigma_v=sig_v, sigma=sig, p=p, q=q, e=np.full(t_out.size, e0),
                n_cutoffs=n_cut, gasified=cycle is not None, sigma_h_at=sigma_h_at,
                prm=prm)


def summary(res: dict, scene: dict, peak_drop=1e-4) -> dict:
    """Peak total sigma_xz (refined on the dense output) and the final state.

    A peak is an interior maximum followed by a drop of more than
    ``peak_drop`` times its value (smaller wiggles at a steady state are
    solver noise, ~1e-9 relative).
    """
    sxz = res["sigma"][:, 4]
    k = int(np.argmax(sxz))
    out = dict(has_peak=False, peak_sigma_xz=float(sxz[k]), gamma_at_peak=float(res["gamma"][k]))
    if 0 < k < sxz.size - 1 and sxz[k] - sxz[k:].min() > peak_drop * abs(sxz[k]):
        prm = res["prm"]
        sv = np.zeros((1, 6))

        def neg_sxz(tt):
            sh = np.asarray(res["sigma_h_at"](tt)).reshape(1, 6)
            bagnold_stresses(loading.velocity_gradient(scene, tt)[None], sh, prm, sv)
            return -(sh[0, 4] + sv[0, 4])
        r = minimize_scalar(neg_sxz, bounds=(res["t"][k - 1], res["t"][k + 1]),
                            method="bounded", options=dict(xatol=1e-10 * res["t"][-1]))
        out.update(has_peak=True, peak_sigma_xz=float(-r.fun), t_at_peak=float(r.x),
                   gamma_at_peak=float(loading.shear_strain(scene, r.x)))
    fin = {n: float(res["sigma"][-1, i]) for i, n in ((0, "sigma_xx"), (1, "sigma_yy"),
                                                     (2, "sigma_zz"), (4, "sigma_xz"))}
    fin.update(p=float(res["p"][-1]), q=float(res["q"][-1]), t=float(res["t"][-1]),
               gamma=float(res["gamma"][-1]))
    out["final"] = fin
    out["n_cutoffs"], out["gasified"] = res["n_cutoffs"], res["gasified"]
    return out


def write_csv(res: dict, path: str):
    os.makedirs(os.path.dirname(os.path.abspath(path)), exist_ok=True)
    s = res["sigma"]
    with open(path, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(CSV_HEADER)
        for i in range(res["t"].size):
            w.writerow([repr(float(v)) for v in (res["t"][i], res["gamma"][i], s[i, 0], s[i, 1],
                                                s[i, 2], s[i, 4], res["p"][i], res["q"][i],
                                                res["e"][i])])


def run_element(job: dict, csv_path=None) -> dict:
    """Run the stress-point test of a resolved job; write CSV; return summary.

    CSV columns ``CSV_HEADER`` (SI, Pa, tension positive; sigma total).
    """
    el = job.get("element", {})
    res = integrate_point(job["material"], job["scene"], job["time"]["t_end"],
                          method=el.get("method", "Radau"), rtol=el.get("rtol", 1e-8),
                          atol=el.get("atol", 1e-6), n_out=el.get("n_out", 1000))
    if csv_path is None:
        csv_path = os.path.join(job["output"]["path"], "element.csv")
    write_csv(res, csv_path)
    out = summary(res, job["scene"])
    out["csv"] = csv_path
    out["result"] = res
    return out


def plot_element(res: dict, scene: dict, material: dict, path_prefix: str):
    """tau-gamma, p-q with the critical (failure) line and, for annular shear,
    log-log stress vs shear rate with a fitted slope. Returns written files
    (empty if matplotlib is missing)."""
    try:
        import matplotlib
        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        print("plot_element: matplotlib not installed, no plots written")
        return []
    from .stationary import stationary_state
    files = []
    fig, ax = plt.subplots(1, 2, figsize=(9, 3.6))
    ax[0].plot(res["gamma"], res["sigma"][:, 4] / 1e3, label="total")
    ax[0].plot(res["gamma"], res["sigma_h"][:, 4] / 1e3, "--", label="frictional")
    ax[0].set(xlabel="gamma", ylabel="sigma_xz (kPa)")
    ax[0].legend()
    m = stationary_state(material)["q_over_p"]
    ax[1].plot(res["p"] / 1e3, res["q"] / 1e3)
    pm = np.array([0.0, res["p"].max() / 1e3])
    ax[1].plot(pm, m * pm, "k:", label=f"critical state q = {m:.3f} p")
    ax[1].set(xlabel="p (kPa)", ylabel="q (kPa)")
    ax[1].legend()
    fig.tight_layout()
    files.append(path_prefix + "_tau_gamma_pq.png")
    fig.savefig(files[-1], dpi=120)
    plt.close(fig)
    if scene["kind"] == "annular_shear":
        rate = np.array([loading.shear_rate(scene, t) for t in res["t"]])
        ok = (rate > rate[0]) & (res["sigma"][:, 4] > 0)
        fig, a = plt.subplots(figsize=(4.5, 3.6))
        a.loglog(rate / 2, res["sigma"][:, 4], ".", label="sigma_xz")
        if ok.sum() > 2:
            k = np.polyfit(np.log(rate[ok]), np.log(res["sigma"][ok, 4]), 1)[0]
            a.set_title(f"ramp slope {k:.3f}")
        a.set(xlabel="j (1/s)", ylabel="sigma_xz (Pa)")
        fig.tight_layout()
        files.append(path_prefix + "_stress_rate.png")
        fig.savefig(files[-1], dpi=120)
        plt.close(fig)
    return files
