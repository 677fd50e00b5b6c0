import bpy
import pytest

from addon.ui.properties import validation_report
from headless import scene as harness_scene
from tests import shapes
from tests.blender.helpers import fingerprint, mesh_object


def test_validate_accepts_and_stores_report(scene):
    obj = mesh_object(*shapes.icosphere(2))
    assert bpy.ops.octawave.validate() == {"FINISHED"}
    report = validation_report(obj)
    assert report["verdict"] == "accepted" and report["genus"] == 0


def test_validate_refuses_torus_and_changes_nothing_else(scene):
    obj = mesh_object(*shapes.torus())
    before = fingerprint()
    bpy.ops.octawave.validate()
    assert fingerprint() == before
    report = validation_report(obj)
    assert report["verdict"] == "refused" and "genus 1" in report["reason"]


def test_close_holes_is_opt_in(scene):
    obj = mesh_object(*shapes.remove_faces(*shapes.icosphere(1), [0]))
    bpy.ops.octawave.validate()
    assert validation_report(obj)["verdict"] == "refused"
    bpy.ops.octawave.validate(close_holes=True)
    assert validation_report(obj)["verdict"] == "accepted after closing holes"
    assert len(obj.data.vertices) == 42  # the temporary fan centre never reaches the mesh


def test_poll_says_why_without_a_mesh(scene):
    with pytest.raises(RuntimeError, match="Select at least one mesh"):
        bpy.ops.octawave.validate()


def test_poll_refuses_edit_mode(scene):
    mesh_object(*shapes.octahedron())
    bpy.ops.object.mode_set(mode="EDIT")
    try:
        with pytest.raises(RuntimeError, match="Object Mode"):
            bpy.ops.octawave.validate()
    finally:
        bpy.ops.object.mode_set(mode="OBJECT")


def test_bad_input_meshes_are_refused_and_scene_unchanged(scene, data):
    for name, defect in [("torus.obj", "genus 1"), ("3holes.off", "genus 3"), ("cow.obj", "non-manifold vertex"),
                         ("beetle.obj", "non-manifold edges"), ("cube_no_bottom.obj", "boundary loop")]:
        objects = harness_scene.load_meshes(data("meshes", "bad_input", name))
        before = fingerprint()
        bpy.ops.octawave.validate()
        assert fingerprint() == before
        assert defect in validation_report(objects[0])["reason"], name
