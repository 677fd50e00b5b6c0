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


def decimated(path, vertices):
    """``(V, F)`` of the mesh file at ``path`` reduced to exactly ``vertices`` vertices by
    Blender's Decimate modifier (edge collapse, triangulated): a real surface at the size a goal
    is stated for. ValueError when the result has another vertex count or is not closed genus 0."""
    import bpy

    from addon.blender.mesh_bridge import mesh_arrays
    from addon.core.validate import validate_mesh
    from headless import scene

    scene.ensure_addon()
    (obj,) = scene.load_meshes(path)
    modifier = obj.modifiers.new("Decimate", "DECIMATE")
    modifier.ratio, modifier.use_collapse_triangulate = vertices / len(obj.data.vertices), True
    V, F = mesh_arrays(obj, bpy.context.evaluated_depsgraph_get())
    report = validate_mesh(V, F)
    if len(V) != vertices or not report.accepted:
        raise ValueError(f"decimating {os.path.basename(path)} gave {len(V)} vertices, not {vertices}"
                         + ("" if report.accepted else f", and {report.reason}"))
    return V, F


def mesh_path(args, name):
    return os.path.join(args.data, "meshes", name)
