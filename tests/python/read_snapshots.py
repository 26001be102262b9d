"""Reads a run's snapshots back with readers that are not the project's: the `vtk` package for
the VTK files and `mcap` with numpy for the snapshots recorded in run.mcap (decoded here from
the format of interfaces/src/snapshot.rs), and compares them. Prints one JSON object.

    python3 read_snapshots.py RUN_DIR
"""
import json
import pathlib
import struct
import sys
import xml.etree.ElementTree as ET

import numpy as np
from mcap.reader import make_reader
import vtk
from vtk.util.numpy_support import vtk_to_numpy


def decode(data):
    assert data[:8] == b"COSIMSNP", "magic"
    fmt, n = struct.unpack_from("<II", data, 8)
    header = json.loads(data[16:16 + n])
    mesh = header["mesh"]
    entries = int(np.prod(mesh["cells"])) if mesh["kind"] == "image" else sum(mesh["lines"])
    values = np.frombuffer(data, dtype="<f8", offset=16 + n)
    arrays, at = {}, 0
    for a in header["arrays"]:
        count = entries * a["components"]
        arrays[a["name"]] = values[at:at + count].reshape(entries, a["components"])
        at += count
    assert at == len(values), "trailing values"
    return header, arrays


def read_vtk(path):
    reader = vtk.vtkXMLImageDataReader() if path.suffix == ".vti" else vtk.vtkXMLPolyDataReader()
    reader.SetFileName(str(path))
    reader.Update()
    return reader.GetOutput()


def main(run):
    run = pathlib.Path(run)
    out = {"snapshots": [], "max_difference": 0.0, "missing": [], "nan": False}
    with open(run / "run.mcap", "rb") as f:
        for _, channel, message in make_reader(f).iter_messages(topics=["/snapshot"]):
            header, arrays = decode(message.data)
            ext = "vti" if header["mesh"]["kind"] == "image" else "vtp"
            path = run / "snapshots" / f"{header['node']}-{header['step']:09d}.{ext}"
            if not path.exists():
                out["missing"].append(str(path))
                continue
            data = read_vtk(path)
            if ext == "vti":
                cells = header["mesh"]["cells"]
                assert list(data.GetDimensions()) == [c + 1 for c in cells], data.GetDimensions()
                fields = data.GetCellData()
            else:
                assert data.GetNumberOfLines() == len(header["mesh"]["lines"])
                points = vtk_to_numpy(data.GetPoints().GetData())
                out["max_difference"] = max(out["max_difference"],
                                            float(np.abs(points - arrays["position"]).max()))
                fields = data.GetPointData()
            for name, values in arrays.items():
                if ext == "vtp" and name == "position":
                    continue
                v = vtk_to_numpy(fields.GetArray(name)).reshape(values.shape)
                if np.isnan(v).any() or np.isnan(values).any():
                    out["nan"] = True
                out["max_difference"] = max(out["max_difference"], float(np.nanmax(np.abs(v - values))))
            if ext == "vti":
                # Where VTK puts each cell: the x-z mean of u_x in each row of cells against the
                # undisturbed Couette flow at the row's height (a wrong cell order mixes rows).
                centres = vtk.vtkCellCenters()
                centres.SetInputData(data)
                centres.Update()
                y = vtk_to_numpy(centres.GetOutput().GetPoints().GetData())[:, 1]
                u = vtk_to_numpy(fields.GetArray("velocity"))[:, 0]
                rows = np.unique(np.round(y, 12))
                means = np.array([u[np.abs(y - r) < 1e-9].mean() for r in rows])
                out["row_heights"] = rows.tolist()
                out["row_mean_u"] = means.tolist()
            time = vtk_to_numpy(data.GetFieldData().GetArray("TimeValue"))[0]
            out["snapshots"].append({"node": header["node"], "step": header["step"],
                                     "time": header["time"], "file_time": float(time),
                                     "file": f"snapshots/{path.name}", "bytes": path.stat().st_size,
                                     "first_velocity": arrays["velocity"][0].tolist()})
    pvd = ET.parse(run / "run.pvd").getroot()
    out["pvd"] = [{"file": d.get("file"), "time": float(d.get("timestep")), "part": int(d.get("part"))}
                  for d in pvd.iter("DataSet")]
    print(json.dumps(out))


if __name__ == "__main__":
    main(sys.argv[1])
