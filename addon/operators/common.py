"""What every OctaWave operator shares: which objects it acts on and why it cannot run."""

from bpy.props import BoolProperty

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


class Progress:
    """``window_manager.progress_*`` over several objects; a no-op without a window manager."""

    def __init__(self, context, objects):
        self.wm = context.window_manager
        self.count = max(len(objects), 1)
        self.index = 0
        self.wm.progress_begin(0, 1000)

    def object_done(self):
        self.index += 1
        self.update(0.0)

    def update(self, fraction, message=None):
        self.wm.progress_update(int(1000 * (self.index + min(max(fraction, 0.0), 1.0)) / self.count))

    def end(self):
        self.wm.progress_end()


def run_per_object(operator, context, work, refusals):
    """Run ``work(obj, progress) -> message`` on each selected mesh, with a progress bar.

    A refusal (one of the exception types ``refusals``) is reported as an error naming the
    object and leaves that object untouched; the others go on. Returns the operator result:
    FINISHED when at least one object was processed.
    """
    objects = selected_meshes(context)
    progress = Progress(context, objects)
    done = 0
    try:
        for obj in objects:
            try:
                message = work(obj, progress)
            except refusals as error:
                operator.report({"ERROR"}, f"{obj.name}: {error}")
            else:
                operator.report({"INFO"}, f"{obj.name}: {message}")
                done += 1
            progress.object_done()
    finally:
        progress.end()
    return {"FINISHED"} if done else {"CANCELLED"}


def run_on_active(operator, context, work, refusals, steps=1000):
    """Run ``work(obj, window_manager) -> message`` on the active object inside a progress bar
    of ``steps``. A refusal (one of ``refusals``) is reported as an error naming the object and
    cancels; otherwise the message is reported and the operator finishes."""
    obj = context.active_object
    wm = context.window_manager
    wm.progress_begin(0, steps)
    try:
        message = work(obj, wm)
    except refusals as error:
        operator.report({"ERROR"}, f"{obj.name}: {error}")
        return {"CANCELLED"}
    finally:
        wm.progress_end()
    operator.report({"INFO"}, f"{obj.name}: {message}")
    return {"FINISHED"}
