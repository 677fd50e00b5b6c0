"""``octawave.bake_geometry_image``: resample a parameterized mesh on the octahedral square."""

import json

import bpy
from bpy.props import BoolProperty, EnumProperty, StringProperty

from . import common, jobs
from .parameterize import SPHERE_ATTRIBUTE

IMAGE_SIZES = tuple((str(n), f"{n} × {n}", f"Geometry image of {n}² samples") for n in (65, 129, 257, 513, 1025))


def image_name(obj):
    return f"OW GIM {obj.name}"


class OCTAWAVE_OT_bake_geometry_image(common.SelectedMeshesOperator, jobs.JobOperator, bpy.types.Operator):
    """Bake each selected parameterized mesh into a float geometry image whose pixels are xyz positions"""

    bl_idname = "octawave.bake_geometry_image"
    bl_label = "Bake Geometry Image"
    bl_options = {"REGISTER", "UNDO", "PRESET"}

    size: EnumProperty(name="Size", description="Side of the square geometry image, 2^k + 1 pixels",
                       items=IMAGE_SIZES, default="257")
    add_preview: BoolProperty(
        name="Preview Image",
        description="Also write 'OW GIM <object> Preview', the positions scaled to 0–1 for viewing in the Image Editor",
        default=True,
    )
    add_normals: BoolProperty(
        name="Normal Image",
        description="Also write 'OW GIM <object> Normals': the remeshed surface's normals as a 0–1 normal map",
        default=False,
    )
    add_remesh: BoolProperty(
        name="Remeshed Object",
        description="Also create '<object> GIM remesh', the closed regular mesh the geometry image describes",
        default=False,
    )
    filepath: StringProperty(
        name="Save As",
        description="Also save the raw geometry image as a 32-bit OpenEXR file here (leave empty to keep it in the .blend only)",
        default="", subtype="FILE_PATH", options={"SKIP_SAVE"},
    )

    @classmethod
    def poll(cls, context):
        return common.poll_parameterized(cls, context)

    def tasks(self, context):
        from ..blender import mesh_bridge
        from ..core.geometry_image import bake_geometry_image

        settings = self.settings()
        size = int(settings.size)
        if settings.filepath and not settings.filepath.lower().endswith(".exr"):
            raise ValueError(f"Save As must be an .exr file, not {settings.filepath}")
        save_to = settings.filepath if len(common.selected_meshes(context)) == 1 else ""

        def prepare(obj):
            V, F, V_work, F_work = common.surface_arrays(obj, settings.close_holes)
            S = _sphere(obj, V_work, F_work)

            def compute(progress):
                progress(0.0, f"baking {size}²")
                result = bake_geometry_image(V_work, F_work, S, size, len(V))
                remeshed = result.remesh() if settings.add_remesh else None
                return result, remeshed

            def apply(computed):
                result, remeshed = computed
                _store(obj, result, settings.add_preview, save_to)
                if settings.add_normals:
                    mesh_bridge.write_float_image(image_name(obj) + " Normals", size, result.normal_rgba())
                if remeshed is not None:
                    write_remesh(context, obj, *remeshed)
                return (f"{size}² geometry image, round trip {result.report['psnr']:.1f} dB psnr, "
                        f"bake {1000 * result.report['bake_seconds']:.0f} ms")

            return compute, apply

        return common.tasks_per_object(self, context, prepare)

    def after_finish(self, context):
        name = image_name(context.active_object)
        show_in_image_editor(context, bpy.data.images.get(name + " Preview") or bpy.data.images.get(name))


def show_in_image_editor(context, image):
    """Show ``image`` in the screen's first Image Editor, if the window has one (not in background)."""
    screen = getattr(context.window, "screen", None) if context.window is not None else None
    if image is None or screen is None:
        return False
    for area in screen.areas:
        if area.type == "IMAGE_EDITOR":
            area.spaces.active.image = image
            return True
    return False


def _sphere(obj, V_work, F_work):
    """Sphere positions of the working surface: the stored map, plus fan centres for holes."""
    import numpy as np

    from ..blender import mesh_bridge
    from ..core.geometry_image import BakeError

    S = mesh_bridge.read_point_vectors(obj.data, SPHERE_ATTRIBUTE)
    if S is None or len(S) != len(obj.data.vertices):
        raise BakeError("the sphere map does not match the mesh any more; run Parameterize again")
    S = S / np.linalg.norm(S, axis=1, keepdims=True)
    n = len(S)
    if len(V_work) > n:  # temporary hole fans (b, a, centre): centre at the mean direction of its loop
        extra = np.zeros((len(V_work) - n, 3))
        fans = F_work[F_work[:, 2] >= n]
        np.add.at(extra, fans[:, 2] - n, S[fans[:, 0]] + S[fans[:, 1]])
        S = np.vstack([S, extra / np.linalg.norm(extra, axis=1, keepdims=True)])
    return S


def remesh_name(obj):
    return f"{obj.name} GIM remesh"


def write_remesh(context, obj, V, F):
    """Create or replace the object ``<object> GIM remesh`` (vertices V, triangles F), placed like ``obj``."""
    from ..blender import mesh_bridge

    old = bpy.data.objects.get(remesh_name(obj))
    if old is not None and old.get("octawave_remesh_of") == obj.name:
        mesh = old.data
        bpy.data.objects.remove(old)
        bpy.data.meshes.remove(mesh)
    remeshed = mesh_bridge.new_mesh_object(context, remesh_name(obj), V, F)
    remeshed.matrix_world = obj.matrix_world
    remeshed["octawave_remesh_of"] = obj.name
    return remeshed


def _store(obj, result, add_preview, filepath):
    from ..blender import mesh_bridge

    image = mesh_bridge.write_float_image(image_name(obj), result.size, result.rgba())
    image["octawave_bbox_min"] = result.bbox_min.tolist()
    image["octawave_bbox_max"] = result.bbox_max.tolist()
    image["octawave_object"] = obj.name
    if add_preview:
        mesh_bridge.write_float_image(image_name(obj) + " Preview", result.size, result.preview_rgba())
    if filepath:
        image.filepath_raw = bpy.path.abspath(filepath)
        image.file_format = "OPEN_EXR"
        image.save()
        image.pack()
    obj.octawave.geometry_image_json = json.dumps(result.report)


classes = (OCTAWAVE_OT_bake_geometry_image,)

register, unregister = bpy.utils.register_classes_factory(classes)
