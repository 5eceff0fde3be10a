"""The 3-D scenes of the validation study (issue 17 item 5), without a physics run: their case
lists (names, knobs, cheapest first), every case's job + overrides through the job loader and the
scene set-up as `mpigran check` does (no particle is made), the 2-D reference runs being the 3-D
jobs but for the dimension, and the metrics and comparisons on synthetic summaries."""
import math

import pytest

from mpigran.jobfile.load import JobError, load_job, parse_set
from mpigran.scenes import SceneError, setup_scene
from mpigran.validation import cases as C
from mpigran.validation.__main__ import summary_table
from mpigran.validation.study import analyse, write_docs

SCENES_3D = ("incline3d", "collapse3d", "axisymmetric", "drum3d")
# the keys a 2-D reference run may differ in from its 3-D case (the 3-D-only geometry, where it runs)
DIM_KEYS = {"scene.dim", "scene.span", "scene.channel_width", "scene.side_walls", "output.path"}
STEP_COST_3D = 6.0      # a 3-D particle-step costs ~6 2-D ones at h/dx 2 (docs/method/scenes.md §9)


def _cases(scene, quick):
    return C.CASES[scene](quick)


def _check(case):
    """The case's job resolved with its overrides and its scene set up: what `mpigran check` does."""
    job = load_job(f"{C.TOP}/{case['job']}", case["sets"])
    return job, setup_scene(job)


def test_case_lists():
    names = {sc: [c["name"] for c in _cases(sc, False)] for sc in SCENES_3D}
    assert names["incline3d"] == ["2d_theta27_5_dx10", "2d_theta27_5_dx15", "2d_theta27_5_dx20",
                                  "theta27_5_dx10", "theta27_5_dx15", "theta27_5_dx20"]
    assert names["collapse3d"] == ["2d_dx0.01", "2d_dx0.005", "2d_dx0.004", "dx0.01", "dx0.005", "dx0.004"]
    assert names["axisymmetric"] == ["a1_dx0.01", "a1_dx0.00625", "a0_5_dx0.005", "a1_dx0.005", "a2_dx0.005"]
    assert names["drum3d"] == ["2d_w1_dx0.012", "2d_w1_dx0.008", "2d_w1_dx0.006", "w1_dx0.012", "w1_dx0.008",
                               "w1_dx0.006"]
    quick = {sc: [c["name"] for c in _cases(sc, True)] for sc in SCENES_3D}
    assert quick == {"incline3d": ["2d_theta27_5_dx10", "theta27_5_dx10"], "collapse3d": ["2d_dx0.01", "dx0.01"],
                     "axisymmetric": ["a1_dx0.01_hdx1.3"], "drum3d": ["2d_w1_dx0.012", "w1_dx0.012"]}
    for sc in SCENES_3D:
        for quick_ in (False, True):
            cs = _cases(sc, quick_)
            assert len({c["name"] for c in cs}) == len(cs)
            for c in cs:
                assert c["knob"] in ("dx", C.REF2D) and c["ranks"] == 2
                if c["knob"] == "dx" and sc in C.VS_2D:     # every 3-D case has its 2-D run at the same dx
                    ref = next(r for r in cs if r["name"] == C.ref2d_name(c["name"]))
                    assert ref["knob"] == C.REF2D and ref["value"] == c["value"]


@pytest.mark.parametrize("scene", SCENES_3D)
@pytest.mark.parametrize("quick", [False, True])
def test_every_case_is_a_valid_job_whose_overrides_land(scene, quick):
    """Each --set reaches a key of the resolved job with its value (a typo would be refused or lost),
    the job's dimension is the case's, and its dx is the case's value."""
    for c in _cases(scene, quick):
        job, sc = _check(c)
        for item in c["sets"]:
            section, key, value = parse_set(item)
            assert job[section][key] == value, (c["name"], item)
        assert job["scene"]["dim"] == (2 if c["knob"] == C.REF2D else 3), c["name"]
        assert math.isclose(job["scene"]["dx"], c["value"]), c["name"]
        assert sc.n_global > 0


@pytest.mark.parametrize("quick", [False, True])
def test_cheapest_first(quick):
    """The study runs the cases in order (a session may stop it): estimated cost, particles x
    simulated time / dx (the step ~ dx) x the 3-D step factor, never falls."""
    for scene in SCENES_3D:
        cost = []
        for c in _cases(scene, quick):
            job, sc = _check(c)
            t = job["time"]["t_end"] + job["scene"].get("settle_time", 0.0)
            cost.append(sc.n_global * t / job["scene"]["dx"] * (STEP_COST_3D if job["scene"]["dim"] == 3 else 1.0))
        assert cost == sorted(cost), (scene, [c["name"] for c in _cases(scene, quick)], cost)


@pytest.mark.parametrize("scene", sorted(C.VS_2D))
def test_2d_reference_is_the_3d_job_but_for_the_dimension(scene):
    def flat(d, pre=""):
        out = {}
        for k, v in d.items():
            if not k.startswith("_"):
                out.update(flat(v, f"{pre}{k}.") if isinstance(v, dict) else {pre + k: v})
        return out
    cs = {c["name"]: c for c in _cases(scene, False)}
    for name, c in cs.items():
        if c["knob"] != "dx":
            continue
        a, b = flat(_check(c)[0]), flat(_check(cs[C.ref2d_name(name)])[0])
        assert {k for k in set(a) | set(b) if a.get(k) != b.get(k)} <= DIM_KEYS, name


def test_channel_is_the_shortest_periodic_width():
    """The channel's width is 8 dx at h/dx 2: one dx less is refused, naming the key."""
    for c in _cases("collapse3d", False):
        if c["knob"] != "dx":
            continue
        job, _ = _check(c)
        w = job["scene"]["channel_width"]
        assert job["scene"]["side_walls"] == "periodic" and math.isclose(w / c["value"], 8.0)
        with pytest.raises((JobError, SceneError), match="channel_width"):
            _check(dict(c, sets=c["sets"] + [f"scene.channel_width={w - c['value']!r}"]))


def _rec(scene, case, knob, dx, measured, status="completed"):
    """A study record of a synthetic summary, as study._record makes it."""
    summ = {"measured": measured, "scene_info": {"omega": 1.0}}
    err, val, ref, unit = C.metric(scene, summ)
    return {"case": case, "knob": knob, "value": dx, "status": status, "error": err, "value_measured": val,
            "reference": ref, "unit": unit, "measured": measured, "wall_time_s": 100.0 * dx ** -1, "ranks": 2,
            "particles": 1000, "steps": 1000, "chi": 1.0, "regularise_interval": 0,
            "extras": C.extras(scene, {"job": ""}, summ, "/nonexistent", {"scene": {"theta_deg": 27.5, "g": 9.81}})}


def test_axisymmetric_runout_against_lube_2004():
    for a, ref in ((0.5, 0.62), (1.0, 1.24), (2.0, 1.6 * math.sqrt(2.0))):
        err, val, r, _ = C.metric("axisymmetric", {"measured": {"aspect_ratio": a, "runout_ratio": 1.1 * ref}})
        assert r == pytest.approx(ref) and val == pytest.approx(1.1 * ref) and err == pytest.approx(0.1)
    m = {"aspect_ratio": 1.0, "runout_ratio": 1.5, "height_over_r0": 0.7, "runout_sector_spread": 0.02,
         "t_rest_s": 0.4}
    # the a = 1 dx series converging at first order to 1.5 (Richardson), a = 2 alone
    recs = [_rec("axisymmetric", f"a1_dx{dx:g}", "dx", dx, dict(m, runout_ratio=1.5 + 10.0 * dx))
            for dx in (0.01, 0.00625, 0.005)]
    recs.append(_rec("axisymmetric", "a2_dx0.005", "dx", 0.005, dict(m, aspect_ratio=2.0, runout_ratio=2.5)))
    res = analyse("axisymmetric", recs)
    assert res["a1_runout_ratio_richardson"] == pytest.approx(1.5)
    assert res["a1_runout_ratio"] == pytest.approx(1.55) and res["a2_lube_2004"] == pytest.approx(1.6 * 2 ** 0.5)
    assert recs[-1]["extras"][C.AZIMUTHAL_SPREAD][0] == 0.02
    rows = summary_table({"axisymmetric": (recs, res)}).splitlines()[2:]
    assert sum("| 3-D: (r_inf - r0)/r0" in r for r in rows) == 2          # a1 at 5 mm, a2
    assert any(C.AZIMUTHAL_SPREAD in r for r in rows) and any("h_inf / r0" in r for r in rows)


def _incline(L2, v):
    return {"L2_error_model": L2, "surface_speed_sph": v, "surface_speed_model": 0.258}


def test_incline3d_against_the_2d_layer_and_the_target():
    H = C.job_file(C.INCLINE3D_JOB)["scene"]["height"]
    recs = []
    for n, L2_3, L2_2 in ((10, 0.06, 0.05), (15, 0.03, 0.025), (20, 0.015, 0.012)):
        recs.append(_rec("incline3d", f"2d_theta27_5_dx{n}", C.REF2D, H / n, _incline(L2_2, 0.25)))
        recs.append(_rec("incline3d", f"theta27_5_dx{n}", "dx", H / n, _incline(L2_3, 0.25 * 1.004)))
    res = analyse("incline3d", recs)
    fine = recs[-1]
    assert fine["error"] == 0.015 and res["target_met"] is True
    speed = fine["extras"]["surface speed (m/s) vs the 2-D layer at the same dx"]
    assert speed[1] == 0.25 and speed[2] == pytest.approx(0.004)
    assert fine["extras"]["L2 vs the model-consistent profile: 3-D / the 2-D layer at the same dx"] == (0.015, 0.012, None)
    assert res["theta27_5_errors_coarse_to_fine"] == [0.06, 0.03, 0.015]
    assert res["2d_theta27_5_errors_coarse_to_fine"] == [0.05, 0.025, 0.012]     # the 2-D line of the plot
    fine["measured"]["L2_error_model"] = fine["error"] = 0.025
    assert analyse("incline3d", recs)["target_met"] is False
    assert analyse("incline3d", recs[:4])["target_met"] is None                   # H/20 not run yet


def _pile(runout, height=0.098, t_rest=0.41):
    return {"runout_final_m": runout, "height_at_wall_final_m": height, "t_rest_s": t_rest}


def test_collapse3d_runout_against_the_2d_pile_and_richardson():
    recs = []
    for dx in (0.01, 0.005, 0.004):             # both series first order in dx, towards 0.34 and 0.341
        recs.append(_rec("collapse3d", f"2d_dx{dx:g}", C.REF2D, dx, _pile(0.34 - 5.0 * dx)))
        recs.append(_rec("collapse3d", f"dx{dx:g}", "dx", dx, _pile(0.341 - 5.0 * dx, t_rest=0.40)))
    res = analyse("collapse3d", recs)
    r3 = recs[-1]
    assert r3["reference"] == pytest.approx(0.32) and r3["error"] == pytest.approx(0.001 / 0.32)
    assert res["runout_richardson_3d"] == pytest.approx(0.341) and res["runout_richardson_2d"] == pytest.approx(0.34)
    assert res["runout_richardson_3d_vs_2d"] == pytest.approx(0.001 / 0.34)
    assert r3["extras"]["time to rest (s) vs the 2-D pile at the same dx"] == pytest.approx((0.40, 0.41, 0.01 / 0.41))
    assert "time to rest (s)" not in r3["extras"] and "time to rest (s)" in recs[-2]["extras"]
    assert r3["extras"]["final run-out (m) vs the 3-D Richardson value"][1] == pytest.approx(0.341)
    assert res["target_met"] is True
    row = summary_table({"collapse3d": (recs, res)}).splitlines()[2]
    assert "collapse3d (dx0.004)" in row and "| 0.32 | 0.321 |" in row
    recs[-1]["measured"]["runout_final_m"] = recs[-1]["value_measured"] = 0.33     # 3.1 % long
    assert analyse("collapse3d", recs)["target_met"] is False


def test_drum3d_within_the_2d_scatter():
    def drum(depth, inc, std=0.004, inc_std=1.0):
        return {"flowing_depth_m": depth, "inclination_deg": inc, "flowing_depth_std": std,
                "inclination_std": inc_std, "steady_snapshots": 30}
    recs = [_rec("drum3d", "2d_w1_dx0.012", C.REF2D, 0.012, drum(0.053, 27.0)),
            _rec("drum3d", "w1_dx0.012", "dx", 0.012, drum(0.050, 27.5))]
    res = analyse("drum3d", recs)
    ex = recs[1]["extras"]
    assert recs[1]["error"] == pytest.approx(0.003 / 0.053) and recs[1]["reference"] == 0.053
    assert ex["|depth 3-D - 2-D| / the 2-D run's scatter (std)"][0] == pytest.approx(0.75)
    assert ex["|inclination 3-D - 2-D| / the 2-D run's scatter (std)"][0] == pytest.approx(0.5)
    assert ex["surface inclination (deg) vs the 2-D drum at the same dx"][2] == pytest.approx(0.5 / 27.0)
    assert res["target_met"] is True
    recs[1]["measured"]["flowing_depth_m"] = 0.045                               # 2 std off
    assert analyse("drum3d", recs)["target_met"] is False


def test_reports_of_3d_scenes_with_and_without_finished_cases(tmp_path):
    """A scene's README and the summary with synthetic finished cases; and with none: "not run"."""
    recs = [_rec("drum3d", "2d_w1_dx0.012", C.REF2D, 0.012, {"flowing_depth_m": 0.053, "inclination_deg": 27.0,
                                                               "flowing_depth_std": 0.004, "inclination_std": 1.0}),
            _rec("drum3d", "w1_dx0.012", "dx", 0.012, {"flowing_depth_m": 0.05, "inclination_deg": 27.5})]
    res = analyse("drum3d", recs)
    write_docs("drum3d", recs, res, str(tmp_path), False)
    text = (tmp_path / "drum3d" / "README.md").read_text()
    assert "w1: depth difference from the 2-D drum at the same dx, coarse to fine" in text
    assert "issue 17's target" in text
    pending = [{"case": c["name"], "knob": c["knob"], "value": c["value"], "status": "not run"}
               for c in _cases("incline3d", True)]
    res0 = analyse("incline3d", pending)
    write_docs("incline3d", pending, res0, str(tmp_path), True)
    assert "Incomplete study" in (tmp_path / "incline3d" / "README.md").read_text()
    rows = summary_table({"incline3d": (pending, res0), "drum3d": (recs, res)}).splitlines()[2:]
    assert rows[0].startswith("| incline3d |") and "| not run |" in rows[0]
    assert any(r.startswith("| drum3d (w1_dx0.012) |") for r in rows)
