"""What every OctaWave operator shares: which objects it acts on and why it cannot run."""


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
