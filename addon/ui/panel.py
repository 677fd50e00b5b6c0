"""The "OctaWave" tab in the 3D viewport sidebar: the pipeline, step by step."""

import bpy

from ..operators.deform import setup_problem as deform_setup_problem
from ..operators.sequence import source_problem as sequence_source_problem
from .properties import stored_report, validation_report


class OCTAWAVE_PT_main(bpy.types.Panel):
    bl_label = "OctaWave"
    bl_idname = "OCTAWAVE_PT_main"
    bl_space_type = "VIEW_3D"
    bl_region_type = "UI"
    bl_category = "OctaWave"

    def draw(self, context):
        layout = self.layout
        settings = context.scene.octawave
        obj = context.active_object
        is_mesh = obj is not None and obj.type == "MESH"

        layout.prop(settings, "preset")
        box = layout.box()
        box.label(text="1. Validate", icon="CHECKMARK")
        box.prop(settings, "close_holes")
        op = box.operator("octawave.validate", icon="VIEWZOOM")
        op.close_holes = settings.close_holes
        validation = validation_report(obj) if is_mesh else None
        if validation is not None:
            draw_validation(box, validation)

        box = layout.box()
        box.label(text="2. Parameterize", icon="SPHERE")
        box.prop(settings, "parameterize_method")
        box.prop(settings, "add_sphere_key")
        problem = validation_problem(obj, validation, settings.close_holes) if validation is not None else None
        op = blocked_row(box, problem).operator("octawave.parameterize", icon="MESH_UVSPHERE")
        op.method = settings.parameterize_method
        op.add_shape_key = settings.add_sphere_key
        op.close_holes = settings.close_holes
        report = stored_report(obj, "parameterization") if is_mesh else None
        if report is not None:
            draw_parameterization(box, report)

        box = layout.box()
        box.label(text="3. Geometry Image", icon="IMAGE_DATA")
        box.prop(settings, "image_size")
        box.prop(settings, "add_preview")
        box.prop(settings, "add_normals")
        box.prop(settings, "add_remesh")
        op = box.operator("octawave.bake_geometry_image", icon="RENDER_STILL")
        op.size = settings.image_size
        op.add_preview = settings.add_preview
        op.add_normals = settings.add_normals
        op.add_remesh = settings.add_remesh
        op.close_holes = settings.close_holes
        report = stored_report(obj, "geometry_image") if is_mesh else None
        if report is not None:
            box.label(text=f"{report['size']}² image, round trip {report['psnr']:.1f} dB psnr")

        box = layout.box()
        box.label(text="4. Compress", icon="MOD_DECIM")
        box.prop(settings, "image_size")
        box.prop(settings, "compress_keep")
        box.prop(settings, "compress_wavelet")
        box.prop(settings, "compress_self_contained")
        op = blocked_row(box, keep_problem(settings.compress_keep)).operator("octawave.compress", icon="EXPORT")
        op.size = settings.image_size
        op.keep = settings.compress_keep
        op.self_contained = settings.compress_self_contained
        op.wavelet = settings.compress_wavelet
        op.close_holes = settings.close_holes
        report = stored_report(obj, "compression") if is_mesh else None
        if report is not None:
            col = box.column(align=True)
            for layer in report["layers"]:
                col.label(text=f"{layer['label']}: {layer['bytes']:,} B, {layer['bpv']:.1f} bpv, {layer['psnr']:.1f} dB")
            box.prop(obj.octawave, "shown_layer", slider=True)

        box = layout.box()
        box.label(text="5. Deform", icon="MOD_MESHDEFORM")
        box.prop(settings, "deform_mode")
        if settings.deform_mode == "HANDLES":
            box.prop(settings, "deform_target_kind")
        if settings.deform_mode == "MORPH" or settings.deform_target_kind == "OBJECT":
            box.prop_search(settings, "deform_target_name", context.scene, "objects", text="Object")
        elif settings.deform_target_kind == "SHAPE_KEY" and is_mesh and obj.data.shape_keys:
            box.prop_search(settings, "deform_target_name", obj.data.shape_keys, "key_blocks", text="Shape Key")
        box.prop(settings, "deform_layers")
        problem = (deform_setup_problem(obj, settings.deform_mode, settings.deform_target_kind,
                                        settings.deform_target_name) if is_mesh else None)
        op = blocked_row(box, problem).operator("octawave.deform", icon="MOD_SIMPLEDEFORM")
        op.mode = settings.deform_mode
        op.target_kind = settings.deform_target_kind
        op.target_name = settings.deform_target_name
        op.layers = settings.deform_layers
        op.close_holes = settings.close_holes
        report = stored_report(obj, "deformation") if is_mesh else None
        if report is not None:
            network = report["network"]
            if network:
                families = ", ".join(f"{k} {v}" for k, v in network["units_per_family"].items() if v)
                box.label(text=f"Network: {families}")
            box.label(text=f"{len(report['layers'])} layers, {report['handles']} handles, {report['roi']} free")

        box = layout.box()
        box.label(text="6. Sequence", icon="SEQUENCE")
        box.prop(settings, "sequence_source")
        box.prop(settings, "sequence_mode")
        box.prop(settings, "sequence_psnr")
        problem = sequence_source_problem(obj, settings.sequence_source) if is_mesh else None
        op = blocked_row(box, problem).operator("octawave.compress_sequence", icon="RENDER_ANIMATION")
        op.source = settings.sequence_source
        op.mode = settings.sequence_mode
        op.target_psnr = settings.sequence_psnr
        op.close_holes = settings.close_holes
        report = stored_report(obj, "sequence") if is_mesh else None
        if report is not None:
            box.label(text=f"{report['layers_count']} layers: {report['bytes']:,} B, {report['bpvf']:.2f} bpvf")
            box.label(text=f"psnr {report['psnr']:.1f} dB, KG error {report['kg_error']:.3f} %")
        box.operator("octawave.play_sequence", icon="PLAY")


def validation_problem(obj, report, close_holes):
    """The refusal in ``obj``'s last validation ``report``, while the mesh still has the vertex
    count it was validated with (Parameterize would refuse it for the same reason), or None."""
    if report["vertices"] != len(obj.data.vertices):
        return None
    if report["accepted"] or (close_holes and report["closable"]):
        return None
    return f"Validation refused it: {report['reason'].split('. ')[0]}"


def keep_problem(text):
    """Why the kept percentages cannot be parsed, or None."""
    from ..choices import parse_keep

    try:
        parse_keep(text)
    except ValueError as error:
        return str(error)
    return None


def blocked_row(layout, problem):
    """A row for an operator button: greyed out with the reason under it when the panel's
    settings would make the operator refuse (its poll cannot see those settings)."""
    row = layout.row()
    row.enabled = problem is None
    if problem is not None:
        layout.label(text=problem[0].upper() + problem[1:], icon="INFO")
    return row


def draw_validation(layout, report):
    """Show the figures of a validation report under its button."""
    col = layout.column(align=True)
    icon = "ERROR" if report["verdict"] == "refused" else "CHECKMARK"
    col.label(text=report["verdict"].capitalize(), icon=icon)
    col.label(text=f"{report['vertices']:,} vertices, {report['faces']:,} triangles")
    col.label(text=f"Euler characteristic {report['euler_characteristic']}, genus {report['genus']}")
    if report["reason"] and report["verdict"] == "refused":
        for part in report["reason"].split("; "):
            col.label(text=part)


def draw_parameterization(layout, report):
    """Show the figures the sphere map is judged by."""
    col = layout.column(align=True)
    col.label(text=f"{report['flips']} flipped triangles, {report['seconds']:.2f} s",
              icon="CHECKMARK" if report["flips"] == 0 else "ERROR")
    col.label(text=f"{100 * report['within_4x']:.1f}% of triangles within 4× area")
    col.label(text=f"Area ratio 1–99%: {report['area_ratio_p1']:.2f}–{report['area_ratio_p99']:.2f}")
    col.label(text=f"Angle distortion {report['angle_distortion_mean_deg']:.1f}° mean")


classes = (OCTAWAVE_PT_main,)

register, unregister = bpy.utils.register_classes_factory(classes)
