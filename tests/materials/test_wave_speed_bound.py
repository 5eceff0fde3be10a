"""The closed-form P-wave speed bound equals the six-rate-evaluation uniaxial modulus."""
import numpy as np

from mpigran.materials.hypoplastic import density_function
from mpigran.materials.params import material_from_preset, pack
from mpigran.materials.unified import p_wave_speed_bound, uniaxial_modulus
from mpigran.materials.voigt import to_33


def test_closed_form_matches_rate_evaluations():
    mat = material_from_preset("table4", e0=0.8966)
    prm = pack(mat)
    rng = np.random.default_rng(1)
    n = 300
    s = np.zeros((n, 6))
    s[:, :3] = -rng.uniform(10, 1000, (n, 3))
    s[:, 3:] = rng.uniform(-100, 100, (n, 3))
    rho = rng.uniform(560, 600, n)
    t = np.empty((3, 3))
    for p in range(n):          # per particle, so a wrong component cannot hide behind the max
        to_33(s[p], t)
        ie = max(abs(density_function(np.trace(t), mat["rho_s"] / rho[p] - 1, prm)), 1.0)
        ref = np.sqrt(uniaxial_modulus(t, ie, prm) / rho[p])
        got = p_wave_speed_bound(s[p:p + 1], rho[p:p + 1], prm)
        assert abs(got - ref) <= 1e-12 * ref
