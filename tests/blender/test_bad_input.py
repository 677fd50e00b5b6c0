"""Bad meshes and bad states: every operator names the problem and leaves the scene as it was."""

import bpy
import numpy as np
import pytest

from headless import scene as harness_scene
from tests import shapes
from tests.blender.helpers import fingerprint, mesh_object


def pinched():
    V1, F1 = shapes.tetrahedron()
    V2, F2 = shapes.tetrahedron()
    return np.vstack([V1, V2[1:] + 5]), np.vstack([F1, np.where(F2 == 0, 0, F2 + 3)])


def with_nan():
    V, F = shapes.octahedron()
    V = V.copy()
    V[1] = [np.nan, 0, np.inf]
    return V, F


GENERATED = {
    "open": (lambda: shapes.remove_faces(*shapes.icosphere(1), [0]), "boundary loop"),
    "genus 1": (shapes.torus, "genus 1"),
    "genus 2": (lambda: shapes.holed_slab(2), "genus 2"),
    "genus 3": (lambda: shapes.holed_slab(3), "genus 3"),
    "non-manifold edge": (lambda: (np.vstack([shapes.octahedron()[0], [[0.5, 0.5, 2.0]]]),
                                   np.vstack([shapes.octahedron()[1], [[0, 2, 6]]])), "non-manifold edge"),
    "non-manifold vertex": (pinched, "non-manifold vertex"),
    "two components": (lambda: shapes.disjoint_union(shapes.tetrahedron(), shapes.octahedron()), "2 separate components"),
    "duplicate face": (lambda: (shapes.octahedron()[0], np.vstack([shapes.octahedron()[1], shapes.octahedron()[1][:1]])),
                       "duplicate face"),
    "zero-area face": (lambda: (np.vstack([shapes.octahedron()[0][:4], [[0.5, 0.5, 0.0]], shapes.octahedron()[0][5:]]),
                                shapes.octahedron()[1]), "zero-area face"),
    "NaN and Inf": (with_nan, "NaN or infinite"),
    "three vertices": (lambda: (np.eye(3), np.array([[0, 1, 2], [0, 2, 1]])), "only 3 vertices"),
}


@pytest.mark.parametrize("case", sorted(GENERATED))
def test_parameterize_refuses_generated_bad_meshes(scene, case):
    make, reason = GENERATED[case]
    mesh_object(*make())
    before = fingerprint()
    with pytest.raises(RuntimeError, match=reason):
        bpy.ops.octawave.parameterize()
    assert fingerprint() == before


@pytest.mark.parametrize("name, reason", [("torus.obj", "genus 1"), ("3holes.off", "genus 3"),
                                          ("cow.obj", "non-manifold vertex"), ("beetle.obj", "non-manifold edge"),
                                          ("cube_no_bottom.obj", "boundary loop")])
def test_parameterize_refuses_shared_bad_meshes(scene, data, name, reason):
    harness_scene.load_meshes(data("meshes", "bad_input", name))
    before = fingerprint()
    with pytest.raises(RuntimeError, match=reason):
        bpy.ops.octawave.parameterize()
    assert fingerprint() == before


EVERY_OPERATOR = ["validate", "parameterize", "bake_geometry_image", "compress", "deform", "compress_sequence"]


@pytest.mark.parametrize("operator", EVERY_OPERATOR)
def test_no_selection_and_non_mesh_objects_say_why(scene, operator):
    with pytest.raises(RuntimeError, match="Select at least one mesh"):
        getattr(bpy.ops.octawave, operator)()
    bpy.ops.object.empty_add()
    before = fingerprint()
    with pytest.raises(RuntimeError, match="Select at least one mesh"):
        getattr(bpy.ops.octawave, operator)()
    assert fingerprint() == before


@pytest.mark.parametrize("operator", EVERY_OPERATOR)
def test_edit_mode_says_why(scene, operator):
    mesh_object(*shapes.icosphere(1))
    bpy.ops.object.mode_set(mode="EDIT")
    try:
        with pytest.raises(RuntimeError, match="Object Mode"):
            getattr(bpy.ops.octawave, operator)()
    finally:
        bpy.ops.object.mode_set(mode="OBJECT")


def made_bad_after_parameterizing(make):
    """A bad mesh that still carries a sphere map, handles and shape keys (edited after the
    pipeline ran), so every later operator gets past its poll and must refuse it itself."""
    from addon.blender import mesh_bridge

    V, F = make()
    obj = mesh_object(V, F)
    finite = np.nan_to_num(V, nan=0.0, posinf=0.0, neginf=0.0)
    S = finite - finite.mean(axis=0)
    S /= np.maximum(np.linalg.norm(S, axis=1, keepdims=True), 1e-9)
    mesh_bridge.write_point_vectors(obj.data, "octawave_sphere", S)
    mesh_bridge.set_vertex_group(obj, "OW Handles", [0, 1])
    mesh_bridge.write_shape_key(obj, "Basis", finite)
    mesh_bridge.write_shape_key(obj, "Moved", finite + 0.1)
    return obj


@pytest.mark.parametrize("case", ["genus 2", "non-manifold vertex", "NaN and Inf", "two components"])
@pytest.mark.parametrize("operator, settings", [("bake_geometry_image", {}), ("compress", {}),
                                                ("deform", {"target_name": "Moved"}), ("compress_sequence", {})])
def test_later_operators_refuse_a_mesh_made_bad_after_parameterizing(scene, case, operator, settings):
    make, reason = GENERATED[case]
    made_bad_after_parameterizing(make)
    before = fingerprint(reports=True)
    with pytest.raises(RuntimeError, match=reason):
        getattr(bpy.ops.octawave, operator)(**settings)
    assert fingerprint(reports=True) == before


def test_modifiers_are_left_alone_and_the_base_mesh_is_used(scene):
    bpy.ops.mesh.primitive_cube_add()
    obj = bpy.context.active_object
    obj.modifiers.new("Subdivision", "SUBSURF").levels = 2
    assert bpy.ops.octawave.parameterize() == {"FINISHED"}
    assert len(obj.data.attributes["octawave_sphere"].data) == 8 and len(obj.modifiers) == 1


def test_million_face_mesh_is_refused_quickly_with_its_genus(scene):
    V, F = shapes.torus(rings=1000, sides=500)
    assert len(F) == 1_000_000
    mesh_object(V, F)
    with pytest.raises(RuntimeError, match="genus 1"):
        bpy.ops.octawave.parameterize()
