"""The "OctaWave" tab in the 3D viewport sidebar: the pipeline, step by step."""

import bpy

from .properties import validation_report

PIPELINE = ("Validate", "Parameterize", "Geometry Image", "Compress", "Deform", "Sequence")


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

        box = layout.box()
        box.label(text="1. Validate", icon="CHECKMARK")
        box.prop(settings, "close_holes")
        op = box.operator("octawave.validate", icon="VIEWZOOM")
        op.close_holes = settings.close_holes
        report = validation_report(obj) if obj is not None and obj.type == "MESH" else None
        if report is not None:
            draw_validation(box, report)

        for number, step in enumerate(PIPELINE[1:], start=2):
            row = layout.box().row()
            row.enabled = False
            row.label(text=f"{number}. {step}", icon="DOT")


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


classes = (OCTAWAVE_PT_main,)


def register():
    for cls in classes:
        bpy.utils.register_class(cls)


def unregister():
    for cls in reversed(classes):
        bpy.utils.unregister_class(cls)
