"""What every OctaWave operator shares: which objects it acts on and why it cannot run."""

from bpy.props import BoolProperty

from .jobs import Task

SPHERE_ATTRIBUTE = "octawave_sphere"  # the point attribute that holds the sphere map

PARAMETERIZE_METHODS = (
    ("trsp", "Trust Region", "Trust-region optimization of angle and area distortion (recommended)"),
    ("conformal", "Tutte Baseline", "Plain Tutte embedding plus stereographic projection, for comparison"),
)


class SelectedMeshesOperator:
    """Mixin for operators on the selected meshes: the poll, and the Close Holes option."""

    close_holes: BoolProperty(
        name="Close Holes",
        description="Accept meshes whose only defect is boundary loops (they are closed temporarily)",
        default=False,
    )

    @classmethod
    def poll(cls, context):
        return poll_selected_meshes(cls, context)


def selected_meshes(context):
    """Selected mesh objects, active object first."""
    meshes = [obj for obj in context.selected_objects if obj.type == "MESH"]
    active = context.active_object
    if active in meshes:
        meshes.remove(active)
        meshes.insert(0, active)
    return meshes


def poll_selected_meshes(cls, context):
    """``poll`` body shared by operators that act on the selected meshes."""
    if context.mode != "OBJECT":
        cls.poll_message_set("Switch to Object Mode first")
        return False
    if not selected_meshes(context):
        cls.poll_message_set("Select at least one mesh object")
        return False
    return True


def poll_parameterized(cls, context):
    """``poll`` body for operators that need the active mesh's sphere map."""
    if not poll_selected_meshes(cls, context):
        return False
    if context.active_object.data.attributes.get(SPHERE_ATTRIBUTE) is None:
        cls.poll_message_set("Parameterize the mesh first (it has no sphere map)")
        return False
    return True


def surface_arrays(obj, close_holes):
    """Vertices and triangles of ``obj`` ready for the pipeline, or raise ``MeshRefused``.

    Returns ``(V, F, V_work, F_work)``: the mesh as it is, and the closed surface to work on
    (``V_work[:len(V)]`` is ``V``; extra rows are temporary hole-filling vertices).
    """
    from ..blender import mesh_bridge
    from ..core.validate import require_surface

    V, F = mesh_bridge.mesh_arrays(obj)
    V_work, F_work, _ = require_surface(V, F, close_holes=close_holes)
    return V, F, V_work, F_work


def tasks_per_object(operator, context, prepare):
    """One :class:`jobs.Task` per selected mesh. ``prepare(obj) -> (compute, apply)`` reads the
    object on the main thread; a refusal (one of ``operator.refusals()``) is reported naming the
    object, which is then left alone while the others go on."""
    tasks = []
    for obj in selected_meshes(context):
        try:
            compute, apply = prepare(obj)
        except operator.refusals() as error:
            operator.report({"ERROR"}, f"{obj.name}: {error}")
        else:
            tasks.append(Task(obj.name, compute, apply))
    return tasks


def task_on_active(context, prepare):
    """The one task of an operator on the active object; a refusal in ``prepare`` refuses the run."""
    obj = context.active_object
    compute, apply = prepare(obj)
    return [Task(obj.name, compute, apply)]
