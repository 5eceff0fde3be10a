"""Every jobs/bad/*.toml is refused with a message naming the key and the problem."""
import pathlib

import pytest

from mpigran.jobfile import JobError, load_job

BAD = pathlib.Path(__file__).resolve().parents[2] / "jobs" / "bad"

# file stem -> fragments the message must contain (where: section/key; what: the problem)
EXPECT = {
    "unknown_key_typo": ("[material] key 'c5'", "unknown key", "did you mean 'c4'"),
    "unknown_section": ("unknown section [materal]", "did you mean [material]"),
    "wrong_type": ("[scene] key 'dx'", "wrong type", "expected float", "string"),
    "wrong_type_bool": ("[material] key 'bagnold'", "wrong type", "expected bool", "integer"),
    "h_over_dx_range": ("[scene] key 'h_over_dx'", "3.5 out of range (1, 3]"),
    "negative_t_end": ("[time] key 't_end'", "-1.0 out of range (0, inf)"),
    "e0_below_emin": ("[material] key 'e0'", "below e_min = 0.597"),
    "e0_above_emax": ("[material] key 'e0'", "above e_max = 1.1"),
    "geometry_too_small": ("[scene] key 'width'", "geometry smaller than one particle"),
    "periodic_too_short": ("[scene] key 'size'", "periodic length", "0.0104 m"),
    "malformed": ("malformed TOML", "line 5"),
    "unknown_preset": ("[material] key 'preset'", "'table3' is not one of"),
    "unknown_integrator": ("[numerics] key 'integrator'", "'rk4' is not one of"),
    "p_seed_p_tol": ("[material] key 'p_seed'", "3*p_seed = 0.9 Pa <= p_tol = 1 Pa"),
    "rankine_without_phi": ("[material] key 'tension_cutoff'", "needs the friction angle", "phi_deg"),
    "igs_damping_without_igs": ("[material] key 'igs_damping'", "needs intergranular_strain = true"),
    "stick_without_friction": ("[numerics] key 'wall_stick_stiffness'", "needs a Coulomb wall"),
    "unknown_output_field": ("[output] key 'fields'", "'stress' is not one of"),
    "missing_required": ("[scene] key 'theta_deg'", "missing required key"),
    "missing_kind": ("[scene] key 'kind'", "missing required key"),
    "unknown_scene_kind": ("[scene] key 'kind'", "'inclined' is not one of", "did you mean 'incline'"),
    "scene_key_of_other_kind": ("[scene] key 'theta_deg'", "unknown key for scene kind 'collapse'",
                                "it is a key of incline"),
    "wall_layers_thin": ("[scene] key 'wall_layers'", "thinner than the kernel support"),
    "top_level_key": ("top-level key 'dx'", "outside any section", "[scene]"),
    "elastic_key_granular": ("[material] key 'E'", "does not apply to model 'hypoplastic_bagnold'"),
}


def test_every_bad_job_has_an_expectation():
    stems = {p.stem for p in BAD.glob("*.toml")}
    assert len(stems) >= 12
    assert stems == set(EXPECT)


@pytest.mark.parametrize("stem", sorted(EXPECT))
def test_bad_job_message(stem):
    path = BAD / f"{stem}.toml"
    with pytest.raises(JobError) as info:
        load_job(path)
    msg = str(info.value)
    assert msg.startswith(f"{path}: ")            # names the file
    for fragment in EXPECT[stem]:
        assert fragment in msg, (fragment, msg)

