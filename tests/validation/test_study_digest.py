"""A validation record is current only for the job file contents it ran (study.job_digest): a
job edited since (a key changed, the case's --sets the same) is run again, not reused or kept."""
import json

from mpigran.validation import study as S


def test_a_record_of_other_job_contents_is_not_kept():
    """A kept record carries the sha256 of the job file it ran; a record older than the digest is
    matched by its settings alone."""
    case = S.C.CASES["element"](True)[0]
    rec = {"case": case["name"], "status": "completed", "spec": case}
    assert S._kept([dict(rec, job_sha256=S.job_digest(case))], case)["kept"]
    assert S._kept([rec], case)["kept"]                       # legacy: no digest
    assert S._kept([dict(rec, job_sha256="0" * 64)], case) is None


def test_a_run_folder_of_other_job_contents_is_not_reused(tmp_path):
    """run_case reuses a finished folder only if its digest is today's; report_only then says
    "not run" instead of presenting the stale figures."""
    case = S.C.CASES["element"](True)[0]
    out = tmp_path / "element" / case["name"]
    out.mkdir(parents=True)
    (out / "case.json").write_text(json.dumps(case))
    (out / "summary.json").write_text(json.dumps({"status": "completed", "ranks": 2, "particles": 1,
                                                  "steps": 1, "wall_time_s": 1.0, "measured": {}}))
    (out / S.DIGEST).write_text("0" * 64 + "\n")
    assert S.run_case("element", case, str(tmp_path), report_only=True)["status"] == "not run"
    (out / S.DIGEST).write_text(S.job_digest(case) + "\n")
    r = S.run_case("element", case, str(tmp_path), report_only=True)
    assert r["resumed"] and r["job_sha256"] == S.job_digest(case)
