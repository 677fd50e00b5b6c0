"""Shared meshes for the benchmarks, as arrays (Blender's importers for OBJ/PLY, ours for OFF)."""

import os

from addon.core.mesh_files import read_off

GENUS0 = ["sphere.obj", "spot_low_resolution.obj", "decimated-knight.off", "cow.off", "bunny.obj",
          "decimated-max.obj", "fandisk.off", "armadillo.obj", "horse.ply"]


def load(path):
    """``(V, F)`` of one mesh file."""
    if path.endswith(".off"):
        return read_off(path)
    from addon.blender.mesh_bridge import mesh_arrays
    from headless import scene

    scene.ensure_addon()
    (obj,) = scene.load_meshes(path)
    return mesh_arrays(obj)


def mesh_path(args, name):
    return os.path.join(args.data, "meshes", name)
