import bpy
import numpy as np

from addon.blender import mesh_bridge
from tests import shapes
from tests.blender.helpers import mesh_object


def test_arrays_round_trip_through_a_mesh(scene):
    V, F = shapes.icosphere(2)
    obj = mesh_object(V, F)
    V2, F2 = mesh_bridge.mesh_arrays(obj)
    assert np.allclose(V2, V, atol=1e-6)
    assert np.array_equal(F2, F)


def test_quads_are_triangulated_keeping_vertex_order(scene):
    bpy.ops.mesh.primitive_cube_add()
    obj = bpy.context.active_object
    V, F = mesh_bridge.mesh_arrays(obj)
    assert V.shape == (8, 3) and F.shape == (12, 3)
    co = np.array([v.co[:] for v in obj.data.vertices])
    assert np.allclose(V, co)


def test_evaluated_mesh_sees_modifiers(scene):
    bpy.ops.mesh.primitive_cube_add()
    obj = bpy.context.active_object
    obj.modifiers.new("sub", "SUBSURF").levels = 1
    V_base, _ = mesh_bridge.mesh_arrays(obj)
    V_eval, _ = mesh_bridge.mesh_arrays(obj, bpy.context.evaluated_depsgraph_get())
    assert len(V_base) == 8 and len(V_eval) == 26


def test_shape_key_and_attribute_writers(scene):
    V, F = shapes.octahedron()
    obj = mesh_object(V, F)
    key = mesh_bridge.write_shape_key(obj, "OW Test", 2 * V)
    assert key.value == 0.0
    assert [k.name for k in obj.data.shape_keys.key_blocks] == ["Basis", "OW Test"]
    assert np.allclose(mesh_bridge.shape_key_positions(key), 2 * V)
    mesh_bridge.write_point_vectors(obj.data, "octawave_sphere", V / 2)
    assert np.allclose(mesh_bridge.read_point_vectors(obj.data, "octawave_sphere"), V / 2)
    assert mesh_bridge.read_point_vectors(obj.data, "missing") is None
