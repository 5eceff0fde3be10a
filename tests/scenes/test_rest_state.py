"""At rest means at rest (docs/rest_state.md): the committed column job on 2 ranks."""
import json
import os

import pytest

from helpers import ROOT, mpirun

pytestmark = pytest.mark.mpi


def test_column_does_not_compact(tmp_path):
    """Median void ratio drift after 0.5 s <= 1e-4 per second (the committed job without
    intergranular strain and non-affine viscosity drifts by -3.2e-3 per second, measured)."""
    out = tmp_path / "col"
    mpirun(2, ["run", os.path.join(ROOT, "jobs", "column.toml"), "--quiet", "--set", "time.t_end=1.0",
               "--set", "output.interval=0.1", "--set", f"output.path={out}",
               "--set", "output.plots=false"], timeout=1800)
    with open(out / "summary.json") as fh:
        m = json.load(fh)["measured"]
    print("column rest:", {k: v for k, v in m.items() if "e_" in k or "speed" in k})
    assert abs(m["median_e_drift_per_s"]) <= 1e-4
    assert abs(m["median_e_change"]) <= 1e-4
    assert m["n_at_e_min_cap_end"] == 0
    assert m["median_speed_end_m_s"] <= 5e-5


FIX = ["--set", "material.intergranular_strain=true", "--set", "material.igs_m_R=1",
       "--set", "material.igs_m_T=1", "--set", "numerics.alpha_non_affine=0.5",
       "--set", "numerics.regularise_interval=0"]


def test_collapse_deposit_does_not_compact(tmp_path):
    """Quick grid (10 mm) to 1.5 s: from 0.6 s on the median void ratio changes by <= 0.002 and
    no particle reaches the e_min cap (measured without the fix: -0.0815 and 1 803 capped
    particle-stages; with it: -0.0003 and 0). Median speed at 1.5 s <= 2e-4 m/s (measured
    9.3e-5; 4.2e-3 without the fix), twice the coarse-grid target for the coarser toe."""
    out = tmp_path / "cq"
    mpirun(2, ["run", os.path.join(ROOT, "jobs", "collapse_quick.toml"), "--quiet",
               "--set", "time.t_end=1.5", "--set", f"output.path={out}", "--set", "output.plots=false",
               *FIX], timeout=1800)
    with open(out / "summary.json") as fh:
        s = json.load(fh)
    m = s["measured"]
    print("collapse rest:", {k: v for k, v in m.items() if "e_" in k or "speed" in k or "runout" in k})
    assert abs(m["median_e_change"]) <= 0.002
    assert s["guard_counts"]["cap_e_min"] == 0
    assert m["median_speed_end_m_s"] <= 2e-4


def test_drum_solid_body_does_not_reach_e_min(tmp_path):
    """Coarse drum (dx = 8 mm, omega = 1, 2 s): no particle-stage at the e_min cap with the fix
    (measured 0; without it 12 822 on the same grid, the solid-body zone compacting)."""
    out = tmp_path / "drum"
    mpirun(2, ["run", os.path.join(ROOT, "jobs", "drum_w1.toml"), "--quiet", "--set", "scene.dx=0.008",
               "--set", "time.t_end=2", "--set", f"output.path={out}", "--set", "output.plots=false",
               *FIX[:-2]], timeout=1800)
    with open(out / "summary.json") as fh:
        s = json.load(fh)
    print("drum guards:", s["guard_counts"])
    assert s["guard_counts"]["cap_e_min"] == 0
    assert s["measured"]["first_avalanche_t_s"] is not None
