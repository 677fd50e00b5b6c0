"""Validation speed and verdict on every shared mesh."""

import glob
import os
import time

from addon.core.mesh_files import read_off
from addon.core.validate import validate_mesh

NAME = "validate"
DESCRIPTION = "core validation: verdict and seconds per shared mesh"


def load(path):
    """Arrays of a shared mesh without Blender (OFF directly; OBJ/PLY via the bpy importers)."""
    if path.endswith(".off"):
        return read_off(path)
    from addon.blender.mesh_bridge import mesh_arrays
    from headless import scene

    (obj,) = scene.load_meshes(path)
    return mesh_arrays(obj)


def run(args):
    paths = sorted(glob.glob(os.path.join(args.data, "meshes", "*.*")))
    paths += sorted(glob.glob(os.path.join(args.data, "meshes", "bad_input", "*.*")))
    rows = []
    for path in paths:
        V, F = load(path)
        started = time.perf_counter()
        report = validate_mesh(V, F)
        seconds = time.perf_counter() - started
        rows.append([os.path.relpath(path, args.data), report.vertices, report.faces,
                     "accepted" if report.accepted else "refused", report.genus if report.genus is not None else "-",
                     seconds])
    return [{"title": "Validation", "columns": ["mesh", "V", "F", "verdict", "genus", "seconds"], "rows": rows}]
