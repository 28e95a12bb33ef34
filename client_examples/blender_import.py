"""Load an nbflip run (a CLI --out directory, or a job's files downloaded into one) into Blender.

    blender -b --factory-startup --python blender_import.py -- RUN_DIR [options]
    blender --python blender_import.py -- RUN_DIR          (interactive)

options:
    --start N       Blender frame of simulation frame 0 (default 1)
    --no-mesh       skip frames/surface_NNNN.obj|ply
    --no-vdb        skip frames/surface_NNNN.vdb
    --save FILE     save the scene as a .blend
    --report FILE   write what was loaded as JSON (objects, frame ranges, world bounds per frame)

What it does:
- frames: simulation frame k (time k / fps) is Blender frame start + k; the scene's fps is the
  run's (RUN_DIR/scene.json); with output.every > 1 a frame's mesh stays up until the next one.
- scale: both are metres; the scene's unit system is set to metric with scale 1.
- axes: Blender is z-up. Each file says which axis is up (OBJ/PLY comment, VDB metadata
  "up_axis"). y-up files are turned by +90 degrees about x, (x, y, z) -> (x, -z, y), the same
  rotation the OBJ importer applies, so the volume and the mesh of one frame line up; z-up files
  (output.up_axis "z") are taken as they are.
- meshes: one object per frame under the collection "nbflip surface", shown only on its frames
  (keyframed visibility, so it renders too).
- volumes: one Volume object "nbflip volume" reading the VDB sequence (grids "surface" and, with
  output.velocity_in_surface, "velocity" for motion blur); with gaps in the numbering
  (output.every > 1) one volume object per frame, keyed like the meshes.
"""
import json
import math
import os
import re
import sys

import bpy
import mathutils

FRAME_FILE = re.compile(r"^surface_(\d+)\.(obj|ply|vdb)$")


def parse_args(argv):
    args = argv[argv.index("--") + 1:] if "--" in argv else []
    opts = {"start": 1, "mesh": True, "vdb": True, "save": None, "report": None, "run": None}
    i = 0
    while i < len(args):
        a = args[i]
        if a == "--start":
            opts["start"] = int(args[i + 1])
            i += 1
        elif a == "--no-mesh":
            opts["mesh"] = False
        elif a == "--no-vdb":
            opts["vdb"] = False
        elif a in ("--save", "--report"):
            opts[a[2:]] = args[i + 1]
            i += 1
        elif opts["run"] is None:
            opts["run"] = a
        else:
            sys.exit("blender_import.py: unexpected argument %r" % a)
        i += 1
    if not opts["run"]:
        sys.exit("usage: blender -b --python blender_import.py -- RUN_DIR [--start N] "
                 "[--no-mesh] [--no-vdb] [--save FILE] [--report FILE]")
    return opts


def frame_files(frames_dir):
    """{ext: [(frame, path)]} sorted by frame."""
    found = {}
    for name in os.listdir(frames_dir):
        m = FRAME_FILE.match(name)
        if m:
            found.setdefault(m.group(2), []).append((int(m.group(1)), os.path.join(frames_dir, name)))
    for files in found.values():
        files.sort()
    return found


def mesh_up_axis(path):
    """The 'up_axis' comment of an OBJ or PLY header ('y' when absent: older runs)."""
    with open(path, "rb") as f:
        for _ in range(16):
            line = f.readline().decode("ascii", "replace").strip()
            m = re.match(r"^(?:#|comment) up_axis ([yz])$", line)
            if m:
                return m.group(1)
            if line == "end_header" or line.startswith(("v ", "f ")):
                break
    return "y"


def key_visibility(obj, first, last):
    """Shown on Blender frames [first, last], hidden elsewhere (viewport and render)."""
    for attr in ("hide_viewport", "hide_render"):
        for frame, hidden in ((first - 1, True), (first, False), (last + 1, True)):
            if frame < 0 and hidden:
                continue
            setattr(obj, attr, hidden)
            obj.keyframe_insert(data_path=attr, frame=frame)
        # Constant interpolation: visibility switches exactly on the frame.
        if obj.animation_data and obj.animation_data.action:
            for fc in obj.animation_data.action.fcurves:
                for kp in fc.keyframe_points:
                    kp.interpolation = "CONSTANT"


def spans(files, last_frame):
    """(frame, path, last frame it stays up) for files written every N frames."""
    out = []
    for n, (frame, path) in enumerate(files):
        until = files[n + 1][0] - 1 if n + 1 < len(files) else max(frame, last_frame)
        out.append((frame, path, until))
    return out


def import_mesh(path):
    before = set(bpy.data.objects)
    up = mesh_up_axis(path)
    if path.endswith(".obj"):
        # Blender's default conversion (forward -Z, up Y) is exactly (x, y, z) -> (x, -z, y).
        if up == "y":
            bpy.ops.wm.obj_import(filepath=path, forward_axis="NEGATIVE_Z", up_axis="Y")
        else:
            bpy.ops.wm.obj_import(filepath=path, forward_axis="Y", up_axis="Z")
    else:
        bpy.ops.import_mesh.ply(filepath=path)
    new = [o for o in bpy.data.objects if o not in before]
    if len(new) != 1:
        raise RuntimeError("%s: expected one object, the importer made %d" % (path, len(new)))
    obj = new[0]
    if path.endswith(".ply") and up == "y":
        # The PLY importer does not convert axes: turn the data as the OBJ importer would.
        obj.data.transform(mathutils.Matrix.Rotation(math.pi / 2, 4, "X"))
    return obj


def vdb_up_axis(path, default):
    """The grid metadata 'up_axis' of a .vdb. Blender's Python does not expose VDB metadata, but
    it is stored uncompressed ahead of the tree: name, type name and value, each a little-endian
    uint32 length and its bytes."""
    with open(path, "rb") as f:
        head = f.read(1 << 16)
    m = re.search(rb"\x07\x00\x00\x00up_axis\x06\x00\x00\x00string\x01\x00\x00\x00([yz])", head)
    return m.group(1).decode() if m else default


def orient_volume(obj, up):
    obj.rotation_euler = (math.pi / 2, 0.0, 0.0) if up == "y" else (0.0, 0.0, 0.0)


def read_scene(run_dir):
    """RUN_DIR/scene.json (fps, duration, up_axis), or {} for a bare frames/ download."""
    try:
        with open(os.path.join(run_dir, "scene.json")) as f:
            return json.load(f)
    except (OSError, ValueError):
        return {}


def world_bounds(obj, depsgraph):
    ev = obj.evaluated_get(depsgraph)
    corners = [ev.matrix_world @ mathutils.Vector(c) for c in ev.bound_box]
    return [[min(c[a] for c in corners) for a in range(3)], [max(c[a] for c in corners) for a in range(3)]]


def main():
    opts = parse_args(sys.argv)
    run_dir = os.path.abspath(opts["run"])
    frames_dir = os.path.join(run_dir, "frames")
    if not os.path.isdir(frames_dir):
        sys.exit("blender_import.py: %s has no frames/ directory" % run_dir)
    scene_json = read_scene(run_dir)
    default_up = scene_json.get("output", {}).get("up_axis", "y")
    files = frame_files(frames_dir)
    fps = float(scene_json.get("time", {}).get("fps", 30))
    duration = float(scene_json.get("time", {}).get("duration", 0))
    all_frames = [f for lst in files.values() for f, _ in lst]
    if not all_frames:
        sys.exit("blender_import.py: no surface_NNNN.obj/.ply/.vdb in %s" % frames_dir)
    last_frame = max(max(all_frames), int(round(duration * fps)))
    start = opts["start"]

    scene = bpy.context.scene
    # --factory-startup's default cube would sit in the liquid.
    cube = bpy.data.objects.get("Cube")
    if cube is not None and cube.type == "MESH" and len(cube.data.vertices) == 8:
        bpy.data.objects.remove(cube)
    scene.render.fps = int(round(fps))
    scene.render.fps_base = scene.render.fps / fps
    scene.frame_start = start
    scene.frame_end = start + last_frame
    scene.unit_settings.system = "METRIC"
    scene.unit_settings.scale_length = 1.0

    report = {"fps": fps, "frame_start": scene.frame_start, "frame_end": scene.frame_end,
              "meshes": [], "volumes": []}

    if opts["mesh"]:
        mesh_files = files.get("obj") or files.get("ply") or []
        collection = bpy.data.collections.new("nbflip surface")
        scene.collection.children.link(collection)
        for frame, path, until in spans(mesh_files, last_frame):
            obj = import_mesh(path)
            for c in obj.users_collection:
                c.objects.unlink(obj)
            collection.objects.link(obj)
            obj.name = "surface_%04d" % frame
            key_visibility(obj, start + frame, start + until)
            report["meshes"].append({"object": obj.name, "frame": frame, "file": path,
                                     "blender_frames": [start + frame, start + until]})

    if opts["vdb"] and files.get("vdb"):
        vdbs = files["vdb"]
        numbers = [f for f, _ in vdbs]
        consecutive = numbers == list(range(numbers[0], numbers[0] + len(numbers)))
        groups = [vdbs] if consecutive else [[v] for v in vdbs]
        for group in groups:
            first = group[0][0]
            bpy.ops.object.volume_import(
                filepath=group[0][1], directory=frames_dir,
                files=[{"name": os.path.basename(p)} for _, p in group],
                use_sequence_detection=len(group) > 1)
            obj = bpy.context.active_object
            volume = obj.data
            if len(group) > 1:
                # File number = Blender frame - frame_start + frame_offset (Blender's volume
                # sequence rule): sim frame k, in surface_k.vdb, at Blender frame start + k.
                volume.is_sequence = True
                volume.frame_start = start + first
                volume.frame_duration = len(group)
                volume.frame_offset = first - 1
                volume.sequence_mode = "CLIP"
                obj.name = "nbflip volume"
            else:
                obj.name = "volume_%04d" % first
                until = dict((f, u) for f, _, u in spans(vdbs, last_frame))[first]
                key_visibility(obj, start + first, start + until)
            orient_volume(obj, vdb_up_axis(group[0][1], default_up))
            report["volumes"].append({"object": obj.name, "first_frame": first,
                                      "files": len(group),
                                      "matrix": [list(r) for r in obj.matrix_basis],
                                      "blender_frames": [start + first, start + group[-1][0]]})

    # Bounds of what is shown on each simulation frame, for checking the alignment.
    report["bounds"] = {}
    ours = {m["object"] for m in report["meshes"]} | {v["object"] for v in report["volumes"]}
    for frame in sorted(set(all_frames)):
        scene.frame_set(start + frame)
        objects = [o for o in scene.objects if o.name in ours and not o.hide_viewport]
        for obj in objects:
            if obj.type == "VOLUME":
                obj.data.grids.load()  # this frame's file, so the bounds are its grids'
        bpy.context.view_layer.update()
        depsgraph = bpy.context.evaluated_depsgraph_get()
        shown = {}
        for obj in objects:
            shown.setdefault(obj.type.lower(), []).append(
                {"object": obj.name, "bounds": world_bounds(obj, depsgraph)})
        report["bounds"][str(frame)] = shown
    scene.frame_set(start)

    if opts["save"]:
        bpy.ops.wm.save_as_mainfile(filepath=os.path.abspath(opts["save"]))
    if opts["report"]:
        with open(opts["report"], "w") as f:
            json.dump(report, f, indent=1)
    print("blender_import.py: %d mesh objects, %d volume objects, frames %d-%d at %g fps"
          % (len(report["meshes"]), len(report["volumes"]), scene.frame_start, scene.frame_end, fps))


if __name__ == "__main__":
    main()
