"""``octawave.parameterize``: map each selected mesh bijectively onto the unit sphere."""

import json

import bpy
from bpy.props import BoolProperty, EnumProperty, IntProperty

from . import common, jobs

SPHERE_ATTRIBUTE = common.SPHERE_ATTRIBUTE
SPHERE_KEY = "OW Sphere"


class OCTAWAVE_OT_parameterize(common.SelectedMeshesOperator, jobs.JobOperator, bpy.types.Operator):
    """Map each selected closed genus-0 mesh onto the unit sphere with low angle and area distortion"""

    bl_idname = "octawave.parameterize"
    bl_label = "Parameterize on Sphere"
    bl_options = {"REGISTER", "UNDO", "PRESET"}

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

    def refusals(self):
        from ..core.parameterize import ParameterizationError

        return (ValueError, OSError, ParameterizationError)

    def tasks(self, context):
        from .. import preferences

        settings = self.settings()
        prefs = preferences.get(context)
        folder = preferences.cache_directory(prefs) if prefs.use_cache else None

        def prepare(obj):
            V, F, V_work, F_work = common.surface_arrays(obj, settings.close_holes)

            def compute(progress):
                return cached_parameterization(V_work, F_work, settings.method, settings.iterations, folder, progress)

            def apply(result):
                S, report = result
                write_sphere(obj, V, S[:len(V)], report, settings.add_shape_key)
                how = "read from the cache" if report.get("cached") else f"{report['seconds']:.2f} s"
                return (f"{report['flips']} flipped triangles, {100 * report['within_4x']:.1f}% within 4× area, "
                        f"angle distortion {report['angle_distortion_mean_deg']:.1f}°, {how}")

            return compute, apply

        return common.tasks_per_object(self, context, prepare)


def cached_parameterization(V, F, method, iterations, folder, progress):
    """``parameterize`` of a surface :func:`common.surface_arrays` accepted, through the sphere-map
    cache in ``folder`` (None: no cache). A cache that cannot be written is noted in the report;
    it never fails the parameterization."""
    from ..core.parameterize import parameterize
    from ..core.sphere_cache import SphereCache, cache_key

    if folder is None:
        return parameterize(V, F, method=method, max_iterations=iterations, progress=progress, validated=True)
    cache, key = SphereCache(folder), cache_key(V, F, method=method, iterations=iterations)
    hit = cache.load(key, len(V))
    if hit is not None:
        progress(1.0, "read from the cache")
        return hit[0], dict(hit[1], cached=True)
    S, report = parameterize(V, F, method=method, max_iterations=iterations, progress=progress, validated=True)
    try:
        cache.store(key, S, {k: v for k, v in report.items() if not k.endswith("_history")})
    except OSError as error:
        report["cache_error"] = str(error)
    return S, report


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
