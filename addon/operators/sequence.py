"""``octawave.compress_sequence``: a shape-key rig or an animation into one .owv stream and back
as keyframed ``OW Frame k`` shape keys that play in the timeline and export as morph targets."""

import json

import bpy
from bpy.props import BoolProperty, EnumProperty, FloatProperty, IntProperty, StringProperty

from . import common, jobs
from .bake import IMAGE_SIZES, _sphere
from ..core.atomic_file import write_atomically

FRAME_PREFIX = "OW Frame "
SOURCES = (
    ("SHAPE_KEYS", "Shape Keys", "The basis and every shape key of the object, in their order (OW keys excluded)"),
    ("ANIMATION", "Animation", "The evaluated mesh (armature, modifiers, caches) at every frame of the range"),
    ("DEFORM", "Deformation Layers", "The basis and the OW Deform shape keys, stored as the handle edit that made "
                                     "them (a few hundred bytes a layer) while the basis is unchanged"),
)
TARGETS = (
    ("PSNR", "Quality (PSNR)", "The coarsest quantizer whose decoded sequence reaches this psnr"),
    ("BPVF", "Rate (bpvf)", "The finest quantizer whose stream fits this many bits per vertex per frame"),
)
MODES = (
    ("inter", "Inter", "Each layer is coded as the residual against layers already decoded (smallest)"),
    ("intra", "Intra", "Each layer is coded on its own (every layer decodes independently)"),
)


class SequenceRefused(ValueError):
    """The source cannot be read as a constant-connectivity sequence; the message says why."""


def source_problem(obj, source):
    """Why ``source`` cannot give the layers of ``obj`` (the operator's refusal), or None.
    Cheap, so the panel can show it on a greyed-out button."""
    from ..core.sequence_codec import size_problem
    from .deform import DEFORM_PREFIX

    keys = obj.data.shape_keys
    if source == "SHAPE_KEYS":
        if keys is None or len(keys.key_blocks) < 2:
            return "the object has no shape keys besides its basis to compress"
        own = sum(b != keys.reference_key and not b.name.startswith("OW ") for b in keys.key_blocks)
        return size_problem(len(obj.data.vertices), 1 + own) if own else "the object's only shape keys are OctaWave's own results"
    if source == "DEFORM":
        deform = 0 if keys is None else sum(b.name.startswith(DEFORM_PREFIX) for b in keys.key_blocks)
        return size_problem(len(obj.data.vertices), 1 + deform) if deform else "the object has no OW Deform shape keys (run Deform first)"
    return None


def shape_key_layers(obj):
    """The basis and the object's own shape keys (not OctaWave's), as (T, n, 3)."""
    import numpy as np

    from ..blender import mesh_bridge

    keys = obj.data.shape_keys
    blocks = [keys.reference_key] + [b for b in keys.key_blocks
                                     if b != keys.reference_key and not b.name.startswith("OW ")]
    return np.stack([mesh_bridge.shape_key_positions(b) for b in blocks])


def deformation_layers(obj):
    """The basis and the ``OW Deform k`` keys (T, n, 3), and the models that regenerate them
    ({layer: DeformModel}, empty when the keys no longer match the last deformation's record)."""
    import numpy as np

    from ..blender import mesh_bridge
    from ..core.model_layers import DeformModel
    from ..ui.properties import stored_report
    from .deform import DEFORM_PREFIX

    keys = obj.data.shape_keys
    blocks = sorted((b for b in keys.key_blocks if b.name.startswith(DEFORM_PREFIX)),
                    key=lambda b: int(b.name[len(DEFORM_PREFIX):]) if b.name[len(DEFORM_PREFIX):].isdigit() else 0)
    rest = mesh_bridge.shape_key_positions(keys.reference_key)
    frames = np.stack([rest] + [mesh_bridge.shape_key_positions(b) for b in blocks])
    report = stored_report(obj, "deformation") or {}
    model = report.get("model")
    if (model is None or len(report.get("layers", ())) != len(blocks)
            or not np.allclose(rest, mesh_bridge.vertex_positions(obj.data))):
        return frames, {}
    roi = None if model["roi"] is None else np.array(model["roi"], dtype=np.int64)
    return frames, {k: DeformModel(0, k / len(blocks), np.array(model["handles"], dtype=np.int64),
                                   np.array(model["targets"]), roi, model["roi_radius"], model["units"],
                                   model["rotation_iterations"])
                    for k in range(1, len(blocks) + 1)}


def animation_layers(context, obj, first, last, n, F_rest):
    """The evaluated mesh at each frame ``first..last`` (T, n, 3); the scene frame is restored."""
    import numpy as np

    from ..blender import mesh_bridge

    scene = context.scene
    current = scene.frame_current
    frames = []
    try:
        for frame in range(first, last + 1):
            scene.frame_set(frame)
            V, F = mesh_bridge.mesh_arrays(obj, context.evaluated_depsgraph_get())
            if len(V) != n or F.shape != F_rest.shape or not np.array_equal(F, F_rest):
                raise SequenceRefused(f"frame {frame} has {len(V)} vertices and {len(F)} triangles where the rest "
                                      f"mesh has {n} and {len(F_rest)}: the connectivity changes, so it is not a "
                                      "deformation sequence")
            frames.append(V)
    finally:
        scene.frame_set(current)
    return np.stack(frames)


def write_frame_keys(obj, layers, frame_start):
    """Replace ``obj``'s ``OW Frame`` keys with one per layer, keyed so frame ``frame_start + k``
    shows layer ``k`` (constant interpolation). Other keys and their animation are kept."""
    from ..blender import mesh_bridge

    keys = obj.data.shape_keys
    if keys is not None and keys.animation_data is not None and keys.animation_data.action is not None:
        _remove_fcurves(keys.animation_data.action, f'key_blocks["{FRAME_PREFIX}')
    mesh_bridge.remove_shape_keys(obj, FRAME_PREFIX)
    blocks = [mesh_bridge.write_shape_key(obj, f"{FRAME_PREFIX}{k}", V) for k, V in enumerate(layers)]
    last = frame_start + len(blocks) - 1
    for k, block in enumerate(blocks):
        frame = frame_start + k
        for at, value in ((frame - 1, 0.0), (frame, 1.0), (frame + 1, 0.0)):
            if frame_start <= at <= last or value:
                block.value = value
                block.keyframe_insert("value", frame=at)
        block.value = 0.0
    action = obj.data.shape_keys.animation_data.action
    for fcurve in _fcurves(action):
        if fcurve.data_path.startswith(f'key_blocks["{FRAME_PREFIX}'):
            for point in fcurve.keyframe_points:
                point.interpolation = "CONSTANT"
    obj.data.update()
    return blocks


def _fcurve_collections(action):
    """The F-curve collections of an action: its own (before 4.4) or its layered channelbags'."""
    if hasattr(action, "fcurves") and len(getattr(action, "fcurves", ())):
        return [action.fcurves]
    return [bag.fcurves for layer in getattr(action, "layers", ()) for strip in layer.strips
            for bag in getattr(strip, "channelbags", ())]


def _fcurves(action):
    """An action's F-curves, whichever way the Blender version stores them."""
    return [fcurve for curves in _fcurve_collections(action) for fcurve in curves]


def _remove_fcurves(action, prefix):
    """Remove the action's F-curves whose data path starts with ``prefix``."""
    for curves in _fcurve_collections(action):
        for fcurve in [f for f in curves if f.data_path.startswith(prefix)]:
            curves.remove(fcurve)


def result_object(context, obj, to_copy):
    """``obj`` itself, or a plain copy of its mesh (no modifiers, animation or shape keys)."""
    if not to_copy:
        return obj
    copy = obj.copy()
    copy.data = obj.data.copy()
    copy.name = f"{obj.name} OW Sequence"
    copy.modifiers.clear()
    copy.animation_data_clear()
    copy.parent = None
    copy.matrix_world = obj.matrix_world.copy()
    if copy.data.shape_keys is not None:
        copy.shape_key_clear()
    (obj.users_collection[0] if obj.users_collection else context.scene.collection).objects.link(copy)
    return copy


class OCTAWAVE_OT_compress_sequence(common.SelectedMeshesOperator, jobs.JobOperator, bpy.types.Operator):
    """Compress the active mesh's shape keys or animation into one .owv stream against its sphere map, and decode it back as keyframed OW Frame shape keys"""

    bl_idname = "octawave.compress_sequence"
    bl_label = "Compress Sequence"
    bl_options = {"REGISTER", "UNDO", "PRESET"}

    filepath: StringProperty(name="File", description="Where to save the .owv stream (empty: shape keys only)",
                             default="", subtype="FILE_PATH", options={"SKIP_SAVE"})
    filter_glob: StringProperty(default="*.owv", options={"HIDDEN"})
    source: EnumProperty(name="Source", items=SOURCES, default="SHAPE_KEYS",
                         description="What the layers of the sequence are")
    frame_first: IntProperty(name="First Frame", default=-1,
                             description="First frame of an animation source (-1: the scene's start frame)")
    frame_last: IntProperty(name="Last Frame", default=-1,
                            description="Last frame of an animation source (-1: the scene's end frame)")
    mode: EnumProperty(name="Mode", items=MODES, default="inter", description="How layers are predicted")
    key_interval: IntProperty(name="Intra Every", default=0, min=0, max=10000,
                              description="In inter mode, code every K-th layer on its own for random access (0: only the first)")
    handle_percent: FloatProperty(name="Handles up to (%)", default=8.0, min=0.0, max=25.0,
                                  description="In inter mode, the most vertices sent as handles for layers that bend, "
                                              "turn or jiggle, which are then predicted by Laplacian editing or by "
                                              "interpolating the handles' offsets over the surface: rate control tries "
                                              "1, 2, 4 … % up to this and keeps the best stream (smaller streams for "
                                              "articulated and elastic motion, slower encoding; 0: never)")
    target: EnumProperty(name="Target", items=TARGETS, default="PSNR", description="What the rate control aims for")
    target_psnr: FloatProperty(name="PSNR (dB)", default=60.0, min=20.0, max=80.0,
                               description="Quality the decoded sequence must reach, pooled over every layer")
    target_bpvf: FloatProperty(name="Rate (bpvf)", default=4.0, min=0.05, max=256.0,
                               description="Bits per vertex per frame the stream may spend, every byte counted")
    size: EnumProperty(name="Image Size", items=(("AUTO", "Auto", "Picked from the vertex count"),) + tuple(IMAGE_SIZES),
                       default="AUTO", description="Side of the shared geometry image")
    to_copy: BoolProperty(name="Write to Copy", default=True,
                          description="Put the OW Frame keys on a plain copy of the mesh instead of the object itself")

    @classmethod
    def poll(cls, context):
        return common.poll_parameterized(cls, context)

    def tasks(self, context):
        settings = self.settings()
        if settings.filepath and not settings.filepath.lower().endswith(".owv"):
            raise ValueError(f"the stream must be saved as .owv, not {settings.filepath}")
        if settings.source == "ANIMATION" and not settings.to_copy:
            raise SequenceRefused("an animated object deforms on its own; write the keys to a copy")
        return common.task_on_active(context, lambda obj: self._prepare(context, obj, settings))

    def _prepare(self, context, obj, settings):
        from ..core.sequence import compress_sequence, sequence_encoder
        from ..core.sequence_handles import handle_ladder

        V, F, V_work, F_work = common.surface_arrays(obj, settings.close_holes)
        problem = source_problem(obj, settings.source)
        if problem:
            raise SequenceRefused(problem)
        scene = context.scene
        models = {}
        if settings.source == "SHAPE_KEYS":
            frames, frame_start = shape_key_layers(obj), scene.frame_start
        elif settings.source == "DEFORM":
            (frames, models), frame_start = deformation_layers(obj), scene.frame_start
        else:
            first = scene.frame_start if settings.frame_first < 0 else settings.frame_first
            last = scene.frame_end if settings.frame_last < 0 else settings.frame_last
            if last < first:
                raise SequenceRefused(f"the frame range {first}..{last} is empty")
            frames, frame_start = animation_layers(context, obj, first, last, len(V), F), first
        S = _sphere(obj, V_work, F_work)
        fps = scene.render.fps / scene.render.fps_base
        path = bpy.path.abspath(settings.filepath) if settings.filepath else ""

        def compute(progress):
            progress(0.0, "parameterization matrices")
            encoder = sequence_encoder(V_work, F_work, S, len(V), None if settings.size == "AUTO" else int(settings.size))
            return compress_sequence(
                encoder, frames, psnr=settings.target_psnr if settings.target == "PSNR" else None,
                bpvf=settings.target_bpvf if settings.target == "BPVF" else None, mode=settings.mode,
                key_interval=settings.key_interval, handle_fractions=handle_ladder(settings.handle_percent / 100),
                frame_start=frame_start, fps=fps, models=models, progress=progress)

        def apply(result):
            encoded, report = result
            if path:
                write_atomically(path, encoded.data)
            target = result_object(context, obj, settings.to_copy)
            write_frame_keys(target, encoded.decoded, frame_start)  # exactly what a reader of the stream gets
            report.update(source=settings.source, filepath=path, object=target.name)
            text = json.dumps(report)
            obj.octawave.sequence_json = text
            target.octawave.sequence_json = text
            skipped = report["model_coding_skipped"]
            return (f"{report['layers_count']} layers, {report['bytes']} bytes ({report['bpvf']:.2f} bpvf), "
                    f"psnr {report['psnr']:.1f} dB, KG {report['kg_error']:.3f} %"
                    + (f", {report['handles']} handles" if report["handles"] else "")
                    + (f"; layers coded as geometry, not as their deformation: {skipped}" if skipped else ""))

        return compute, apply


def import_sequence(context, name, data):
    """Create an object from a sequence stream, with its keyed ``OW Frame`` shape keys."""
    from ..blender import mesh_bridge
    from ..core.sequence_codec import decode_sequence

    decoded = decode_sequence(data)
    obj = mesh_bridge.new_mesh_object(context, name, decoded.frames[0], decoded.faces)
    write_frame_keys(obj, decoded.frames, decoded.header.frame_start)
    scene = context.scene
    scene.frame_start = decoded.header.frame_start
    scene.frame_end = decoded.header.frame_start + len(decoded.frames) - 1
    return obj, len(decoded.frames)




class OCTAWAVE_OT_play_sequence(bpy.types.Operator):
    """Set the timeline to the active object's OW Frame layers and play them"""

    bl_idname = "octawave.play_sequence"
    bl_label = "Play Sequence"
    bl_options = {"REGISTER"}

    @staticmethod
    def keyed_object(context):
        """The active object, or the copy its last sequence compression wrote, if that has OW Frame keys."""
        obj = context.active_object
        if obj is None or obj.type != "MESH":
            return None
        if obj.octawave.sequence_json:
            obj = bpy.data.objects.get(json.loads(obj.octawave.sequence_json).get("object", ""), obj)
        keys = obj.data.shape_keys
        if keys is None or keys.animation_data is None or keys.animation_data.action is None:
            return None
        return obj if any(b.name.startswith(FRAME_PREFIX) for b in keys.key_blocks) else None

    @classmethod
    def poll(cls, context):
        if cls.keyed_object(context) is None:
            cls.poll_message_set("The active object has no keyed OW Frame shape keys (run Compress Sequence first)")
            return False
        return True

    def execute(self, context):
        obj = self.keyed_object(context)
        frames = [point.co[0] for fcurve in _fcurves(obj.data.shape_keys.animation_data.action)
                  if fcurve.data_path.startswith(f'key_blocks["{FRAME_PREFIX}') for point in fcurve.keyframe_points]
        scene = context.scene
        scene.frame_start, scene.frame_end = int(min(frames)), int(max(frames))
        scene.frame_set(scene.frame_start)
        if context.window is not None and not context.screen.is_animation_playing:
            bpy.ops.screen.animation_play()
        self.report({"INFO"}, f"frames {scene.frame_start}..{scene.frame_end}")
        return {"FINISHED"}


classes = (OCTAWAVE_OT_compress_sequence, OCTAWAVE_OT_play_sequence)
register, unregister = bpy.utils.register_classes_factory(classes)
