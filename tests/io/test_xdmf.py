"""run.xdmf parses and names only datasets that exist with the declared shape and type."""
import xml.etree.ElementTree as ET

import h5py
import numpy as np
import pytest

from mpigran.io.xdmf import write_xdmf

_TYPES = {("Float", 4): np.float32, ("Float", 8): np.float64, ("Int", 8): np.int64,
          ("Int", 4): np.int32, ("Char", 1): np.int8}


def _check(run, n_snap, n, dim):
    root = ET.parse(run / "run.xdmf").getroot()
    coll = root.find("Domain/Grid")
    assert coll.get("CollectionType") == "Temporal"
    grids = coll.findall("Grid")
    assert len(grids) == n_snap
    times = [float(g.find("Time").get("Value")) for g in grids]
    assert times == sorted(times)
    for g, t in zip(grids, times):
        topo = g.find("Topology")
        assert topo.get("TopologyType") == "Polyvertex" and int(topo.get("NumberOfElements")) == n
        assert g.find("Geometry").get("GeometryType") == "XYZ"
        conn = topo.findall("DataItem")    # explicit connectivity: ParaView's Xdmf3 readers need it for cells
        assert len(conn) == 1 and conn[0].text.strip().endswith(":/id") and conn[0].get("Dimensions") == str(n)
        items = conn + g.findall("Geometry/DataItem") + g.findall("Attribute/DataItem")
        kinds = {a.get("Name"): a.get("AttributeType") for a in g.findall("Attribute")}
        assert kinds["sigma"] == "Tensor" and kinds["rho"] == "Scalar"
        assert kinds["v3" if dim == 2 else "v"] == "Vector"
        for it in items:
            fname, dset = it.text.strip().split(":")
            shape = tuple(int(s) for s in it.get("Dimensions").split())
            with h5py.File(run / fname, "r") as f:
                assert f.attrs["t"] == t
                assert f[dset].shape == shape, (fname, dset)
                assert f[dset].dtype == _TYPES[(it.get("NumberType"), int(it.get("Precision")))]
        geo = g.find("Geometry/DataItem")
        assert geo.get("Dimensions").split()[1] == "3"


def test_xdmf_2d(run2d):
    _check(run2d, 3, 1000, 2)


def test_xdmf_3d(run3d):
    _check(run3d, 2, 500, 3)


def test_rebuild_matches_incremental_index(run2d):
    before = (run2d / "run.xdmf").read_text()
    write_xdmf(run2d)
    assert (run2d / "run.xdmf").read_text() == before
