"""``octawave.compress`` and ``octawave.import_owv``: progressive .owv streams and LOD shape keys."""

import json
import os

import bpy
from bpy.props import BoolProperty, EnumProperty, FloatProperty, IntProperty, StringProperty

from . import common, jobs
from ..choices import WAVELETS, parse_keep
from ..core.atomic_file import write_atomically
from .bake import IMAGE_SIZES, _sphere

LOD_PREFIX = "OW LOD "


def replace_lod_keys(obj, layers, positions):
    """Drop this object's earlier ``OW LOD`` keys and write one per layer (value 0)."""
    from ..blender import mesh_bridge

    mesh_bridge.remove_shape_keys(obj, LOD_PREFIX)
    for layer, V in zip(layers, positions):
        mesh_bridge.write_shape_key(obj, LOD_PREFIX + layer["label"], V)


class OCTAWAVE_OT_compress(common.SelectedMeshesOperator, jobs.JobOperator, bpy.types.Operator):
    """Compress each selected parameterized mesh into progressive wavelet layers, written as LOD shape keys and an .owv stream"""

    bl_idname = "octawave.compress"
    bl_label = "Compress"
    bl_options = {"REGISTER", "UNDO", "PRESET"}

    filepath: StringProperty(name="File", description="Where to save the .owv stream (empty: shape keys only)",
                             default="", subtype="FILE_PATH", options={"SKIP_SAVE"})
    filter_glob: StringProperty(default="*.owv", options={"HIDDEN"})
    size: EnumProperty(name="Size", description="Side of the geometry image that is coded", items=IMAGE_SIZES,
                       default="257")
    keep: StringProperty(name="Layers (%)", default="2,5,10,20",
                         description="Kept percentage of wavelet coefficients per layer, comma-separated, increasing")
    target_bpv: FloatProperty(name="Target Rate (bpv)", default=0.0, min=0.0,
                              description="When above 0: one layer with the most coefficients within this many bits per vertex")
    target_psnr: FloatProperty(name="Target PSNR (dB)", default=0.0, min=0.0,
                               description="When above 0: one layer with the fewest coefficients reaching this psnr")
    wavelet: EnumProperty(name="Wavelet", items=WAVELETS, default="bior4.4",
                          description="Mother wavelet of the 2D transform of the geometry image")
    quant_bits: IntProperty(name="Quantizer Bits", default=0, min=0, max=30,
                            description="Quantizer step is the bounding-box diagonal divided by 2 to this power; "
                                        "0 (Auto): 12 for the layers, and with a target rate or psnr the best of 4 to 12")
    self_contained: BoolProperty(name="Self-Contained", default=False,
                                 description="Store connectivity and vertex positions in the stream so it decodes without the .blend")
    measure_surface: BoolProperty(name="Measure Remesh Error", default=True,
                                  description="Measure each layer's remesh surface RMS and Hausdorff error (100k samples; slower)")

    @classmethod
    def poll(cls, context):
        return common.poll_parameterized(cls, context)

    def invoke(self, context, event):
        if not self.filepath and context.window is not None:  # from the File ▸ Export menu
            self.filepath = "untitled.owv"
            context.window_manager.fileselect_add(self)
            return {"RUNNING_MODAL"}
        return jobs.JobOperator.invoke(self, context, event)

    def tasks(self, context):
        from ..core.layers import compress_surface

        settings = self.settings()
        keep = parse_keep(settings.keep)
        if settings.filepath and not settings.filepath.lower().endswith(".owv"):
            raise ValueError(f"the stream must be saved as .owv, not {settings.filepath}")
        size = int(settings.size)
        save_to = bpy.path.abspath(settings.filepath) if settings.filepath and len(common.selected_meshes(context)) == 1 else ""

        def prepare(obj):
            V, F, V_work, F_work = common.surface_arrays(obj, settings.close_holes)
            S = _sphere(obj, V_work, F_work)

            def compute(progress):
                return compress_surface(
                    V_work, F_work, S, size, keep=keep, quant_bits=settings.quant_bits or None, self_contained=settings.self_contained,
                    target_bpv=settings.target_bpv or None, target_psnr=settings.target_psnr or None,
                    samples=100_000 if settings.measure_surface else 0, n_original=len(V), wavelet=settings.wavelet,
                    progress=progress)

            def apply(result):
                encoded, layers, vertices = result
                for layer in layers:
                    layer["label"] = (f"{layer['keep']:g}%" if layer["keep"] is not None
                                      else f"{layer['bpv']:.1f} bpv" if settings.target_bpv else f"{layer['psnr']:.1f} dB")
                if save_to:
                    write_atomically(save_to, encoded.data)
                replace_lod_keys(obj, layers, vertices)
                obj.octawave.compression_json = json.dumps(
                    {"size": size, "stream_bytes": len(encoded.data), "filepath": save_to, "layers": layers,
                     "self_contained": settings.self_contained})
                last = layers[-1]
                return (f"{len(layers)} layers, {len(encoded.data)} bytes; last layer {last['bpv']:.1f} bpv, "
                        f"{last['psnr']:.1f} dB psnr")

            return compute, apply

        return common.tasks_per_object(self, context, prepare)


class OCTAWAVE_OT_import_owv(bpy.types.Operator):
    """Import an OctaWave .owv stream as a mesh with one shape key per layer"""

    bl_idname = "octawave.import_owv"
    bl_label = "Import OctaWave (.owv)"
    bl_options = {"REGISTER", "UNDO"}

    filepath: StringProperty(name="File", description="The .owv stream to import", subtype="FILE_PATH")
    filter_glob: StringProperty(default="*.owv", options={"HIDDEN"})

    def invoke(self, context, event):
        if self.filepath:  # dropped on the viewport
            return self.execute(context)
        context.window_manager.fileselect_add(self)
        return {"RUNNING_MODAL"}

    def execute(self, context):
        from ..blender import mesh_bridge
        from ..core.bake import readback_matrix_uv
        from ..core.compress import decode
        from ..core.owv_stream import OwvError
        from ..core.remesh import remesh
        from ..core.sequence_codec import is_sequence_stream
        from .sequence import import_sequence

        path = bpy.path.abspath(self.filepath)
        if not os.path.isfile(path):
            self.report({"ERROR"}, f"no such file: {path}")
            return {"CANCELLED"}
        name = os.path.splitext(os.path.basename(path))[0]
        try:
            with open(path, "rb") as handle:
                data = handle.read()
            if is_sequence_stream(data):
                obj, count = import_sequence(context, name, data)
                self.report({"INFO"}, f"{name}: a sequence of {count} layers, {len(obj.data.vertices)} vertices")
                _select_only(context, obj)
                return {"FINISHED"}
            decoded = decode(data, all_layers=True)
            size = decoded.header.size
            if decoded.uv is not None:
                R = readback_matrix_uv(decoded.uv, size)
                layers, F = [R @ image for image in decoded.layer_positions], decoded.faces
            else:
                F = remesh(decoded.layer_positions[0], size)[1]
                layers = [remesh(image, size)[0] for image in decoded.layer_positions]
        except (OwvError, ValueError) as error:
            self.report({"ERROR"}, f"{os.path.basename(path)}: {error}")
            return {"CANCELLED"}
        obj = mesh_bridge.new_mesh_object(context, name, layers[-1], F)
        labels = [{"label": f"{k:g}%"} for k in decoded.header.keep][:len(layers)]
        if len(labels) < len(layers):
            labels = [{"label": f"layer {i}"} for i in range(len(layers))]
        replace_lod_keys(obj, labels, layers)
        _select_only(context, obj)
        self.report({"INFO"}, f"{name}: {decoded.layers} layers, {len(layers[-1])} vertices")
        return {"FINISHED"}


def _select_only(context, obj):
    for other in context.view_layer.objects:
        other.select_set(False)
    obj.select_set(True)
    context.view_layer.objects.active = obj


class OCTAWAVE_FH_owv(bpy.types.FileHandler):
    """Drop an .owv file on the 3D viewport to import it."""

    bl_idname = "OCTAWAVE_FH_owv"
    bl_label = "OctaWave stream"
    bl_import_operator = "octawave.import_owv"
    bl_file_extensions = ".owv"

    @classmethod
    def poll_drop(cls, context):
        return context.area is not None and context.area.type == "VIEW_3D"


def menu_import(self, context):
    self.layout.operator(OCTAWAVE_OT_import_owv.bl_idname, text="OctaWave (.owv)")


def menu_export(self, context):
    self.layout.operator(OCTAWAVE_OT_compress.bl_idname, text="OctaWave (.owv)")


classes = (OCTAWAVE_OT_compress, OCTAWAVE_OT_import_owv, OCTAWAVE_FH_owv)
_register, _unregister = bpy.utils.register_classes_factory(classes)


def register():
    _register()
    bpy.types.TOPBAR_MT_file_import.append(menu_import)
    bpy.types.TOPBAR_MT_file_export.append(menu_export)


def unregister():
    bpy.types.TOPBAR_MT_file_export.remove(menu_export)
    bpy.types.TOPBAR_MT_file_import.remove(menu_import)
    _unregister()
