"""``octawave.validate``: check that the selected meshes can be compressed."""

import json

import bpy

from . import common


class OCTAWAVE_OT_validate(common.SelectedMeshesOperator, bpy.types.Operator):
    """Check that each selected mesh is one closed, manifold, genus-0 surface"""

    bl_idname = "octawave.validate"
    bl_label = "Validate Mesh"
    bl_options = {"REGISTER", "UNDO"}


    def execute(self, context):
        from ..blender import mesh_bridge
        from ..core.validate import validate_mesh

        for obj in common.selected_meshes(context):
            V, F = mesh_bridge.mesh_arrays(obj)
            report = validate_mesh(V, F).to_dict()
            accepted = report["accepted"] or (self.close_holes and report["closable"])
            report["verdict"] = "accepted" if accepted else "refused"
            if accepted and not report["accepted"]:
                report["verdict"] = "accepted after closing holes"
            obj.octawave.validation_json = json.dumps(report)
            counts = f"{report['vertices']} vertices, {report['faces']} triangles"
            if accepted:
                self.report({"INFO"}, f"{obj.name}: {report['verdict']} ({counts}, genus 0)")
            else:
                self.report({"WARNING"}, f"{obj.name}: refused: {report['reason']}")
        return {"FINISHED"}


classes = (OCTAWAVE_OT_validate,)

register, unregister = bpy.utils.register_classes_factory(classes)
