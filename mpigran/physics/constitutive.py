"""Material adapters: from particle fields to the material kernels.

Each adapter offers ``update(p)`` (dsigma_h/dt and the total stress sigma of
the owned particles from their L), ``after_stage(p)`` (guards applied after
each integrator stage) and the speeds the time step needs. Kernels are
imported lazily so a scene compiles only its own material.
"""
from __future__ import annotations

import math

import numpy as np



class ElasticMaterial:
    """Isotropic linear elasticity, Jaumann rate (verification material)."""

    def __init__(self, mat):
        from ..materials.elastic import elastic_moduli
        self.K, self.G = elastic_moduli(mat)
        self.rho_ref = mat["rho"]
        self.counts = {}

    def update(self, p):
        from ..materials.elastic import elastic_rates
        elastic_rates(p.owned("sigma_h"), p.owned("L"), self.K, self.G, p.owned("dsigma_h"))
        p.owned("sigma")[...] = p.owned("sigma_h")

    def after_stage(self, p):
        p.owned("sigma")[...] = p.owned("sigma_h")      # total stress at the updated state

    def wave_speed(self, p):
        rho = p.owned("rho")
        rmin = rho.min() if len(rho) else self.rho_ref
        return float(np.sqrt((self.K + 4.0 * self.G / 3.0) / rmin))

    def stiffness_rate(self, p):
        return 0.0

    def relaxation_time(self):
        return math.inf

    def viscosity(self, p):
        return 0.0


class GranularMaterial:
    """Hypoplastic frictional stress + Bagnold collisional stress (docs/method/constitutive_model.md)."""

    def __init__(self, mat):
        from ..materials.params import pack
        self.mat = mat
        self.prm = pack(mat)
        self.rho_s = mat["rho_s"]
        # Void-ratio caps (constitutive_model.md §6.4): e <= e_max, and e >= e_min (counted).
        self.rho_min = mat["rho_s"] / (1.0 + mat["e_max"])
        self.rho_max = mat["rho_s"] / (1.0 + mat["e_min"])
        self.counts = {"tension_cutoff": 0, "cap_e_max": 0, "cap_e_min": 0}
        self.igs = bool(mat["intergranular_strain"])
        # "rankine" keeps the major compression of a stretched point (docs/rest_state.md)
        self.k_a = None
        if mat["tension_cutoff"] == "rankine":
            s = math.sin(mat["phi"])
            self.k_a = (1.0 - s) / (1.0 + s)
            self.counts["cutoff_seed_resets"] = 0
        if self.igs:
            self.counts["igs_clipped"] = 0
        # small-strain damping: instantaneous (a viscous time-step limit) or low-passed (a state)
        self.damping = self.igs and mat.get("igs_damping", 0.0) > 0.0
        self.filtered = self.damping and mat.get("igs_damping_cutoff", 0.0) > 0.0
        self._no_damp = np.zeros((0, 6))
        self._sv_buf = None
        self.sigma_v = None
        # the kernels of this material, looked up once (twice per step each); importing
        # compiles nothing: Numba compiles or loads a kernel at its first call
        from ..materials import hypoplastic, unified
        from . import particle_loops
        self._update = unified.constitutive_update_igs if self.igs else unified.constitutive_update
        self._viscous_part = particle_loops.viscous_part
        self._caps = particle_loops.cap_density_and_total_stress
        self._cutoff = hypoplastic.apply_tension_cutoff if self.k_a is None else hypoplastic.apply_rankine_cutoff
        self._p_tol, self._p_seed = mat["p_tol"], mat["p_seed"]
        if self.igs:
            from ..materials.intergranular import clip_intergranular
            self._clip_igs, self._igs_R = clip_intergranular, mat["igs_R"]

    def update(self, p):
        own = p.owned
        if self.igs:
            if self.filtered:
                sd, dsd = own("sdamp"), own("dsdamp")
            else:
                sd = dsd = self._no_damp
            self._update(own("sigma_h"), own("igs"), sd, own("L"), own("rho"), self.rho_s, self.prm,
                         own("dsigma_h"), own("digs"), dsd, own("sigma"))
        else:
            self._update(own("sigma_h"), own("L"), own("rho"), self.rho_s, self.prm,
                         own("dsigma_h"), own("sigma"))
        # sigma_v of this evaluation, so that after the update the total stress can be
        # rebuilt from the new sigma_h (outputs then show sigma at t^{n+1}, not mid-step)
        n = p.n_owned
        if self._sv_buf is None or len(self._sv_buf) < n:
            self._sv_buf = np.empty((n + n // 4 + 16, 6))
        self.sigma_v = self._sv_buf[:n]
        self._viscous_part(own("sigma"), own("sigma_h"), self.sigma_v)

    def after_stage(self, p):
        own, counts = p.owned, self.counts
        if self.k_a is None:
            counts["tension_cutoff"] += int(self._cutoff(own("sigma_h"), self._p_tol, self._p_seed))
        else:
            clipped, reset = self._cutoff(own("sigma_h"), self._p_tol, self._p_seed, self.k_a)
            counts["tension_cutoff"] += int(clipped + reset)
            counts["cutoff_seed_resets"] += int(reset)
        sv = self.sigma_v
        rebuild = sv is not None and len(sv) == p.n_owned     # else: no evaluation yet, caps only
        n_lo, n_hi = self._caps(own("rho"), self.rho_min, self.rho_max, own("sigma_h"),
                                sv if rebuild else own("sigma_h"), own("kind"), own("sigma"), rebuild)
        counts["cap_e_max"] += int(n_lo)
        counts["cap_e_min"] += int(n_hi)
        if self.igs:
            counts["igs_clipped"] += int(self._clip_igs(own("igs"), self._igs_R))

    def relaxation_time(self):
        """The low-passed damping's filter time (s; the explicit step must stay below it), or inf."""
        if not self.filtered:
            return math.inf
        from ..materials.params import I_IGS_DAMP_TAU
        return float(self.prm[I_IGS_DAMP_TAU])

    def wave_speed(self, p):
        from ..materials.unified import p_wave_speed_bound
        if p.n_owned == 0:
            return 0.0
        return float(p_wave_speed_bound(p.owned("sigma_h"), p.owned("rho"), self.prm))

    def stiffness_rate(self, p):
        """max_k |c_k| ||D||: the stress ODE's explicit limit (docs/method/time_stepping.md §4)."""
        from ..materials.unified import max_stiffness_rate
        if p.n_owned == 0:
            return 0.0
        return float(max_stiffness_rate(p.owned("L"), self.prm))

    def viscosity(self, p):
        """max kinematic viscosity (m^2/s) of the stresses that are not integrated: Bagnold's
        nu = 2 k_v sqrt(J2) / rho, and the small-strain damping's bound (igs_damping)."""
        if p.n_owned == 0:
            return 0.0
        nu = 0.0
        if self.mat["bagnold"]:
            from .particle_loops import max_kinematic_viscosity
            nu = float(max_kinematic_viscosity(p.owned("L"), p.owned("rho"), self.mat["k_v"]))
        if self.damping and not self.filtered:
            from ..materials.intergranular import damping_viscosity
            nu = max(nu, float(damping_viscosity(p.owned("sigma_h"), p.owned("igs"), p.owned("rho"),
                                                 self.prm)))
        return nu


def make_material(scene, mat):
    if scene.material == "elastic":
        return ElasticMaterial(mat)
    return GranularMaterial(mat)
