"""Job resolution: defaults, SI conversion, --set overrides, dump round trip."""
import math
import os
import tomllib

import pytest

from mpigran.jobfile import JobError, dump_toml, load_job, resolve_dict
from mpigran.jobfile.schema import (DERIVED, REQUIRED, SCENE_COMMON, SCENE_KEYS, SECTIONS,
                                    MATERIAL_GRANULAR)
from mpigran.materials.presets import PRESETS

MINIMAL = """\
[scene]
kind = "incline"
dx = 0.002
theta_deg = 27.5

[material]
preset = "table4"
e0 = 0.8966

[time]
t_end = 1
"""


@pytest.fixture
def minimal(tmp_path):
    path = tmp_path / "slope.toml"
    path.write_text(MINIMAL)
    return path


def test_minimal_job_resolves_with_defaults_and_si(minimal, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    job = load_job(minimal)
    t4 = PRESETS["table4"]
    mat = job["material"]
    assert mat["p3"] == pytest.approx(-1.1e-6, rel=1e-12, abs=0)          # 1/kPa -> 1/Pa
    assert mat["q3"] == pytest.approx(t4["q3"] / 1e3, rel=1e-12, abs=0)
    assert mat["alpha_i"] == pytest.approx(math.radians(t4["alpha_i_deg"]))
    assert mat["phi"] == pytest.approx(math.radians(25.0))
    assert mat["alpha_i_deg"] == t4["alpha_i_deg"]                        # degrees kept beside
    assert mat["c4"] == t4["c4"] and mat["model"] == "hypoplastic_bagnold"
    assert job["scene"]["theta"] == pytest.approx(math.radians(27.5))
    assert job["scene"]["h"] == pytest.approx(1.3 * 0.002)
    assert isinstance(job["time"]["t_end"], float)                        # TOML int accepted as float
    assert job["output"]["interval"] == pytest.approx(1.0 / 20)
    assert job["output"]["path"] == os.path.join(str(tmp_path), "runs", "slope")
    assert job["_source"]["name"] == "slope" and job["_source"]["text"] == MINIMAL
    assert job["_warnings"] == []
    # Every schema default with a plain value is filled.
    for section, table in SECTIONS.items():
        for key, spec in table.items():
            if spec.default not in (REQUIRED, DERIVED):
                assert job[section][key] == spec.default, (section, key)
    for key in list(SCENE_COMMON) + list(SCENE_KEYS["incline"]):
        assert key in job["scene"]


def test_preset_keys_are_all_in_schema():
    for name, table in PRESETS.items():
        assert set(table) <= set(MATERIAL_GRANULAR), name


def test_override_in_job_beats_preset(minimal):
    text = MINIMAL.replace('e0 = 0.8966', 'e0 = 0.8966\nk_v = 0.05\np3 = -0.002')
    job = resolve_dict(tomllib.loads(text))
    assert job["material"]["k_v"] == 0.05
    assert job["material"]["p3"] == pytest.approx(-2e-6, rel=1e-12)


def test_set_overrides(minimal, tmp_path):
    out = tmp_path / "elsewhere"
    job = load_job(minimal, sets=["time.t_end=0.25", f"output.path={out}",
                                  "numerics.integrator=kick_drift_kick", 'output.fields=["id", "x"]'])
    assert job["time"]["t_end"] == 0.25
    assert job["output"]["interval"] == pytest.approx(0.25 / 20)   # derived from the new t_end
    assert job["output"]["path"] == str(out)
    assert job["numerics"]["integrator"] == "kick_drift_kick"
    assert job["output"]["fields"] == ["id", "x"]


def test_set_errors(minimal):
    with pytest.raises(JobError, match="section.key=value"):
        load_job(minimal, sets=["t_end=1"])
    with pytest.raises(JobError, match="section.key=value"):
        load_job(minimal, sets=["time.t_end"])
    with pytest.raises(JobError, match=r"\[time\] key 't_ned': unknown key \(did you mean 't_end'\?\)"):
        load_job(minimal, sets=["time.t_ned=1"])
    with pytest.raises(JobError, match=r"\[time\] key 't_end': wrong type"):
        load_job(minimal, sets=["time.t_end=soon"])   # falls back to a string, then fails the type


def test_missing_file(tmp_path):
    with pytest.raises(JobError, match="nope.toml: no such job file"):
        load_job(tmp_path / "nope.toml")


def test_interval_beyond_t_end_warns(minimal):
    job = load_job(minimal, sets=["output.interval=2.0"])
    assert len(job["_warnings"]) == 1 and "[output] key 'interval'" in job["_warnings"][0]


def test_collapse_K0_from_phi():
    d = {"scene": {"kind": "collapse", "dx": 0.005}, "material": {"preset": "collapse", "e0": 0.9},
         "time": {"t_end": 1.0}}
    job = resolve_dict(d)
    assert job["scene"]["K0"] == pytest.approx(1.0 - math.sin(math.radians(22.0)))
    d["scene"]["K0"] = 0.7
    assert resolve_dict(d)["scene"]["K0"] == 0.7
    d["scene"].pop("K0")
    d["material"] = {"preset": "table1", "e0": 0.9}          # no phi_deg in Table 1
    with pytest.raises(JobError, match=r"\[scene\] key 'K0'.*phi_deg"):
        resolve_dict(d)


def test_elastic_material():
    d = {"scene": {"kind": "elastic_pulse", "dx": 0.005}, "material": {"E": 1e6, "rho": 2000},
         "time": {"t_end": 0.01}}
    mat = resolve_dict(d)["material"]
    assert mat == {"preset": None, "model": "elastic", "E": 1e6, "nu": 0.3, "rho": 2000.0}
    d["material"] = {"preset": "elastic", "E": 1e6, "rho": 2000, "nu": 0.5}
    with pytest.raises(JobError, match=r"\[material\] key 'nu': 0.5 out of range \[0, 0.5\)"):
        resolve_dict(d)
    d["material"] = {"preset": "elastic", "E": 1e6, "rho": 2000, "e0": 0.8}
    with pytest.raises(JobError, match=r"key 'e0': key does not apply to model 'elastic'"):
        resolve_dict(d)


def test_dump_round_trip(minimal):
    job = load_job(minimal)
    back = tomllib.loads(dump_toml(job))
    for section in ("scene", "material", "numerics", "time", "output", "parallel", "element", "guard"):
        expect = {k: v for k, v in job[section].items() if v is not None}
        assert back[section] == expect, section
    assert back["_source"]["name"] == "slope"
    # A dump is not a job file: re-loading it must fail, not convert p3 twice.
    with pytest.raises(JobError):
        resolve_dict(back)


def test_dump_escapes_strings(minimal, tmp_path):
    odd = tmp_path / 'we"ird\\dir'
    job = load_job(minimal, sets=[f"output.path={odd}"])
    assert tomllib.loads(dump_toml(job))["output"]["path"] == str(odd)


def test_material_without_preset_needs_every_constant():
    d = {"scene": {"kind": "column", "dx": 0.01, "width": 0.1}, "material": {"e0": 0.9}, "time": {"t_end": 1.0}}
    with pytest.raises(JobError, match=r"\[material\] key 'c1': missing required key \(give it, or a preset\)"):
        resolve_dict(d)
    d["material"] = dict(PRESETS["table1"], e0=0.85)           # the same values spelled out
    spelled = resolve_dict(d)["material"]
    d["material"] = {"preset": "table1", "e0": 0.85}
    assert {k: v for k, v in spelled.items() if k != "preset"} == \
        {k: v for k, v in resolve_dict(d)["material"].items() if k != "preset"}


def test_deprecated_integrator_name_runs_heun_with_a_warning(minimal):
    """issue 15 item 5: kick_drift_kick ran Heun's method; the name stays accepted, with a warning."""
    from mpigran.integrators import SCHEMES, STAGE_SHIFT
    old = load_job(minimal, sets=["numerics.integrator=kick_drift_kick"])
    assert any("'kick_drift_kick' is the deprecated name of 'heun'" in w for w in old["_warnings"])
    new = load_job(minimal, sets=["numerics.integrator=heun"])
    assert not any("integrator" in w for w in new["_warnings"])
    assert SCHEMES["kick_drift_kick"] is SCHEMES["heun"] and STAGE_SHIFT["kick_drift_kick"] == STAGE_SHIFT["heun"]
