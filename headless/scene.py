"""Bring meshes into the current Blender session and find the add-on's operators.

bpy is imported in the functions that use it, so the harness parses its arguments and runs the
commands that need no Blender (``decode``, ``batch``) without loading it (about a second).
"""

import atexit
import contextlib
import os
import sys

from .errors import Refused

MESH_SUFFIXES = (".obj", ".ply", ".stl", ".off", ".blend")
AXES_AS_IN_FILE = {"forward_axis": "Y", "up_axis": "Z"}  # Blender's identity axis setting


def ensure_addon():
    """Register OctaWave from this source tree unless an installed copy is already active."""
    import bpy

    if hasattr(bpy.types, "OCTAWAVE_OT_validate"):
        return
    import addon

    addon.register()
    # The Blender 4.2 bpy module segfaults at exit while Python-defined classes are still
    # registered, so unregister first there; a Blender binary cleans up by itself (and
    # unregistering from atexit can crash it).
    from .launch import in_blender_binary

    if not in_blender_binary():
        atexit.register(addon.unregister)


def empty_scene():
    import bpy

    bpy.ops.wm.read_homefile(use_empty=True)


def load_meshes(path):
    """Import a mesh file (or open a .blend) and select what it holds.

    The importers are set so coordinates and vertex order match the file: identity axes,
    no vertex merging, no splitting by groups.

    Returns
    -------
    list of bpy.types.Object
        The mesh objects to work on; the first one is active.
    """
    import bpy

    if _checked_suffix(path) == ".blend":
        try:
            bpy.ops.wm.open_mainfile(filepath=path)
        except RuntimeError as error:
            raise Refused(f"cannot open {os.path.basename(path)}: {_first_line(error)}") from None
        objects = [o for o in bpy.context.selected_objects if o.type == "MESH"]
        objects = objects or [o for o in bpy.context.scene.objects if o.type == "MESH"]
    else:
        empty_scene()
        objects = [o for o in import_mesh_file(path) if o.type == "MESH"]
    if not objects:
        raise Refused(f"{os.path.basename(path)} holds no mesh")
    select(objects)
    return objects


def import_mesh_file(path):
    """Import a mesh file into the current scene as :func:`load_meshes` does; the new objects."""
    import bpy

    suffix = _checked_suffix(path)
    if suffix == ".blend":
        raise Refused(f"{os.path.basename(path)}: a .blend cannot be added to a scene; give a mesh file")
    before = set(bpy.data.objects)
    try:
        with quiet_stdout():
            _import(path, suffix)
    except RuntimeError as error:
        raise Refused(f"cannot read {os.path.basename(path)}: {_first_line(error)}") from None
    objects = [o for o in bpy.data.objects if o not in before]
    meshes = [o for o in objects if o.type == "MESH"]
    if suffix == ".obj" and meshes:
        _refuse_dropped_obj_vertices(path, meshes)
    return objects


def single_mesh(objects, path, role):
    """The one mesh object of ``objects`` (imported from ``path``), or Refused saying ``role``."""
    meshes = [o for o in objects if o.type == "MESH"]
    if len(meshes) != 1:
        raise Refused(f"{os.path.basename(path)} holds {len(meshes)} meshes; {role}")
    return meshes[0]


def _checked_suffix(path):
    if not os.path.isfile(path):
        raise Refused(f"no such file: {path}")
    suffix = os.path.splitext(path)[1].lower()
    if suffix not in MESH_SUFFIXES:
        raise Refused(f"unsupported file type '{suffix}' for {os.path.basename(path)} (use {', '.join(MESH_SUFFIXES)})")
    return suffix


def select(objects):
    """Select exactly ``objects`` and make the first one active."""
    import bpy

    for obj in bpy.context.view_layer.objects:
        obj.select_set(False)
    for obj in objects:
        obj.select_set(True)
    bpy.context.view_layer.objects.active = objects[0]


def _import(path, suffix):
    import bpy

    if suffix == ".obj":
        bpy.ops.wm.obj_import(filepath=path, use_split_objects=False, use_split_groups=False,
                              validate_meshes=False, **AXES_AS_IN_FILE)
    elif suffix == ".ply":
        bpy.ops.wm.ply_import(filepath=path, merge_verts=False, import_colors="NONE", **AXES_AS_IN_FILE)
    elif suffix == ".stl":
        bpy.ops.wm.stl_import(filepath=path, use_facet_normal=False, use_scene_unit=False,
                              global_scale=1.0, **AXES_AS_IN_FILE)
    elif suffix == ".off":
        from addon.core.mesh_files import MeshFileError, read_off
        from addon.blender.mesh_bridge import new_mesh_object

        try:
            V, F = read_off(path)
        except MeshFileError as error:
            raise Refused(str(error)) from None
        new_mesh_object(bpy.context, os.path.splitext(os.path.basename(path))[0], V, F)


def _refuse_dropped_obj_vertices(path, objects):
    """Blender's OBJ importer drops vertices that no face uses; OctaWave must not."""
    with open(path, "rb") as handle:
        data = b"\n" + handle.read()
    in_file = data.count(b"\nv ") + data.count(b"\nv\t")
    imported = sum(len(o.data.vertices) for o in objects)
    if in_file != imported:
        raise Refused(f"{os.path.basename(path)}: {in_file - imported} loose vertices (in no face); "
                      "remove them so every vertex belongs to the surface")


@contextlib.contextmanager
def quiet_stdout():
    """Silence what Blender's C importers print on file descriptor 1 ("Read …", timings)."""
    sys.stdout.flush()
    saved = os.dup(1)
    devnull = os.open(os.devnull, os.O_WRONLY)
    try:
        os.dup2(devnull, 1)
        yield
    finally:
        os.dup2(saved, 1)
        os.close(saved)
        os.close(devnull)


def _first_line(error):
    lines = [line.strip() for line in str(error).splitlines() if line.strip()]
    return lines[-1] if lines else type(error).__name__


def run_operator(operator, **settings):
    """Call ``bpy.ops.octawave.<operator>`` and turn an operator error into :class:`Refused`."""
    import bpy

    try:
        result = getattr(bpy.ops.octawave, operator)(**settings)
    except RuntimeError as error:
        message = _first_line(error).removeprefix("Error: ")
        raise Refused(message.split(".poll() ", 1)[-1]) from None
    if "FINISHED" not in result:
        raise Refused(f"octawave.{operator} did not finish ({', '.join(result)})")
    return result


def load_parameterized(path, command, close_holes):
    """Load the single mesh of ``path`` and give it a sphere map unless it has one already."""
    from addon.blender import mesh_bridge
    from addon.operators.parameterize import SPHERE_ATTRIBUTE

    obj = single_mesh(load_meshes(path), path, f"{command} takes one")
    if mesh_bridge.read_point_vectors(obj.data, SPHERE_ATTRIBUTE) is None:
        run_operator("parameterize", close_holes=close_holes, add_shape_key=False)
    return obj
