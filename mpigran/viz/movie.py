"""Movie of a run's snapshots: MP4 through ffmpeg (Debian's, installed by scripts/setup), else a
GIF through Pillow; one view and one colour range over all frames, the time in each title."""
from __future__ import annotations

import os
import shutil

from .fields import PlotError
from .pictures import Frames, open_picture


def _writer(out, fps):
    """(writer, path): MP4 when ffmpeg is present and no GIF was asked for, else GIF."""
    from matplotlib import animation
    if out is None:
        out = "movie.mp4"
    want_gif = out.lower().endswith(".gif")
    if not want_gif and shutil.which("ffmpeg"):
        return animation.FFMpegWriter(fps=fps, bitrate=-1, codec="h264",
                                      extra_args=["-pix_fmt", "yuv420p"]), out
    return animation.PillowWriter(fps=fps), os.path.splitext(out)[0] + ".gif"


def make_movie(run_dir, out=None, field_name="speed", every=1, fps=10, slice_=None, dpi=100):
    """Write the movie; returns {path, frames, format, colorbar_range}. Two passes over the
    snapshots (range and view, then frames) so memory holds one snapshot at a time."""
    from ..io.reader import open_run
    run = open_run(run_dir)
    if every < 1:
        raise PlotError(f"--every {every}: must be at least 1")
    frames = Frames(run, field_name, slice_)
    idx = list(range(0, len(run), every))
    if idx[-1] != len(run) - 1:
        idx.append(len(run) - 1)                  # the final state is always the last frame
    pic, (lo, hi) = open_picture(frames, idx)
    if out is None:
        base = run_dir if os.path.isdir(run_dir) else os.path.dirname(run_dir)
        out = os.path.join(base, f"movie_{frames.name}.mp4")
    writer, path = _writer(out, fps)
    try:
        with writer.saving(pic.fig, path, dpi):
            for i in idx:
                pic.draw(frames(i))
                writer.grab_frame()
        cbar = pic.colorbar_range()
    finally:
        pic.close()
    return {"path": path, "frames": len(idx), "format": os.path.splitext(path)[1][1:],
            "colorbar_range": list(cbar), "value_range": [lo, hi]}
