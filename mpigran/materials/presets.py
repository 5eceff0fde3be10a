"""Material parameter presets of the paper (docs/method/constitutive_model.md §9), in job-file units.

Units as entered in job files: c1..c4, e_min, p1, p2, q1, q2 dimensionless;
p3, q3 in 1/kPa (converted once to 1/Pa when the job is resolved, see
``mpigran.jobfile``); k_v in Pa s^2 (= kg/m); alpha_i_deg, phi_deg in degrees;
rho_s in kg/m^3. ``phi_deg`` is the paper's quoted friction angle (used only
by the paper's analytic incline target, docs/method/scenes.md §3).
"""

TABLE1 = dict(c1=-50.0, c2=-629.6, c3=-629.6, c4=1220.8, e_min=0.597,
              p1=0.53, p2=0.45, p3=-0.0018, q1=1.0, q2=-0.4, q3=-0.0001,
              k_v=0.01, alpha_i_deg=35.0, rho_s=2650.0)  # rho_s assumed (quartz); the paper gives none

TABLE2 = dict(c1=-50.0, c2=-746.6, c3=-746.6, c4=1855.1, e_min=0.563,
              p1=0.65, p2=0.55, p3=-0.11, q1=1.0, q2=-0.24, q3=-0.013,
              k_v=0.0065, alpha_i_deg=27.0, rho_s=1095.0)  # k_v of the e=0.908 sample (Table 3)

TABLE4 = dict(c1=-66.7, c2=-832.9, c3=-832.9, c4=1594.5, e_min=0.597,
              p1=0.53, p2=0.45, p3=-0.0011, q1=1.0, q2=-0.4, q3=-0.0001,
              k_v=0.1, alpha_i_deg=33.0, phi_deg=25.0, rho_s=1095.0)

# Pile collapse (docs/method/scenes.md §4): Table 4 with c1..c4 of the phi = 22 deg set.
COLLAPSE = dict(TABLE4, c1=-50.0, c2=-832.1, c3=-832.1, c4=2369.9, phi_deg=22.0)

PRESETS = {"table1": TABLE1, "table2": TABLE2, "table4": TABLE4, "collapse": COLLAPSE}

# Keys converted from job units to SI when the job is resolved.
PER_KPA_KEYS = ("p3", "q3")          # 1/kPa -> 1/Pa: multiply by 1e-3
DEGREE_KEYS = ("alpha_i_deg", "phi_deg")

# Defaults of the [material] guard keys (docs/jobfile.md): the job schema's defaults and
# the ones ``params.material_from_preset`` fills in, so there is one table of them.
# e0 has none (every job states it).
MATERIAL_DEFAULTS = dict(p_tol=1.0, p_seed=1.0, eps_crt=1e-3, e_max=1.5, gasified_trace=10.0,
                         bagnold=True, intergranular_strain=False)
