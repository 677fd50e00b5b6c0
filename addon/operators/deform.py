"""``octawave.deform``: handle editing by the wavelet network and Laplacian editing, one shape key
``OW Deform k`` per layer ``t = k / K``."""

import json

import bpy
import numpy as np
from bpy.props import EnumProperty, FloatProperty, IntProperty, StringProperty

from ..core.model_layers import MAX_ROTATION_ITERATIONS, MAX_UNITS
from . import common, jobs

DEFORM_PREFIX = "OW Deform "
HANDLES_GROUP, ROI_GROUP, FEATURES_GROUP = "OW Handles", "OW ROI", "OW Features"
MAX_LAYERS = 256
MODES = (
    ("HANDLES", "Handles", "Move the 'OW Handles' vertices to their targets; the rest follows with its details"),
    ("MORPH", "Morph to Mesh", "Morph onto another parameterized mesh of any connectivity: 'OW Features' on both "
                               "meshes say which points correspond, pairing them by increasing weight (ties in "
                               "vertex order)"),
)
TARGET_KINDS = (
    ("SHAPE_KEY", "Shape Key", "The handles go where a shape key of this object puts them"),
    ("OBJECT", "Object", "The handles go to the same vertices of another mesh object with the same vertex count"),
    ("EVALUATED", "Hooks / Modifiers", "The handles go where the object's own modifiers (hook empties) move them"),
)


def in_space_of(obj, other, V):
    """Local coordinates ``V`` (n, 3) of ``other`` expressed in ``obj``'s local space."""
    to_local = np.array(obj.matrix_world.inverted() @ other.matrix_world)
    return V @ to_local[:3, :3].T + to_local[:3, 3]


class DeformRefused(ValueError):
    """The object, its groups or the target cannot drive a deformation; the message says why."""


def setup_problem(obj, mode, kind, name):
    """Why ``octawave.deform`` with these settings would refuse ``obj``, or None. Cheap checks of
    groups and targets only, so the panel can show the reason on a greyed-out button."""
    groups = obj.vertex_groups
    if mode == "MORPH":
        target = bpy.data.objects.get(name)
        if target is None or target.type != "MESH" or target == obj:
            return f"'{name}' is not another mesh object to morph onto" if name else "Choose the mesh to morph onto"
        for mesh_object in (obj, target):
            if mesh_object.vertex_groups.get(FEATURES_GROUP) is None:
                return f"'{mesh_object.name}' needs an '{FEATURES_GROUP}' vertex group"
            if mesh_object.data.attributes.get(common.SPHERE_ATTRIBUTE) is None:
                return f"parameterize '{mesh_object.name}' first (it has no sphere map)"
        return None
    if groups.get(HANDLES_GROUP) is None:
        return f"the '{HANDLES_GROUP}' vertex group is missing"
    if kind == "SHAPE_KEY":
        keys = obj.data.shape_keys
        if keys is None or keys.key_blocks.get(name) is None:
            return (f"the object has no shape key '{name}' to take the handle targets from" if name
                    else "Choose the shape key the handles go to")
    elif kind == "OBJECT":
        target = bpy.data.objects.get(name)
        if target is None or target.type != "MESH" or target == obj:
            return (f"'{name}' is not another mesh object to take the handle targets from" if name
                    else "Choose the object the handles go to")
        if len(target.data.vertices) != len(obj.data.vertices):
            return (f"'{name}' has {len(target.data.vertices)} vertices, the object {len(obj.data.vertices)}: "
                    "handle targets need the same vertex count")
    elif not obj.modifiers:
        return "the object has no modifiers (hooks) to move the handles"
    return None


def handle_targets(context, obj, kind, name, handles):
    """Local-space target positions (h, 3) of the handles (``setup_problem`` found none)."""
    from ..blender import mesh_bridge

    if kind == "SHAPE_KEY":
        return mesh_bridge.shape_key_positions(obj.data.shape_keys.key_blocks[name])[handles]
    if kind == "OBJECT":
        target = bpy.data.objects[name]
        return in_space_of(obj, target, mesh_bridge.vertex_positions(target.data)[handles])
    V, _ = mesh_bridge.mesh_arrays(obj, context.evaluated_depsgraph_get())
    if len(V) != len(obj.data.vertices):
        raise DeformRefused("the object's modifiers change its vertex count; hooks must only move vertices")
    return V[handles]


class OCTAWAVE_OT_deform(common.SelectedMeshesOperator, jobs.JobOperator, bpy.types.Operator):
    """Move the 'OW Handles' vertices to their targets with a detail-preserving deformation, written as OW Deform shape keys"""

    bl_idname = "octawave.deform"
    bl_label = "Deform"
    bl_options = {"REGISTER", "UNDO", "PRESET"}

    mode: EnumProperty(name="Mode", items=MODES, default="HANDLES", description="What drives the deformation")
    target_kind: EnumProperty(name="Target", items=TARGET_KINDS, default="SHAPE_KEY",
                              description="Where the handle vertices go")
    target_name: StringProperty(name="Target Name", default="",
                                description="The shape key or the object the handle targets come from")
    layers: IntProperty(name="Layers", default=5, min=1, max=MAX_LAYERS,
                        description="Intermediate deformations written as shape keys, at t = 1/K … 1")
    wavelets: IntProperty(name="Wavelet Units", default=15, min=0, max=MAX_UNITS,
                          description="Hidden units of the wavelet network that guides the solve (0: no network)")
    rotation_iterations: IntProperty(name="Rotation Iterations", default=10, min=0,
                                     max=MAX_ROTATION_ITERATIONS,
                                     description="Times the local rotations are re-estimated from the solution per layer")
    roi_radius: FloatProperty(name="Region Radius", default=0.25, min=0.001, max=1.0,
                              description="Without an 'OW ROI' group: edge-path distance from the handles, as a "
                                          "fraction of the bounding-box diagonal, inside which vertices may move "
                                          "(1: the whole mesh)")

    @classmethod
    def poll(cls, context):
        if not common.poll_selected_meshes(cls, context):
            return False
        groups = context.active_object.vertex_groups
        if groups.get(HANDLES_GROUP) is None and groups.get(FEATURES_GROUP) is None:
            cls.poll_message_set(f"Put the vertices to move in a vertex group named '{HANDLES_GROUP}' "
                                 f"(or, to morph, the feature points in '{FEATURES_GROUP}')")
            return False
        return True

    def tasks(self, context):
        settings = self.settings()
        return common.task_on_active(context, lambda obj: self._prepare(context, obj, settings))

    def _prepare(self, context, obj, settings):
        from ..blender import mesh_bridge
        from ..core.deform import HandleDeformer

        V, F, V_work, F_work = common.surface_arrays(obj, settings.close_holes)
        handles = mesh_bridge.vertex_group_members(obj, HANDLES_GROUP) if settings.mode == "HANDLES" else None
        if handles is not None and len(handles) == 0:
            raise DeformRefused(f"the '{HANDLES_GROUP}' vertex group is empty")
        problem = setup_problem(obj, settings.mode, settings.target_kind, settings.target_name)
        if problem:
            raise DeformRefused(problem)
        if settings.mode == "MORPH":
            return self._prepare_morph(context, obj, V, F, V_work, F_work, settings)
        roi = mesh_bridge.vertex_group_members(obj, ROI_GROUP)
        if roi is not None and len(roi) == 0:
            raise DeformRefused(f"the '{ROI_GROUP}' vertex group is empty (delete it to grow the region from the handles)")
        targets = handle_targets(context, obj, settings.target_kind, settings.target_name, handles)

        def compute(progress):
            progress(0.0, "wavelet network and factorization")
            deformer = HandleDeformer(V, F, handles, targets, roi=roi, roi_radius=settings.roi_radius,
                                      units=settings.wavelets, rotation_iterations=settings.rotation_iterations)
            return deformer, produce_layers(deformer, settings.layers, progress)

        def apply(result):
            deformer, (layers, reports) = result
            model = {"handles": handles.tolist(), "targets": np.asarray(targets).tolist(),
                     "roi": None if roi is None else roi.tolist(), "roi_radius": settings.roi_radius,
                     "units": settings.wavelets, "rotation_iterations": settings.rotation_iterations}
            write_layers(obj, layers, {"mode": "HANDLES", "handles": len(handles), "roi": len(deformer.roi),
                                       "fixed": len(deformer.fixed), "setup_seconds": deformer.setup_seconds,
                                       "network": deformer.network.report if deformer.network is not None else None,
                                       "layers": reports, "model": model})
            return (f"{settings.layers} layers from {len(handles)} handles over {len(deformer.roi)} vertices; "
                    f"last layer {reports[-1]['seconds']:.2f} s")

        return compute, apply

    def _prepare_morph(self, context, obj, V, F, V_work, F_work, settings):
        from ..blender import mesh_bridge
        from ..core.morph import Morpher
        from .bake import _sphere

        target = bpy.data.objects[settings.target_name]
        features = mesh_bridge.vertex_group_members(obj, FEATURES_GROUP, by_weight=True)
        target_features = mesh_bridge.vertex_group_members(target, FEATURES_GROUP, by_weight=True)
        if len(V_work) != len(V):
            raise DeformRefused("morphing needs a closed source mesh (no holes to close)")
        S = _sphere(obj, V_work, F_work)
        _, _, V_t, F_t = common.surface_arrays(target, settings.close_holes)
        S_t = _sphere(target, V_t, F_t)
        V_t = in_space_of(obj, target, V_t)
        target_name = target.name

        def compute(progress):
            progress(0.0, "feature alignment and target geometry image")
            morpher = Morpher(V, F, S, V_t, F_t, S_t, features, target_features, units=settings.wavelets,
                              rotation_iterations=min(settings.rotation_iterations, 10))
            return morpher, produce_layers(morpher, settings.layers, progress)

        def apply(result):
            morpher, (layers, reports) = result
            write_layers(obj, layers, {"mode": "MORPH", "handles": len(features), "roi": len(V), "fixed": 0,
                                       "setup_seconds": morpher.setup_seconds, "target": target_name,
                                       "network": morpher.network.report if morpher.network is not None else None,
                                       "layers": reports})
            return (f"{settings.layers} layers morphing onto {target_name} from {len(features)} feature pairs; "
                    f"network alignment error {reports[-1]['network_alignment_error']:.3g}")

        return compute, apply


def produce_layers(producer, count, progress):
    """Positions and reports of the layers ``t = 1/K … 1`` (K = ``count``), reporting progress."""
    layers, reports = [], []
    for k in range(1, count + 1):
        progress(k / (count + 1), f"layer {k} of {count}")
        X, report = producer.layer(k / count)
        layers.append(X)
        reports.append(report)
    return layers, reports


def write_layers(obj, layers, report):
    """Replace the object's ``OW Deform`` keys with one per layer and store the report."""
    from ..blender import mesh_bridge

    mesh_bridge.remove_shape_keys(obj, DEFORM_PREFIX)
    for k, X in enumerate(layers, start=1):
        mesh_bridge.write_shape_key(obj, f"{DEFORM_PREFIX}{k}", X)
    obj.octawave.deformation_json = json.dumps(report)


classes = (OCTAWAVE_OT_deform,)
register, unregister = bpy.utils.register_classes_factory(classes)
