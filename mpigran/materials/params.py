"""Resolved material dict -> one flat float64 parameter array for the kernels.

Kernels take ``prm`` (``float64[NPARAM]``) indexed by the ``I_*`` constants,
so no Python object enters a hot loop. Units are SI (docs/method.md §1): p3, q3
in 1/Pa (the paper's 1/kPa times 1e-3), so the exponent stress measure is
s = |tr T| in Pa (docs/method/constitutive_model.md §3) and p3*s, q3*s are the paper's values.
"""
from __future__ import annotations

import math

import numpy as np

from . import presets
from .presets import MATERIAL_DEFAULTS

(I_C1, I_C2, I_C3, I_C4, I_EMIN, I_P1, I_P2, I_P3, I_Q1, I_Q2, I_Q3,
 I_KV, I_TAN_AI, I_RHO_S, I_E0, I_P_TOL, I_P_SEED, I_EPS_CRT, I_E_MAX,
 I_GAS_TRACE, I_BAGNOLD, I_IGS, I_IGS_R, I_IGS_MR, I_IGS_MT, I_IGS_BR,
 I_IGS_CHI, I_IGS_DAMP, I_IGS_DAMP_TAU) = range(29)
NPARAM = 29

# The guard keys' defaults (docs/method/constitutive_model.md §6.5) are the job schema's
# (presets.MATERIAL_DEFAULTS). e0 has no default: slot I_E0 holds the job's initial void
# ratio for reference (no kernel reads it; the void ratio comes from rho), NaN without one.

REQUIRED = ("c1", "c2", "c3", "c4", "e_min", "p1", "p2", "p3", "q1", "q2",
            "q3", "k_v", "alpha_i", "rho_s")


def pack(material: dict) -> np.ndarray:
    """Resolved (SI) material dict -> float64[NPARAM]."""
    missing = [k for k in REQUIRED if k not in material]
    if missing:
        raise KeyError(f"material lacks {missing}")
    m = {**MATERIAL_DEFAULTS, **material}
    if not 3.0 * m["p_seed"] > m["p_tol"]:
        # docs/method/constitutive_model.md §6.2: otherwise the seed state is cut again at once.
        raise ValueError(f"need 3*p_seed > p_tol (p_seed={m['p_seed']}, p_tol={m['p_tol']})")
    prm = np.zeros(NPARAM)
    for idx, key in ((I_C1, "c1"), (I_C2, "c2"), (I_C3, "c3"), (I_C4, "c4"),
                     (I_EMIN, "e_min"), (I_P1, "p1"), (I_P2, "p2"), (I_P3, "p3"),
                     (I_Q1, "q1"), (I_Q2, "q2"), (I_Q3, "q3"), (I_KV, "k_v"),
                     (I_RHO_S, "rho_s"), (I_P_TOL, "p_tol"),
                     (I_P_SEED, "p_seed"), (I_EPS_CRT, "eps_crt"),
                     (I_E_MAX, "e_max"), (I_GAS_TRACE, "gasified_trace")):
        prm[idx] = float(m[key])
    if m["intergranular_strain"]:      # materials/intergranular.py
        prm[I_IGS] = 1.0
        for idx, key in ((I_IGS_R, "igs_R"), (I_IGS_MR, "igs_m_R"), (I_IGS_MT, "igs_m_T"),
                         (I_IGS_BR, "igs_beta_r"), (I_IGS_CHI, "igs_chi")):
            prm[idx] = float(m[key])
        prm[I_IGS_DAMP] = float(m.get("igs_damping", 0.0))   # s; 0: off (intergranular.py)
        f_c = float(m.get("igs_damping_cutoff", 0.0))          # Hz -> the filter's time, s; 0: none
        prm[I_IGS_DAMP_TAU] = 1.0 / (2.0 * math.pi * f_c) if f_c > 0.0 else 0.0
    prm[I_E0] = float(m["e0"]) if "e0" in m else math.nan
    prm[I_TAN_AI] = math.tan(float(m["alpha_i"]))
    prm[I_BAGNOLD] = 1.0 if m["bagnold"] else 0.0
    return prm


def material_from_preset(name: str, **overrides) -> dict:
    """Resolved SI material dict from a preset of ``presets.PRESETS``.

    Converts p3, q3 from 1/kPa to 1/Pa and alpha_i_deg to radians (as the job
    loader does); ``overrides`` are SI values of the resolved dict (e.g.
    ``e0=0.89, p_seed=1e-3, c1=-500``) and are applied last.
    """
    src = dict(presets.PRESETS[name])
    mat = {k: v for k, v in src.items() if k not in presets.DEGREE_KEYS}
    for k in presets.PER_KPA_KEYS:
        mat[k] = src[k] * 1e-3
    mat["alpha_i"] = math.radians(src["alpha_i_deg"])
    if "phi_deg" in src:
        mat["phi"] = math.radians(src["phi_deg"])
    mat.update(MATERIAL_DEFAULTS)
    mat.update(overrides)
    return mat
