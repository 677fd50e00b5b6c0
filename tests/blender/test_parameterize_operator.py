import bpy
import numpy as np
import pytest

from addon.blender import mesh_bridge
from addon.operators.parameterize import SPHERE_ATTRIBUTE, SPHERE_KEY
from addon.ui.properties import stored_report
from headless import scene as harness_scene
from tests import shapes
from tests.blender.helpers import fingerprint, mesh_object


def test_writes_sphere_attribute_shape_key_and_report(scene):
    V, F = shapes.icosphere(2)
    obj = mesh_object(V * [2.0, 1.0, 1.0], F)
    assert bpy.ops.octawave.parameterize() == {"FINISHED"}
    S = mesh_bridge.read_point_vectors(obj.data, SPHERE_ATTRIBUTE)
    assert S.shape == V.shape and np.allclose(np.linalg.norm(S, axis=1), 1.0, atol=1e-6)
    keys = obj.data.shape_keys.key_blocks
    assert [k.name for k in keys] == ["Basis", SPHERE_KEY] and keys[SPHERE_KEY].value == 0.0
    report = stored_report(obj, "parameterization")
    assert report["flips"] == 0 and report["method"] == "trsp"


def test_rerun_replaces_only_its_own_layers(scene):
    obj = mesh_object(*shapes.icosphere(1))
    obj.shape_key_add(name="Basis")
    obj.shape_key_add(name="Artist Smile")
    bpy.ops.octawave.parameterize()
    bpy.ops.octawave.parameterize(method="conformal")
    names = [k.name for k in obj.data.shape_keys.key_blocks]
    assert names == ["Basis", "Artist Smile", SPHERE_KEY]
    assert stored_report(obj, "parameterization")["method"] == "conformal"


def test_refused_mesh_leaves_the_scene_unchanged(scene):
    mesh_object(*shapes.torus())
    before = fingerprint()
    with pytest.raises(RuntimeError, match="genus 1"):
        bpy.ops.octawave.parameterize()
    assert fingerprint() == before


def test_open_mesh_with_close_holes_keeps_its_vertex_count(scene, data):
    (obj,) = harness_scene.load_meshes(data("meshes", "bad_input", "cube_no_bottom.obj"))
    bpy.ops.octawave.parameterize(close_holes=True)
    S = mesh_bridge.read_point_vectors(obj.data, SPHERE_ATTRIBUTE)
    assert S.shape == (25, 3)


def test_shared_mesh_through_the_operator(scene, data):
    (obj,) = harness_scene.load_meshes(data("meshes", "bunny.obj"))
    bpy.ops.octawave.parameterize(add_shape_key=False)
    assert obj.data.shape_keys is None
    report = stored_report(obj, "parameterization")
    assert report["flips"] == 0 and report["within_4x"] > 0.99
