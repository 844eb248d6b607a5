"""The ParaView export read back by VTK's own XML readers: every .vtp of the series parses,
the discs and contacts match the Parquet tables of the same run value for value.

    python3 tests/python/vtk_read.py RUN_DIR     (after `analyze RUN_DIR` and `analyze export-vtk RUN_DIR`)
"""
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import polars as pl
from vtk import vtkXMLPolyDataReader
from vtk.util.numpy_support import vtk_to_numpy

run = Path(sys.argv[1])
vtk_dir = run / "vtk"
particles = pl.read_parquet(run / "analysis" / "particles.parquet")
contacts = pl.read_parquet(run / "analysis" / "contacts.parquet")


def read(path):
    r = vtkXMLPolyDataReader()
    r.SetFileName(str(path))
    r.Update()
    out = r.GetOutput()
    assert out.GetNumberOfPoints() > 0, path
    return out


series = ET.parse(vtk_dir / "discs.pvd").getroot().find("Collection")
entries = series.findall("DataSet")
assert len(entries) == particles["step"].n_unique(), (len(entries), particles["step"].n_unique())
for e in entries:
    poly = read(vtk_dir / e.get("file"))
    step = int(e.get("file").split("_")[1].split(".")[0])
    frame = particles.filter(pl.col("step") == step)
    pd_ = poly.GetPointData()
    ids = vtk_to_numpy(pd_.GetArray("id"))
    assert (ids == frame["id"].to_numpy()).all()
    pts = vtk_to_numpy(poly.GetPoints().GetData())
    assert (pts[:, 0] == frame["x_m"].to_numpy()).all() and (pts[:, 1] == frame["y_m"].to_numpy()).all()
    assert (vtk_to_numpy(pd_.GetArray("radius_m")) == frame["radius_m"].to_numpy()).all()
    vel = vtk_to_numpy(pd_.GetArray("velocity_m_s"))
    assert vel.shape == (frame.height, 3) and (vel[:, 0] == frame["vx_m_s"].to_numpy()).all()
    assert poly.GetNumberOfVerts() == frame.height
    assert abs(float(e.get("timestep")) - frame["sim_time_s"][0]) <= 1e-15 * max(1.0, frame["sim_time_s"][0])

cseries = ET.parse(vtk_dir / "contacts.pvd").getroot().find("Collection").findall("DataSet")
for e in cseries:
    poly = read(vtk_dir / e.get("file"))
    step = int(e.get("file").split("_")[1].split(".")[0])
    frame = contacts.filter(pl.col("step") == step)
    assert poly.GetNumberOfLines() == frame.height
    cd = poly.GetCellData()
    assert (vtk_to_numpy(cd.GetArray("normal_force_n")) == frame["normal_force_n"].to_numpy()).all()
    assert (vtk_to_numpy(cd.GetArray("id_i")) == frame["id_i"].to_numpy()).all()
    walls = vtk_to_numpy(cd.GetArray("is_wall")).astype(bool)
    assert (walls == frame["is_wall"].to_numpy()).all()
print(f"vtk ok: {len(entries)} disc frames, {len(cseries)} contact frames read by vtkXMLPolyDataReader")
