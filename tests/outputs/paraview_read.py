"""Opens each frame's XDMF side files in ParaView (pvpython --force-offscreen-rendering) and checks
what it reads against the HDF5 files: phi on the cells, particle positions and ids.

usage: pvpython --force-offscreen-rendering paraview_read.py FRAMES_DIR
"""
import glob
import os
import sys

import h5py
import numpy as np
from paraview import servermanager
from paraview.simple import XDMFReader
from vtk.numpy_interface import dataset_adapter as dsa


def fail(msg):
    print("FAIL:", msg)
    sys.exit(1)


def read(path):
    reader = XDMFReader(FileNames=[path])
    reader.UpdatePipeline()
    return servermanager.Fetch(reader)


def blocks(data):
    """The leaf datasets of a (possibly multi-block) output."""
    if data.IsA("vtkMultiBlockDataSet"):
        out = []
        for n in range(data.GetNumberOfBlocks()):
            out += blocks(data.GetBlock(n))
        return out
    return [data]


frames = sys.argv[1]
fields = sorted(glob.glob(os.path.join(frames, "fields_*.xmf")))
particles = sorted(glob.glob(os.path.join(frames, "particles_*.xmf")))
if not fields or len(fields) != len(particles):
    fail("expected one fields and one particles .xmf per frame in %s" % frames)
for path in fields:
    with h5py.File(path[:-4] + ".h5", "r") as f:
        phi = f["phi"][...]
        origin, h = f.attrs["origin"], f.attrs["cell_size"]
    grid = None
    for b in blocks(read(path)):
        if b.GetCellData().GetArray("phi") is not None:
            grid = b
    if grid is None:
        fail("%s: ParaView read no cell array phi" % path)
    values = dsa.WrapDataObject(grid).CellData["phi"]
    if values.shape[0] != phi.size:
        fail("%s: %d phi values, the file has %d" % (path, values.shape[0], phi.size))
    # VTK orders cells x fastest, as the (nz, ny, nx) dataset flattens.
    if not np.array_equal(np.asarray(values), phi.reshape(-1)):
        fail("%s: phi differs from the HDF5 dataset" % path)
    bounds = grid.GetBounds()
    nz, ny, nx = phi.shape
    expect = [origin[0], origin[0] + nx * h, origin[1], origin[1] + ny * h, origin[2], origin[2] + nz * h]
    if not np.allclose(bounds, expect, atol=1e-9):
        fail("%s: bounds %s, expected the grid box %s" % (path, bounds, expect))
for path in particles:
    with h5py.File(path[:-4] + ".h5", "r") as f:
        position, ids = f["position"][...], f["id"][...]
    data = blocks(read(path))[0]
    points = dsa.WrapDataObject(data).Points
    if points is None or points.shape != position.shape:
        fail("%s: ParaView read %s points, the file has %s" % (path, None if points is None else points.shape, position.shape))
    if not np.array_equal(np.asarray(points), position):
        fail("%s: particle positions differ" % path)
    read_ids = dsa.WrapDataObject(data).PointData["id"]
    if not np.array_equal(np.asarray(read_ids).astype(np.uint64), ids):
        fail("%s: particle ids differ" % path)
print("ok: ParaView read %d fields and %d particles files" % (len(fields), len(particles)))
