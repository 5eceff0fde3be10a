"""pvbatch pv_default_show.py RUN.xdmf OUT.png: what a user gets on opening run.xdmf -- the
default reader (OpenDataFile picks Xdmf3ReaderS), a default Show() -- plus the cell count of the
legacy XDMFReader. Prints PVJSON {reader: {n_points, n_cells}, "default_reader": name}."""
import json
import sys

from paraview import servermanager as sm
from paraview.simple import (GetActiveViewOrCreate, OpenDataFile, Render, ResetCamera, SaveScreenshot, Show,
                             XDMFReader)

xdmf, png = sys.argv[1], sys.argv[2]
out = {}
legacy = XDMFReader(FileNames=[xdmf])
default = OpenDataFile(xdmf)
for name, r in (("XDMFReader", legacy), ("default", default)):
    r.UpdatePipelineInformation()
    t = r.TimestepValues[-1] if r.TimestepValues else 0.0
    r.UpdatePipeline(t)
    d = sm.Fetch(r)
    d = d.GetBlock(0) if d.IsA("vtkCompositeDataSet") else d
    out[name] = {"n_points": d.GetNumberOfPoints(), "n_cells": d.GetNumberOfCells()}
out["default_reader"] = default.GetXMLName()
view = GetActiveViewOrCreate("RenderView")
view.ViewSize = [400, 300]
view.OrientationAxesVisibility = 0           # the image holds the data only
view.ViewTime = default.TimestepValues[-1] if default.TimestepValues else 0.0
out["representation"] = str(Show(default, view).Representation)
ResetCamera(view)
Render(view)
SaveScreenshot(png, view, ImageResolution=[400, 300])
print("PVJSON" + json.dumps(out), flush=True)
