"""A study completed case by case (issue 18's silo series ran over several sessions): a case
that is not run and whose run folder is gone keeps the last report's record, only if its
settings are the same; ``only`` runs the named cases and nothing else."""
import json

import pytest

from mpigran.validation import study as S

pytestmark = pytest.mark.mpi


def _names(recs, status):
    return [r["case"] for r in recs if r["status"] == status]


def test_records_are_kept_from_the_last_report_when_the_runs_are_gone(tmp_path):
    runs, docs = tmp_path / "runs", tmp_path / "docs"
    cases = S.C.CASES["element"](True)
    first = cases[0]["name"]
    recs, res = S.study("element", True, str(runs), str(docs), only={first})
    assert _names(recs, "completed") == [first]          # only: the others are not run
    assert all(r["status"] == "not run" for r in recs[1:])
    measured = recs[0]["value_measured"]
    # the run folders are gone (another machine): the report keeps the finished case
    for p in sorted(runs.rglob("*"), reverse=True):
        p.unlink() if p.is_file() else p.rmdir()
    recs2, _ = S.study("element", True, str(runs), str(docs), report_only=True)
    assert _names(recs2, "completed") == [first]
    assert recs2[0]["kept"] and recs2[0]["value_measured"] == measured
    assert "completed (kept)" in (docs / "element" / "README.md").read_text()
    # a record whose settings differ from today's case is not kept
    path = docs / "element" / "records.json"
    d = json.loads(path.read_text())
    d["records"][0]["spec"] = dict(d["records"][0]["spec"], sets=["numerics.chi=0.123"])
    path.write_text(json.dumps(d))
    recs3, _ = S.study("element", True, str(runs), str(docs), report_only=True)
    assert _names(recs3, "completed") == []

