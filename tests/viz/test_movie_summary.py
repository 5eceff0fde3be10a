"""mpigran movie (MP4 through ffmpeg, GIF through Pillow) and the end-of-run summary, whose
figures must be the run's own, read back from summary.json."""
import json
import shutil
import subprocess

import numpy as np
import pytest
from PIL import Image

import mpigran
from conftest import MIN_VARIANCE, pixel_variance
from helpers import PY, ROOT
from mpigran.summary import summary_text
from mpigran.viz.movie import make_movie


def test_gif_has_every_snapshot(collapse_run, tmp_path):
    run_dir, _ = collapse_run
    info = make_movie(str(run_dir), str(tmp_path / "m.gif"), "eta")
    n = len(mpigran.open_run(run_dir))
    im = Image.open(info["path"])
    assert info["format"] == "gif" and im.n_frames == n == info["frames"]
    im.seek(n - 1)
    assert pixel_variance(np.asarray(im.convert("RGB"), dtype=float) / 255) > MIN_VARIANCE


@pytest.mark.skipif(shutil.which("ffmpeg") is None, reason="no ffmpeg (scripts/setup installs it)")
def test_mp4_frames(collapse_run, tmp_path):
    run_dir, _ = collapse_run
    info = make_movie(str(run_dir), str(tmp_path / "m.mp4"), "speed", every=2)
    n = len(mpigran.open_run(run_dir))
    assert info["format"] == "mp4" and info["frames"] == len(range(0, n, 2)) + (0 if (n - 1) % 2 == 0 else 1)
    probe = subprocess.run(["ffprobe", "-v", "error", "-count_frames", "-select_streams", "v:0", "-show_entries",
                            "stream=nb_read_frames", "-of", "csv=p=0", info["path"]], capture_output=True, text=True)
    assert int(probe.stdout.strip()) == info["frames"]
    png = tmp_path / "last.png"
    subprocess.run(["ffmpeg", "-v", "error", "-sseof", "-0.2", "-i", info["path"], "-frames:v", "1", str(png)],
                   check=True)
    assert pixel_variance(np.asarray(Image.open(png).convert("RGB"), dtype=float) / 255) > MIN_VARIANCE


def _expected_collapse(s):
    m = s["measured"]
    gc = s["guard_counts"]
    return [f"run-out {m['runout_final_m']:.3g} m at t = {m['t_end_s']:.3g} s",
            f"(L - L0)/L0 = {m['runout_ratio']:.3g}; Lube 2005: {m['lube_2005_prediction']:.3g} "
            f"({100 * (m['runout_ratio'] / m['lube_2005_prediction'] - 1):+.1f} %)",
            f"height at the wall {m['height_at_wall_final_m']:.3g} m",
            f"tension cut-off {gc['tension_cutoff']}, e capped at e_max {gc['cap_e_max']} / e_min {gc['cap_e_min']}",
            f"{s['steps']} steps, {s['particles']} particles"]


def test_summary_names_the_runs_figures(collapse_run):
    run_dir, stdout = collapse_run
    s = json.loads((run_dir / "summary.json").read_text())
    res = subprocess.run([PY, "-m", "mpigran", "summary", str(run_dir)], cwd=ROOT, capture_output=True,
                         text=True, timeout=60)
    assert res.returncode == 0, res.stderr
    for text in _expected_collapse(s):
        assert text in res.stdout, (text, res.stdout)
    assert f"ParaView: {run_dir / 'run.xdmf'}" in res.stdout and "particles.png" in res.stdout
    # the run printed the same block right after "completed"
    after = stdout.split("completed: ", 1)[1]
    assert res.stdout.strip() in after


def test_summary_incline_drum_references(tmp_path):
    base = {"status": "completed", "t": 3.0, "steps": 10, "particles": 5, "ranks": 2, "wall_time_s": 1.0,
            "guard_counts": {"tension_cutoff": 4, "cap_e_max": 0, "cap_e_min": 1}, "renorm_fallback_last": 2}
    inc = {"surface_speed_sph": 0.2075, "surface_speed_model": 0.2, "surface_speed_paper": 0.31, "mu_ss": 0.4567,
           "L2_error_model": 0.0123, "L2_error_paper": 0.4, "t_steady_s": 1.5, "steady_reached": True,
           "settled_height_m": 0.0298, "mean_density": 1512.0, "mean_speed_final": 0.13, "extra_metric": 7.0}
    drum = {"inclination_deg": 33.0, "paper_inclination_deg": 30.0, "flowing_depth_m": 0.021,
            "paper_depth_m": 0.02, "flowing_depth_eta_m": 0.019, "first_avalanche_t_s": 0.8,
            "first_avalanche_peak_speed": 0.4, "steady_from_s": 1.8, "steady_snapshots": 40}
    for scene, m, want in (("incline", inc, ["surface speed 0.207 m/s; analytic (mu_ss = 0.457): 0.2 m/s (+3.7 %)",
                                             "L2 error of v_x(z): 0.0123", "steady from t = 1.5 s",
                                             "also: extra_metric = 7"]),
                           ("drum", drum, ["surface inclination 33 deg; paper Table 5: 30 deg (+10.0 %)",
                                           "flowing depth 0.021 m; paper Table 5: 0.02 m (+5.0 %)",
                                           "first avalanche at t = 0.8 s"])):
        d = tmp_path / scene
        d.mkdir()
        (d / "summary.json").write_text(json.dumps(dict(base, scene=scene, measured=m)))
        text = summary_text(d)
        for w in want + ["renormalisation fallback 2 particles", "e_min 1"]:
            assert w in text, (w, text)


def test_summary_refuses_a_folder_without_a_run(tmp_path):
    res = subprocess.run([PY, "-m", "mpigran", "summary", str(tmp_path)], cwd=ROOT, capture_output=True,
                         text=True, timeout=60)
    assert res.returncode == 2 and res.stderr.startswith("error: no summary.json in")
    assert "Traceback" not in res.stderr
