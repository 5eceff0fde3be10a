"""Stiff cases at the stress point (docs/method/robustness.md), shared by the test and the doc table.

Run ``python -m tests.element._element_cases`` from the repo root to print the
markdown table of docs/stiff_cases.md.
"""
import time

import numpy as np

from mpigran.element.driver import integrate_point, summary
from mpigran.element.stationary import stationary_state
from mpigran.materials.params import material_from_preset

SEED = dict(p_seed=1e-3, p_tol=1e-3)   # seed scale for element tests (constitutive_model.md §6.2)
SIMPLE = dict(kind="simple_shear", shear_rate=0.01, p0=1e5)


def table1(e0, **kw):
    return material_from_preset("table1", e0=e0, **SEED, **kw)
GAMMA = 0.3


def _case(name, preset, scene, gamma=GAMMA, **mat):
    return dict(name=name, preset=preset, scene=scene, gamma=gamma, mat={**SEED, **mat})


def _ss(p0, rate=0.01):
    return dict(kind="simple_shear", shear_rate=rate, p0=p0)


CASES = (
    [_case(f"Table 1, p0 = {p} MPa, e0 = 0.80", "table1", _ss(p * 1e6), e0=0.80) for p in (1, 2, 5, 20)]
    + [_case("Table 1, p0 = 5 MPa, e0 = 0.80, eps_crt = 0 (e_crt clamped at e_min only)", "table1",
             _ss(5e6), e0=0.80, eps_crt=0.0)]
    + [_case(f"Table 1, 100 kPa, e0 = 0.80, L_xz = {r:g} 1/s", "table1", _ss(1e5, r), e0=0.80)
       for r in (1e-4, 1e-2, 1.0, 1e2, 1e3)]
    + [_case("very loose e0 = 1.20 > e_crt(0) = 0.98", "table1", _ss(1e5), e0=1.20),
       _case("very dense e0 = e_min + 1e-3 = 0.598", "table1", _ss(1e5), e0=0.598),
       _case("e0 = 0.55 < e_min", "table1", _ss(1e5), e0=0.55)]
    + [_case(f"Table 1 c1..c4 x{f}, e0 = 0.80", "table1", _ss(1e5), e0=0.80,
             **{k: v * f for k, v in material_from_preset("table1").items() if k in ("c1", "c2", "c3", "c4")})
       for f in (10, 100)]
)


def run_case(case, n_out=61):
    mat = material_from_preset(case["preset"], **case["mat"])
    sc = case["scene"]
    t_end = case["gamma"] / sc["shear_rate"]
    t0 = time.perf_counter()
    res = integrate_point(mat, sc, t_end, n_out=n_out)
    wall = time.perf_counter() - t0
    s = summary(res, sc)
    fin = s["final"]
    return dict(res=res, wall=wall, summary=s, p_final=fin["p"],
                ratio=fin["sigma_xz"] / fin["p"] if fin["p"] > 0 else float("nan"),
                finite=bool(np.all(np.isfinite(res["sigma"]))), mat=mat)


def table():
    rows = ["| case | p0 (Pa) | p at gamma=0.3 (Pa) | sigma_xz/p | sigma_v,xz (Pa) | cut-offs | finite | wall (s) |",
            "|---|---|---|---|---|---|---|---|"]
    for c in CASES:
        r = run_case(c)
        rows.append(f"| {c['name']} | {c['scene']['p0']:.3g} | {r['p_final']:.4g} | {r['ratio']:.4f} | "
                    f"{r['res']['sigma_v'][-1, 4]:.3g} | {r['res']['n_cutoffs']} | {r['finite']} | {r['wall']:.2f} |")
    return "\n".join(rows)


if __name__ == "__main__":
    print("tau/p at the stationary state (Table 1):", stationary_state(material_from_preset("table1"))["tau_over_p"])
    print(table())
