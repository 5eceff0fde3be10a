"""ParaView view of an mpigran run, copied beside run.xdmf as run_paraview.py (docs/output.md).

    paraview --script=run_paraview.py                 # GUI: the picture at once
    pvbatch run_paraview.py --png out.png [--time T] [--field speed|p|e|rho] [--size 1200x700]
                                                      # headless (xvfb-run -a pvbatch ... without X)

Granular particles (kind 0) are point gaussians of the particle spacing coloured by speed;
walls and imposed particles are a separate grey source. Runs under pvpython/pvbatch only.
"""
import argparse
import json
import os
import sys

from paraview import servermanager as sm
from paraview.simple import (AnnotateTimeFilter, Calculator, ColorBy, GetActiveViewOrCreate,
                             GetColorTransferFunction, GetScalarBar, Render, ResetCamera,
                             SaveScreenshot, Show, Threshold, XDMFReader)

try:
    HERE = os.path.dirname(os.path.abspath(__file__))
except NameError:                                   # some GUI "Run Script" paths give no __file__
    HERE = os.getcwd()
UNITS = {"speed": "m/s", "p": "Pa", "e": "-", "rho": "kg/m^3"}
GREY = [0.6, 0.6, 0.6]


def _fetch(src, t):
    src.UpdatePipeline(t)
    d = sm.Fetch(src)
    return d.GetBlock(0) if d.IsA("vtkCompositeDataSet") else d


def _spacing(d):
    """Median nearest-neighbour distance of up to 400 particles: the disc size (no job needed)."""
    from vtkmodules.vtkCommonCore import vtkIdList
    from vtkmodules.vtkCommonDataModel import vtkStaticPointLocator
    n = d.GetNumberOfPoints()
    if n < 2:
        return 1.0
    loc = vtkStaticPointLocator()
    loc.SetDataSet(d)
    loc.BuildLocator()
    ids, dist = vtkIdList(), []
    for i in range(0, n, max(1, n // 400)):
        p = d.GetPoint(i)
        loc.FindClosestNPoints(2, p, ids)
        q = d.GetPoint(ids.GetId(1) if ids.GetId(0) == i else ids.GetId(0))
        dist.append(sum((a - b) ** 2 for a, b in zip(p, q)) ** 0.5)
    dist.sort()
    return dist[len(dist) // 2] or 1.0


def build(xdmf, field="speed", t=None, size=(1200, 700)):
    reader = XDMFReader(registrationName="run.xdmf", FileNames=[xdmf])   # legacy reader: reads tensors
    reader.UpdatePipelineInformation()
    times = list(reader.TimestepValues) if reader.TimestepValues else [0.0]
    t = times[-1] if t is None else min(times, key=lambda s: abs(s - t))
    vec = "v3" if "v3" in reader.PointData.keys() else "v"
    speed = Calculator(registrationName="speed", Input=reader, ResultArrayName="speed", Function=f"mag({vec})")
    gran = Threshold(registrationName="granular", Input=speed, Scalars=["POINTS", "kind"],
                     LowerThreshold=0, UpperThreshold=0)
    walls = Threshold(registrationName="walls", Input=speed, Scalars=["POINTS", "kind"],
                      LowerThreshold=1, UpperThreshold=2)
    view = GetActiveViewOrCreate("RenderView")
    view.ViewSize = list(size)
    view.ViewTime = t
    view.OrientationAxesVisibility = 0
    gd = _fetch(gran, t)
    radius = 0.5 * _spacing(gd)
    out = {"t": t, "n_points": _fetch(reader, t).GetNumberOfPoints(), "n_granular": gd.GetNumberOfPoints(),
           "gaussian_radius": radius}
    for src, colour in ((walls, None), (gran, field)):
        disp = Show(src, view)
        disp.SetRepresentationType("Point Gaussian")
        disp.ShaderPreset = "Plain circle"
        disp.GaussianRadius = 1.42 * radius       # disc diameter 1.42 dx, as mpigran plot draws it
        if colour is None:
            ColorBy(disp, None)
            disp.AmbientColor = disp.DiffuseColor = GREY
        else:
            ColorBy(disp, ("POINTS", colour))
            lut = GetColorTransferFunction(colour)
            arr = gd.GetPointData().GetArray(colour)
            lo, hi = arr.GetRange(0) if arr is not None else (0.0, 1.0)
            lut.RescaleTransferFunction(lo, hi)
            disp.SetScalarBarVisibility(view, True)
            bar = GetScalarBar(lut, view)
            bar.Title, bar.ComponentTitle = colour, f"({UNITS.get(colour, '')})"
            out["colour_range"] = [lo, hi]
            out["colour_by"] = colour
    stamp = AnnotateTimeFilter(registrationName="time", Input=reader, Format="t = {time:.4f} s")
    Show(stamp, view)
    bounds = gd.GetBounds()
    c = [0.5 * (bounds[0] + bounds[1]), 0.5 * (bounds[2] + bounds[3]), 0.5 * (bounds[4] + bounds[5])]
    flat = bounds[3] - bounds[2] < 1e-12 * max(1.0, bounds[1] - bounds[0])   # 2-D: the x-z plane
    # z is up (gravity along -z): 2-D face on from -y; 3-D from the front, above and to the right
    direction = [0.0, -1.0, 0.0] if flat else [0.5, -1.0, 0.6]
    view.CameraFocalPoint, view.CameraViewUp = c, [0, 0, 1]
    view.CameraPosition = [a + d for a, d in zip(c, direction)]
    if flat:
        view.InteractionMode = "2D"
    ResetCamera(view)
    return view, out


def main(argv):
    ap = argparse.ArgumentParser(prog="run_paraview.py")
    ap.add_argument("--png", help="render to this file and exit (headless)")
    ap.add_argument("--time", type=float, help="time (s); default: the last snapshot")
    ap.add_argument("--field", default="speed", help="colour of the granular particles: speed, p, e, rho")
    ap.add_argument("--size", default="1200x700", help="image size WxH (pixels)")
    ap.add_argument("--xdmf", default=os.path.join(HERE, "run.xdmf"))
    args, _ = ap.parse_known_args(argv)        # the GUI passes its own options
    size = tuple(int(s) for s in args.size.lower().split("x"))
    view, info = build(args.xdmf, args.field, args.time, size)
    Render(view)
    if args.png:
        SaveScreenshot(args.png, view, ImageResolution=list(size))
        print("PVJSON" + json.dumps(info), flush=True)


main(sys.argv[1:])
