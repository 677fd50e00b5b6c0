"""``octawave.parameterize``: map each selected mesh bijectively onto the unit sphere."""

import json

import bpy
from bpy.props import BoolProperty, EnumProperty, IntProperty

from . import common

SPHERE_ATTRIBUTE = common.SPHERE_ATTRIBUTE
SPHERE_KEY = "OW Sphere"


class OCTAWAVE_OT_parameterize(common.SelectedMeshesOperator, bpy.types.Operator):
    """Map each selected closed genus-0 mesh onto the unit sphere with low angle and area distortion"""

    bl_idname = "octawave.parameterize"
    bl_label = "Parameterize on Sphere"
    bl_options = {"REGISTER", "UNDO"}

    method: EnumProperty(
        name="Method",
        description="How the sphere map is computed",
        items=common.PARAMETERIZE_METHODS,
        default="trsp",
    )
    iterations: IntProperty(
        name="Iterations", description="Most trust-region iterations to run (it stops earlier once converged)",
        default=100, min=1, max=1000)
    add_shape_key: BoolProperty(
        name="Sphere Shape Key",
        description="Also add the shape key 'OW Sphere', so the mesh morphs onto its sphere map as its value goes to 1",
        default=True,
    )

    def execute(self, context):
        from ..core.parameterize import ParameterizationError, parameterize
        from ..core.validate import MeshRefused

        def work(obj, progress):
            V, F, V_work, F_work = common.surface_arrays(obj, self.close_holes)
            S, report = parameterize(V_work, F_work, method=self.method, max_iterations=self.iterations,
                                     progress=progress.update)
            write_sphere(obj, V, S[:len(V)], report, self.add_shape_key)
            return (f"{report['flips']} flipped triangles, {100 * report['within_4x']:.1f}% within 4× area, "
                    f"angle distortion {report['angle_distortion_mean_deg']:.1f}°, {report['seconds']:.2f} s")

        return common.run_per_object(self, context, work, (MeshRefused, ParameterizationError))


def write_sphere(obj, V, S, report, add_shape_key):
    """Store the sphere map on ``obj``: attribute, optional shape key, report."""
    import numpy as np

    from ..blender import mesh_bridge

    mesh_bridge.write_point_vectors(obj.data, SPHERE_ATTRIBUTE, S)
    if add_shape_key:
        centre = 0.5 * (V.max(axis=0) + V.min(axis=0))
        radius = float(np.sqrt(np.mean(np.sum((V - V.mean(axis=0)) ** 2, axis=1))))
        mesh_bridge.write_shape_key(obj, SPHERE_KEY, centre + radius * S)
    summary = {k: v for k, v in report.items() if not k.endswith("_history")}
    obj.octawave.parameterization_json = json.dumps(summary)


classes = (OCTAWAVE_OT_parameterize,)

register, unregister = bpy.utils.register_classes_factory(classes)
