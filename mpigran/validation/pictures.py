"""The particle picture of a scene's finest case, embedded in its validation README beside the
plots: drawn from the case's run folder when it is on disk, else the picture drawn earlier is
kept (a --report-only rebuild on a machine without the run folders)."""
from __future__ import annotations

import json
import os

PICTURE = "particles.png"
CAPTION = "particles.json"          # which case, time and field the picture shows
FIELD = {"collapse": "eta", "drum": "eta"}    # the paper's Figs. 12 and 20 colour by eta; else speed


def finest_case(records):
    ok = [r for r in records if r["status"] == "completed" and r["knob"] in ("dx", "dgamma")]
    return min(ok, key=lambda r: r["value"]) if ok else None


def scene_picture(scene, records, root, docs_dir):
    """The caption dict {case, t, field, file} of the picture to embed, or None."""
    from ..io.reader import snapshot_files
    fin = finest_case(records)
    caption = os.path.join(docs_dir, CAPTION)
    run_dir = os.path.join(root, scene, fin["case"]) if fin is not None and root else None
    if run_dir is not None and snapshot_files(run_dir):
        from ..viz.fields import PlotError
        from ..io.reader import open_run
        from ..viz.pictures import middle_slice, plot_snapshot
        run = open_run(run_dir)
        cut = middle_slice(run) if run.read(0, ["x"])["x"].shape[1] == 3 else None   # 3-D: one y layer
        info = None
        for field in dict.fromkeys((FIELD.get(scene, "speed"), "speed")):   # e.g. a run without L: no eta
            try:
                info = plot_snapshot(run_dir, os.path.join(docs_dir, PICTURE), field, slice_=cut)
                break
            except PlotError:
                continue
        if info is not None:
            with open(caption, "w") as fh:
                json.dump({"case": fin["case"], "t": info["t"], "field": info["field"], "file": PICTURE}, fh,
                          indent=1)
    if os.path.exists(os.path.join(docs_dir, PICTURE)) and os.path.exists(caption):
        with open(caption) as fh:
            return json.load(fh)
    return None
