"""pvbatch pv_check.py RUN.xdmf: load every time step with ParaView's XDMF reader, print JSON."""
import json
import sys

from paraview import servermanager as sm
from paraview.simple import XDMFReader
from vtk.numpy_interface import dataset_adapter as dsa

reader = XDMFReader(FileNames=[sys.argv[1]])
reader.UpdatePipelineInformation()
times = list(reader.TimestepValues) if reader.TimestepValues else []
out = []
for t in times:
    reader.UpdatePipeline(t)
    data = sm.Fetch(reader)
    if data.IsA("vtkCompositeDataSet"):
        data = data.GetBlock(0)
    w = dsa.WrapDataObject(data)
    arrays = {k: list(w.PointData[k].shape) for k in w.PointData.keys()}
    pts = w.Points
    out.append({"t": t, "n_points": int(data.GetNumberOfPoints()), "arrays": arrays,
                "rho_first": float(w.PointData["rho"][0]), "x_last": [float(c) for c in pts[-1]]})
print("PVJSON" + json.dumps(out))
