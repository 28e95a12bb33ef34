"""Checks the XDMF side files of a run as XML against the HDF5 files they describe.

usage: python3 xdmf_check.py FRAMES_DIR
Every fields_NNNN.xmf / particles_NNNN.xmf must parse as XML, have the Xdmf/Domain/Grid
structure ParaView's reader expects, and each HDF DataItem must name a dataset of the .h5 beside
it whose shape is the item's Dimensions; each topology must agree with its attributes' sizes.
"""
import glob
import os
import sys
import xml.etree.ElementTree as ET

import h5py
import numpy as np


def fail(msg):
    print("FAIL:", msg)
    sys.exit(1)


def dims(item):
    return tuple(int(d) for d in item.get("Dimensions").split())


def check_item(path, item, frames):
    if item.get("Format") != "HDF":
        return
    ref = item.text.strip()
    h5name, dataset = ref.split(":", 1)
    h5path = os.path.join(frames, h5name)
    if not os.path.exists(h5path):
        fail("%s: %s does not exist" % (path, h5name))
    with h5py.File(h5path, "r") as f:
        if dataset not in f:
            fail("%s: %s has no %s" % (path, h5name, dataset))
        ds = f[dataset]
        if ds.shape != dims(item):
            fail("%s: %s shape %s, DataItem says %s" % (path, ref, ds.shape, dims(item)))
        kind = {"Float": "f", "UInt": "u", "Int": "i"}[item.get("NumberType")]
        if ds.dtype.kind != kind or ds.dtype.itemsize != int(item.get("Precision")):
            fail("%s: %s is %s, DataItem says %s %s" % (path, ref, ds.dtype,
                                                      item.get("NumberType"), item.get("Precision")))


def check(path, frames, up_axis):
    root = ET.parse(path).getroot()
    if root.tag != "Xdmf" or root.find("Domain") is None:
        fail("%s: not an Xdmf document with a Domain" % path)
    info = {i.get("Name"): i.get("Value") for i in root.findall("Information")}
    if info.get("up_axis") != up_axis:
        fail("%s: up_axis %r, expected %r" % (path, info.get("up_axis"), up_axis))
    grids = [g for g in root.iter("Grid") if g.get("GridType") == "Uniform"]
    if not grids:
        fail("%s: no uniform grid" % path)
    for grid in grids:
        if grid.find("Time") is None:
            fail("%s: grid %s has no Time" % (path, grid.get("Name")))
        topo = grid.find("Topology")
        kind = topo.get("TopologyType")
        if kind == "3DCoRectMesh":
            points = tuple(int(d) for d in topo.get("Dimensions").split())
            cells = tuple(max(p - 1, 1) for p in points)
            geometry = grid.find("Geometry")
            if geometry.get("GeometryType") != "ORIGIN_DXDYDZ" or len(geometry.findall("DataItem")) != 2:
                fail("%s: a co-rectilinear grid needs ORIGIN_DXDYDZ with two items" % path)
        elif kind == "Polyvertex":
            points = (int(topo.get("NumberOfElements")),)
            cells = points
        else:
            fail("%s: unexpected topology %s" % (path, kind))
        for item in grid.iter("DataItem"):
            check_item(path, item, frames)
        for attr in grid.findall("Attribute"):
            size = dims(attr.find("DataItem"))
            want = cells if attr.get("Center") == "Cell" else points
            if attr.get("AttributeType") == "Vector":
                size = size[:-1]
            if size != want:
                fail("%s: attribute %s has %s values for %s %s" % (path, attr.get("Name"), size,
                                                                    attr.get("Center"), want))


def main():
    frames = sys.argv[1]
    up_axis = sys.argv[2] if len(sys.argv) > 2 else "y"
    files = sorted(glob.glob(os.path.join(frames, "*.xmf")))
    kinds = {os.path.basename(f).split("_")[0] for f in files}
    if kinds != {"fields", "particles"}:
        fail("expected fields_NNNN.xmf and particles_NNNN.xmf, found %s" % files)
    for path in files:
        if not os.path.exists(path[:-4] + ".h5"):
            fail("%s has no .h5 beside it" % path)
        check(path, frames, up_axis)
    print("ok: %d XDMF files" % len(files))


main()
