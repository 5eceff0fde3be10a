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


def test_collapse_deposit_does_not_compact(tmp_path):
    """The committed quick collapse (10 mm) to 1.5 s: from 0.6 s on the median void ratio changes
    by <= 0.002 and no particle reaches the e_min cap (measured with the job before the rest-state
    keys: -0.0815 and 1 803 capped particle-stages; with them: -0.0004 and 0). Median speed at
    1.5 s <= 2e-4 m/s (measured 1.3e-4; before 4.2e-3), twice the coarse-grid target for the
    coarser toe. The run-out changes by <= 0.3 dx = 3 mm (the 4 mm job's 1 mm target is 0.25 dx;
    measured 1.53 mm with the committed e_max = 0.98 (1 rank), 2.09 mm with 1.13; 14.2 mm with
    e_max = 1.5, the session-11 job, where surface grains at that cap slid down the face;
    docs/rest_state.md §3)."""
    out = tmp_path / "cq"
    mpirun(2, ["run", os.path.join(ROOT, "jobs", "collapse_quick.toml"), "--quiet",
               "--set", "time.t_end=1.5", "--set", f"output.path={out}", "--set", "output.plots=false"],
           timeout=1800)
    with open(out / "summary.json") as fh:
        s = json.load(fh)
    m = s["measured"]
    print("collapse rest:", {k: v for k, v in m.items() if "e_" in k or "speed" in k or "runout" in k})
    assert abs(m["median_e_change"]) <= 0.002
    assert s["guard_counts"]["cap_e_min"] == 0
    assert m["median_speed_end_m_s"] <= 2e-4
    assert abs(m["runout_change_after_rest_from_m"]) <= 3e-3


def test_default_collapse_comes_to_rest(tmp_path):
    """The default job (jobs/collapse_coarse.toml, dx 4 mm) to 1.5 s, issue 14's own targets:
    from 0.6 s on the run-out changes by <= 1 mm, the median void ratio by <= 0.002, no
    particle reaches the e_min cap, and the median speed at 1.5 s is <= 1e-4 m/s. Measured with
    the committed job (e_max 0.98, 1 rank): 0.0001 mm, -0.00015, 0, 2.6e-5 m/s (e_max 1.13:
    -0.003 mm, -0.00023, 0, 3.4e-5 m/s; session 11's job, e_max 1.5: 0.57 mm); on the no-slip floor without the stick spring (session 10's job) the run-out
    grew by 7.26 mm, with a one-particle tip coasting (docs/rest_state.md §3)."""
    out = tmp_path / "cc"
    mpirun(2, ["run", os.path.join(ROOT, "jobs", "collapse_coarse.toml"), "--quiet",
               "--set", "time.t_end=1.5", "--set", "output.interval=0.1", "--set", f"output.path={out}",
               "--set", "output.plots=false"], timeout=1800)
    with open(out / "summary.json") as fh:
        s = json.load(fh)
    m = s["measured"]
    print("default collapse rest:", {k: v for k, v in m.items() if "e_" in k or "speed" in k or "runout" in k})
    assert m["rest_t_from_s"] == pytest.approx(0.6)
    assert abs(m["runout_change_after_rest_from_m"]) <= 1e-3
    assert abs(m["median_e_change"]) <= 0.002
    assert s["guard_counts"]["cap_e_min"] == 0
    assert m["median_speed_end_m_s"] <= 1e-4


def test_drum_solid_body_does_not_compact(tmp_path):
    """The committed drum (omega = 1) on a coarse grid (dx = 8 mm, 2 s): no particle-stage at the
    e_min cap, and the zone turning with the drum keeps the void ratio it settled with within
    0.01 (measured with the job before the rest-state keys and the ramp: 12 822 capped
    particle-stages, solid zone 0.8927 -> 0.7015; with them: 0 and 0.8966 -> 0.8945)."""
    out = tmp_path / "drum"
    mpirun(2, ["run", os.path.join(ROOT, "jobs", "drum_w1.toml"), "--quiet", "--set", "scene.dx=0.008",
               "--set", "time.t_end=2", "--set", f"output.path={out}", "--set", "output.plots=false"],
           timeout=1800)
    with open(out / "summary.json") as fh:
        s = json.load(fh)
    m = s["measured"]
    print("drum guards:", s["guard_counts"], {k: v for k, v in m.items() if "solid" in k})
    assert s["guard_counts"]["cap_e_min"] == 0
    assert m["first_avalanche_t_s"] is not None
    assert m["solid_zone_particles"] > 100
    assert abs(m["solid_zone_median_e_change"]) <= 0.01


def test_layer_below_its_friction_angle_stops(tmp_path):
    """26 deg, below the model's stationary friction (mu_ss = tan 26.3 deg), on a coarse grid
    (H/15, 1.2 s): with the floor carrying the layer's shear gradient (numerics.wall_shear =
    "gravity", as the committed incline jobs) the layer stops, mean speed <= 1 mm/s (the
    issue's arrest criterion); without it the same run keeps flowing, because the floor
    delivered the first rows' shear, ~2h short (docs/rest_state.md §3)."""
    speed = {}
    for shear in ("gravity", "none"):
        out = tmp_path / shear
        mpirun(2, ["run", os.path.join(ROOT, "jobs", "incline_26.toml"), "--quiet", "--set", "scene.dx=0.002",
                   "--set", "time.t_end=1.2", "--set", f"numerics.wall_shear={shear}",
                   "--set", f"output.path={out}", "--set", "output.plots=false"], timeout=1800)
        with open(out / "summary.json") as fh:
            speed[shear] = json.load(fh)["measured"]["mean_speed_final"]
    print("26 deg, H/15, mean speed at 1.2 s:", speed)
    assert speed["gravity"] <= 1e-3
    assert speed["none"] > 3 * speed["gravity"] and speed["none"] > 2e-3
