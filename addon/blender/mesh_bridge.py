"""Mesh data ↔ numpy arrays, always through ``foreach_get``/``foreach_set``."""

import numpy as np


def vertex_positions(mesh):
    """Local vertex coordinates of a mesh datablock, ``(n, 3) float64``."""
    co = np.empty(len(mesh.vertices) * 3, dtype=np.float32)
    mesh.vertices.foreach_get("co", co)
    return co.reshape(-1, 3).astype(np.float64)


def triangles(mesh):
    """Blender's loop triangles of a mesh, ``(m, 3) int64``, in the mesh's vertex indices."""
    mesh.calc_loop_triangles()
    tris = np.empty(len(mesh.loop_triangles) * 3, dtype=np.int32)
    mesh.loop_triangles.foreach_get("vertices", tris)
    return tris.reshape(-1, 3).astype(np.int64)


def mesh_arrays(obj, depsgraph=None):
    """Vertices and triangles of a mesh object in its local coordinates.

    Parameters
    ----------
    obj : bpy.types.Object
        A mesh object.
    depsgraph : bpy.types.Depsgraph or None
        When given, the evaluated mesh (modifiers, shape keys applied); otherwise the base
        mesh datablock.

    Returns
    -------
    V : (n, 3) float64
    F : (m, 3) int64
    """
    if depsgraph is None:
        return vertex_positions(obj.data), triangles(obj.data)
    evaluated = obj.evaluated_get(depsgraph)
    mesh = evaluated.to_mesh()
    try:
        return vertex_positions(mesh), triangles(mesh)
    finally:
        evaluated.to_mesh_clear()


def shape_key_positions(key_block):
    """Coordinates stored in a shape key, ``(n, 3) float64``."""
    co = np.empty(len(key_block.points) * 3, dtype=np.float32)
    key_block.points.foreach_get("co", co)
    return co.reshape(-1, 3).astype(np.float64)


def write_shape_key(obj, name, positions):
    """Create or replace the shape key ``name`` with ``positions`` ``(n, 3)``; value 0.

    Adds a ``Basis`` first when the object has no shape keys. Returns the key block.
    """
    if obj.data.shape_keys is None:
        obj.shape_key_add(name="Basis", from_mix=False)
    block = obj.data.shape_keys.key_blocks.get(name)
    if block is None:
        block = obj.shape_key_add(name=name, from_mix=False)
    block.points.foreach_set("co", np.asarray(positions, dtype=np.float32).ravel())
    block.value = 0.0  # keys created in Blender 5.0 start at 1.0
    obj.data.update()
    return block


def remove_shape_keys(obj, prefix):
    """Remove the object's shape keys whose names start with ``prefix`` (the others stay)."""
    keys = obj.data.shape_keys
    if keys is not None:
        for block in [b for b in keys.key_blocks if b.name.startswith(prefix)]:
            obj.shape_key_remove(block)


def write_point_vectors(mesh, name, vectors):
    """Create or replace the point attribute ``name`` (FLOAT_VECTOR) with ``(n, 3)`` values."""
    existing = mesh.attributes.get(name)
    if existing is not None:
        mesh.attributes.remove(existing)
    attribute = mesh.attributes.new(name=name, type="FLOAT_VECTOR", domain="POINT")
    attribute.data.foreach_set("vector", np.asarray(vectors, dtype=np.float32).ravel())
    mesh.update()
    return attribute


def read_point_vectors(mesh, name):
    """The point attribute ``name`` as ``(n, 3) float64``, or None when the mesh has none."""
    attribute = mesh.attributes.get(name)
    if attribute is None or attribute.domain != "POINT" or attribute.data_type != "FLOAT_VECTOR":
        return None
    values = np.empty(len(mesh.vertices) * 3, dtype=np.float32)
    attribute.data.foreach_get("vector", values)
    return values.reshape(-1, 3).astype(np.float64)


def new_mesh_object(context, name, V, F):
    """Link a new mesh object built from ``V`` (n, 3) and triangles ``F`` (m, 3)."""
    import bpy

    V = np.asarray(V, dtype=np.float32)
    F = np.asarray(F, dtype=np.int32)
    mesh = bpy.data.meshes.new(name)
    mesh.vertices.add(len(V))
    mesh.vertices.foreach_set("co", V.ravel())
    mesh.loops.add(F.size)
    mesh.loops.foreach_set("vertex_index", F.ravel())
    mesh.polygons.add(len(F))
    mesh.polygons.foreach_set("loop_start", np.arange(0, F.size, 3, dtype=np.int32))
    mesh.update()
    obj = bpy.data.objects.new(name, mesh)
    context.collection.objects.link(obj)
    return obj


def write_float_image(name, size, rgba, is_data=True):
    """Create or replace the float image ``name`` (``size × size``) from ``rgba`` (size², 4).

    Row 0 of ``rgba`` is the bottom row, as in Blender's pixel buffer. The image is Non-Color,
    packed into the .blend and kept with a fake user, so it survives save and reload.
    """
    import bpy

    image = bpy.data.images.get(name)
    if image is not None and (tuple(image.size) != (size, size) or not image.is_float):
        bpy.data.images.remove(image)
        image = None
    if image is None:
        image = bpy.data.images.new(name, width=size, height=size, alpha=True, float_buffer=True, is_data=is_data)
    image.colorspace_settings.name = "Non-Color"
    image.pixels.foreach_set(np.asarray(rgba, dtype=np.float32).ravel())
    image.pack()
    image.use_fake_user = True
    return image


def read_image_pixels(image):
    """Pixels of an image as ``(height·width, 4) float32``, bottom row first."""
    values = np.empty(image.size[0] * image.size[1] * 4, dtype=np.float32)
    image.pixels.foreach_get(values)
    return values.reshape(-1, 4)


def vertex_group_members(obj, name, by_weight=False):
    """Indices of the vertices in ``obj``'s vertex group ``name`` with a weight above 0, in index
    order (or by increasing weight, ties in index order), or None when there is no such group."""
    group = obj.vertex_groups.get(name)
    if group is None:
        return None
    index = group.index
    members = [(g.weight, v.index) for v in obj.data.vertices for g in v.groups if g.group == index and g.weight > 0]
    members.sort(key=lambda m: (m[0], m[1]) if by_weight else m[1])
    return np.array([i for _, i in members], dtype=np.int64)


def set_vertex_group(obj, name, indices, ordered=False):
    """Create or replace the vertex group ``name`` with ``indices`` at weight 1, or with weights
    increasing along ``indices`` (``ordered``) so the order can be read back."""
    group = obj.vertex_groups.get(name)
    if group is not None:
        obj.vertex_groups.remove(group)
    group = obj.vertex_groups.new(name=name)
    if ordered:
        for rank, i in enumerate(indices, start=1):
            group.add([int(i)], rank / len(indices), "REPLACE")
    else:
        group.add([int(i) for i in indices], 1.0, "REPLACE")
    return group
