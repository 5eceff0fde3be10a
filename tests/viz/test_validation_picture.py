"""Validation READMEs embed the particle picture of the scene's finest case when its run folder
is on disk, keep an earlier picture when the run folders are gone, and embed none otherwise."""
import json
import shutil

from conftest import assert_not_blank, inside_axes, png_facts
from mpigran.validation.study import write_docs


def _records():
    rec = {"knob": "dx", "status": "completed", "ranks": 1, "particles": 600, "steps": 1, "wall_time_s": 1.0,
           "value_measured": 0.3, "reference": 0.3, "error": 0.0, "extras": {}}
    return [dict(rec, case="dx0.02", value=0.02), dict(rec, case="dx0.01", value=0.01),
            dict(rec, case="dx0.005", value=0.005, status="failed")]


def test_finest_case_picture(collapse_run, tmp_path):
    run_dir, _ = collapse_run
    root, docs = tmp_path / "runs", tmp_path / "docs"
    (root / "collapse").mkdir(parents=True)
    shutil.copytree(run_dir, root / "collapse" / "dx0.01")          # the finest completed case
    write_docs("collapse", _records(), {}, str(docs), True, str(root))
    readme = (docs / "collapse" / "README.md").read_text()
    assert "![particles: dx0.01](particles.png)" in readme and "coloured by eta" in readme
    pixels, meta = png_facts(docs / "collapse" / "particles.png")
    assert meta["field"] == "eta"
    assert_not_blank(inside_axes(pixels, meta))
    assert json.loads((docs / "collapse" / "particles.json").read_text())["case"] == "dx0.01"
    shutil.rmtree(root)                                          # --report-only elsewhere: kept
    write_docs("collapse", _records(), {}, str(docs), True, str(root))
    assert "![particles: dx0.01](particles.png)" in (docs / "collapse" / "README.md").read_text()


def test_no_run_folders_no_picture(tmp_path):
    write_docs("collapse", _records(), {}, str(tmp_path / "docs"), True, str(tmp_path / "none"))
    readme = (tmp_path / "docs" / "collapse" / "README.md").read_text()
    assert "particles.png" not in readme and "![work-precision](work_precision.png)" in readme


def test_element_case_without_kind(tmp_path):
    """Element blocks write no `kind` (the quick study's element README failed on it): every
    particle is coloured."""
    import subprocess
    from helpers import PY, ROOT
    run = tmp_path / "runs" / "element" / "e0890_dg0.0001"
    subprocess.run([PY, "-m", "mpigran", "run", "jobs/simple_shear_e0890.toml", "--quiet", "--set",
                    f"output.path={run}", "--set", "time.t_end=1.0"], cwd=ROOT, check=True, timeout=300)
    recs = [dict(r, case="e0890_dg0.0001", knob="dgamma", value=1e-4) for r in _records()[:1]]
    write_docs("element", recs, {}, str(tmp_path / "docs"), True, str(tmp_path / "runs"))
    assert "![particles: e0890_dg0.0001](particles.png)" in (tmp_path / "docs" / "element" / "README.md").read_text()
    pixels, meta = png_facts(tmp_path / "docs" / "element" / "particles.png")
    assert_not_blank(inside_axes(pixels, meta))
