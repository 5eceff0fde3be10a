"""Issue 19 item 6: each converted scene's measured figures (summary.json "measured") equal
the serial analysis of before (tests/analysis/legacy_analysis.py, every snapshot read on one
process) on the same run folder; once from the history rows the recorder wrote at the
snapshots, once with the history stripped to what an older mpigran wrote (every snapshot's
figures then computed from its blocks). One rank, quick jobs."""
import os
import shutil

import numpy as np
import pytest

from post_helpers import ROOT, measured, postprocess, reference, report, strip_history, summary

TOL = 1e-12          # relative: sums and means of layers/bins may be summed in another order


def _run(name, sets, path):
    from mpigran.jobfile import load_job
    from mpigran.run import run_job
    job = load_job(os.path.join(ROOT, "jobs", name), [*sets, f"output.path={path}", "output.plots=false"])
    run_job(job, quiet=True)
    return str(path)


def _check(run_dir, tmp_path, min_from_history):
    """New figures (the run's) and the fallback's (stripped history) against the reference."""
    new = measured(run_dir)
    st = summary(run_dir)["postprocess"]
    assert st["snapshot_rows_from_history"] >= min_from_history, st
    cp = str(tmp_path / "stripped")
    shutil.copytree(run_dir, cp)
    strip_history(cp)
    old = reference(run_dir)
    assert "error" not in new, new
    assert report("from the history rows", old, new) <= TOL
    fb, st_fb = postprocess(cp)
    assert st_fb["snapshot_rows_from_history"] == 0 and st_fb["snapshots_computed_from_blocks"] > 0
    assert report("from the snapshot blocks", old, fb) <= TOL
    return old, new


def test_collapse_figures_equal_the_serial_analysis(tmp_path):
    # to 0.65 s: past REST_FROM = 0.6 s, so the rest figures (medians of every snapshot) count
    run = _run("collapse_quick.toml", ["time.t_end=0.65"], tmp_path / "run")
    old, new = _check(run, tmp_path, min_from_history=14)
    assert "median_e_drift_per_s" in new and new["t_rest_s"] is not None


def test_incline_figures_equal_the_serial_analysis(tmp_path):
    run = _run("incline_27_5.toml", ["scene.dx=0.003", "time.t_end=0.5"], tmp_path / "run")
    _check(run, tmp_path, min_from_history=5)


def test_column_figures_equal_the_serial_analysis(tmp_path):
    run = _run("column.toml", ["scene.dx=0.01", "scene.width=0.08", "time.t_end=0.7"], tmp_path / "run")
    old, new = _check(run, tmp_path, min_from_history=7)
    assert "median_e_change" in new


def test_drum_figures_equal_the_serial_analysis(tmp_path):
    """To 1.2 s: no avalanche yet, so the steady period starts at t_on + 1 s = 1.1 s and its
    surface and depth figures count (2 snapshots); every snapshot's surface / depth from the
    recorder's rows equals the serial functions'."""
    import legacy_analysis as legacy
    from mpigran.analysis import drum
    from mpigran.analysis.series import rows_at_snapshots
    from mpigran.io.parallel_reader import open_blocks, read_history_csv
    run = _run("drum_w1.toml", ["scene.dx=0.012", "time.t_end=1.2"], tmp_path / "run")
    old, new = _check(run, tmp_path, min_from_history=2)     # the steady snapshots
    assert new["steady_snapshots"] == 2 and np.isfinite(new["inclination_deg"])
    hist, blocks = read_history_csv(run), open_blocks(run)
    rows = rows_at_snapshots(hist, blocks.steps, blocks.times)
    sec = legacy.open_section(run)
    from post_helpers import job_of
    sc, k_v = job_of(run)["scene"], job_of(run)["material"]["k_v"]
    for i in range(1, len(sec)):
        s = sec[i]
        g = s["kind"] == 0
        a, c, _, _ = legacy.surface_line(s["x"][g, 0], s["x"][g, 1], sc["dx"], sc["radius"])
        z, sp, eta = legacy.depth_profile(s, sc["omega"], k_v, sc["dx"], a, c)
        want = [np.degrees(np.arctan(abs(a))), legacy.first_below(z, sp, "surface"),
                legacy.first_below(z, eta, "max") if len(eta) else np.nan]
        got = [hist[k][rows[i]] for k in drum.SNAPSHOT_COLUMNS]
        assert rows[i] >= 0 and np.allclose(got, want, rtol=TOL, atol=0, equal_nan=True), (i, got, want)


def test_axisymmetric_figures_equal_the_serial_analysis(tmp_path):
    run = _run("collapse3d_axisymmetric_quick.toml", ["time.t_end=0.05", "output.interval=0.025"],
               tmp_path / "run")
    _check(run, tmp_path, min_from_history=4)


def test_run_shorter_than_the_recorder_interval_is_post_processed(tmp_path):
    """A 3-step run writes no history row (the recorder samples every 10 steps), so no
    history.csv: its figures come from the snapshots (before: 'post-processing failed:
    FileNotFoundError ... history.csv' and no figures)."""
    from mpigran.jobfile import resolve_dict
    from mpigran.run import run_job
    path = tmp_path / "col"
    run_job(resolve_dict({"scene": {"kind": "column", "dx": 0.01, "height": 0.05, "width": 0.1,
                                    "h_over_dx": 2.0, "wall_layers": 4},
                          "material": {"preset": "table4", "e0": 0.8966},
                          "time": {"t_end": 1.0, "max_steps": 3},
                          "output": {"path": str(path), "plots": False}}, name="short"), quiet=True)
    assert not (path / "history.csv").exists()
    m = measured(str(path))
    assert "error" not in m, m
    assert m["max_speed"] >= 0.0 and "median_speed_end_m_s" in m
    # the analyses that read time series from the history see empty series, not a KeyError
    for job in ("collapse_quick.toml", "drum_w1.toml"):
        run = _run(job, ["time.max_steps=3"], tmp_path / job)
        assert "error" not in measured(run), (job, measured(run))
