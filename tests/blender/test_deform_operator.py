"""``octawave.deform`` in real bpy: handle targets from a shape key, an object or hook empties."""

import bpy
import numpy as np
import pytest

from addon.blender import mesh_bridge
from addon.ui.properties import stored_report
from tests import shapes
from tests.blender.helpers import fingerprint, mesh_object


@pytest.fixture
def capsule(scene):
    V, F = shapes.icosphere(3)
    obj = mesh_object(V * np.array([0.5, 0.5, 2.0]), F, "Capsule")
    top = np.flatnonzero(obj_positions(obj)[:, 2] > 1.6)
    bottom = np.flatnonzero(obj_positions(obj)[:, 2] < -1.6)
    mesh_bridge.set_vertex_group(obj, "OW Handles", np.concatenate([top, bottom]))
    return obj, top, bottom


def obj_positions(obj):
    return mesh_bridge.vertex_positions(obj.data)


def bent(obj, top):
    V = obj_positions(obj)
    moved = V.copy()
    moved[top] += [0.8, 0.0, -0.3]
    return moved


def test_shape_key_target_gives_keyed_layers_and_a_report(capsule):
    obj, top, bottom = capsule
    rest = obj_positions(obj)
    mesh_bridge.write_shape_key(obj, "Bent", bent(obj, top))
    assert bpy.ops.octawave.deform(target_kind="SHAPE_KEY", target_name="Bent", layers=4, roi_radius=1.0) == {"FINISHED"}
    names = [b.name for b in obj.data.shape_keys.key_blocks]
    assert names == ["Basis", "Bent"] + [f"OW Deform {k}" for k in range(1, 5)]
    keys = obj.data.shape_keys.key_blocks
    for k in range(1, 5):
        X = mesh_bridge.shape_key_positions(keys[f"OW Deform {k}"])
        np.testing.assert_allclose(X[top], rest[top] + k / 4 * np.array([0.8, 0.0, -0.3]), atol=1e-5)
        np.testing.assert_allclose(X[bottom], rest[bottom], atol=1e-5)
    middle = np.flatnonzero(np.abs(rest[:, 2]) < 0.2)
    assert (mesh_bridge.shape_key_positions(keys["OW Deform 4"])[middle, 0] - rest[middle, 0]).mean() > 0.1
    report = stored_report(obj, "deformation")
    assert report["handles"] == len(top) + len(bottom) and len(report["layers"]) == 4
    assert sum(report["network"]["units_per_family"].values()) == report["network"]["units"]


def test_object_target_and_a_rerun_replaces_the_layers(capsule):
    obj, top, _ = capsule
    other = mesh_object(bent(obj, top), mesh_bridge.mesh_arrays(obj)[1], "Target")
    other.location = (5.0, 0.0, 0.0)  # its vertices are brought into the deformed object's space
    bpy.context.view_layer.update()
    bpy.context.view_layer.objects.active = obj
    obj.select_set(True)
    assert bpy.ops.octawave.deform(target_kind="OBJECT", target_name="Target", layers=3) == {"FINISHED"}
    assert bpy.ops.octawave.deform(target_kind="OBJECT", target_name="Target", layers=2) == {"FINISHED"}
    names = [b.name for b in obj.data.shape_keys.key_blocks]
    assert names == ["Basis", "OW Deform 1", "OW Deform 2"]
    X = mesh_bridge.shape_key_positions(obj.data.shape_keys.key_blocks["OW Deform 2"])
    np.testing.assert_allclose(X[top], bent(obj, top)[top] + [5.0, 0.0, 0.0], atol=1e-4)


def test_hook_empties_move_the_handles(capsule):
    obj, top, _ = capsule
    empty = bpy.data.objects.new("Hook", None)
    bpy.context.collection.objects.link(empty)
    hook = obj.modifiers.new("Hook", "HOOK")
    hook.object = empty
    hook.vertex_indices_set([int(i) for i in top])
    empty.location = (0.5, 0.0, 0.0)
    bpy.context.view_layer.update()
    assert bpy.ops.octawave.deform(target_kind="EVALUATED", layers=1) == {"FINISHED"}
    X = mesh_bridge.shape_key_positions(obj.data.shape_keys.key_blocks["OW Deform 1"])
    np.testing.assert_allclose(X[top], obj_positions(obj)[top] + [0.5, 0.0, 0.0], atol=1e-4)


@pytest.mark.parametrize("settings, message", [
    (dict(target_kind="SHAPE_KEY", target_name="Nope"), "no shape key 'Nope'"),
    (dict(target_kind="OBJECT", target_name="Nope"), "'Nope' is not another mesh object"),
])
def test_bad_targets_are_refused_and_nothing_changes(capsule, settings, message):
    before = fingerprint()
    with pytest.raises(RuntimeError, match=message):
        bpy.ops.octawave.deform(**settings)
    assert fingerprint() == before


def test_a_target_with_another_vertex_count_is_refused(capsule):
    V, F = shapes.icosphere(2)
    mesh_object(V, F, "Small")
    obj = capsule[0]
    bpy.context.view_layer.objects.active = obj
    obj.select_set(True)
    with pytest.raises(RuntimeError, match="same vertex count"):
        bpy.ops.octawave.deform(target_kind="OBJECT", target_name="Small")


def test_poll_and_an_empty_group(scene):
    V, F = shapes.icosphere(2)
    obj = mesh_object(V, F)
    assert not bpy.ops.octawave.deform.poll()
    obj.vertex_groups.new(name="OW Handles")
    before = fingerprint()
    with pytest.raises(RuntimeError, match="group is empty"):
        bpy.ops.octawave.deform(target_kind="EVALUATED")
    assert fingerprint() == before


def test_morph_mode_onto_a_remeshed_target(scene):
    from scipy.spatial import cKDTree

    from addon.core.geometry_image import bake_geometry_image
    from addon.core.remesh import remesh

    V, F = shapes.icosphere(3)
    source = mesh_object(V, F, "Source")
    bpy.ops.octawave.parameterize(add_shape_key=False)
    stretched = V * [1.0, 1.0, 1.5]
    RV, RF = remesh(bake_geometry_image(stretched, F, V, 33).positions, 33)
    target = mesh_object(RV, RF, "Target")
    bpy.ops.octawave.parameterize(add_shape_key=False)
    features = np.arange(0, len(V), 5)
    partners = cKDTree(RV).query(stretched[features])[1]
    order = np.random.default_rng(0).permutation(len(features))  # pairs follow the weights, not the indices
    mesh_bridge.set_vertex_group(source, "OW Features", features[order], ordered=True)
    mesh_bridge.set_vertex_group(target, "OW Features", partners[order], ordered=True)
    bpy.context.view_layer.objects.active = source
    source.select_set(True)
    assert bpy.ops.octawave.deform(mode="MORPH", target_name="Target", layers=2) == {"FINISHED"}
    X = mesh_bridge.shape_key_positions(source.data.shape_keys.key_blocks["OW Deform 2"])
    np.testing.assert_allclose(X[features], RV[partners], atol=1e-4)
    assert np.sqrt(np.mean(np.sum((X - stretched) ** 2, axis=1))) < 0.06
    assert stored_report(source, "deformation")["mode"] == "MORPH"


def test_morph_needs_parameterized_meshes(scene):
    V, F = shapes.icosphere(2)
    source = mesh_object(V, F, "Source")
    mesh_bridge.set_vertex_group(source, "OW Features", [0, 1, 2])
    target = mesh_object(V * 2, F, "Target")
    mesh_bridge.set_vertex_group(target, "OW Features", [0, 1, 2])
    bpy.context.view_layer.objects.active = source
    before = fingerprint()
    with pytest.raises(RuntimeError, match="parameterize 'Source' first"):
        bpy.ops.octawave.deform(mode="MORPH", target_name="Target")
    assert fingerprint() == before


def test_deformation_layers_are_stored_model_coded(capsule, tmp_path):
    obj, top, _ = capsule
    bpy.ops.octawave.parameterize(add_shape_key=False)
    mesh_bridge.write_shape_key(obj, "Bent", bent(obj, top))
    bpy.ops.octawave.deform(target_kind="SHAPE_KEY", target_name="Bent", layers=4, roi_radius=1.0)
    path = str(tmp_path / "deform.owv")
    assert bpy.ops.octawave.compress_sequence(source="DEFORM", filepath=path, target_psnr=65.0) == {"FINISHED"}
    report = stored_report(obj, "sequence")
    layers = report["layers"]
    assert [layer["model_coded"] for layer in layers] == [False, True, True, True, True]
    handles = len(stored_report(obj, "deformation")["model"]["handles"])
    assert layers[1]["bytes"] < 14 * handles + 64  # the handles and their f32 targets, once
    assert all(layer["bytes"] < 40 for layer in layers[2:])  # later layers only say "t" and "same as layer 1"
    assert all(layer["psnr"] > 60 for layer in layers[1:])  # regenerated vs the OW Deform key
    copy = bpy.data.objects[report["object"]]
    keys = obj.data.shape_keys.key_blocks
    for k in range(1, 5):
        np.testing.assert_allclose(mesh_bridge.shape_key_positions(copy.data.shape_keys.key_blocks[f"OW Frame {k}"]),
                                   mesh_bridge.shape_key_positions(keys[f"OW Deform {k}"]), atol=2 * report["step"])


def test_deformation_layers_too_costly_to_regenerate_are_stored_as_geometry(capsule, tmp_path, monkeypatch):
    import importlib

    from tests.blender.conftest import registered_package

    model_layers = importlib.import_module(registered_package() + ".core.model_layers")  # what the operator runs
    obj, top, _ = capsule
    bpy.ops.octawave.parameterize(add_shape_key=False)
    mesh_bridge.write_shape_key(obj, "Bent", bent(obj, top))
    bpy.ops.octawave.deform(target_kind="SHAPE_KEY", target_name="Bent", layers=2, roi_radius=1.0)
    monkeypatch.setattr(model_layers, "MAX_MODEL_WORK", len(obj.data.vertices))  # less than one layer's solves
    path = str(tmp_path / "deform.owv")
    assert bpy.ops.octawave.compress_sequence(source="DEFORM", filepath=path, target_psnr=65.0) == {"FINISHED"}
    report = stored_report(obj, "sequence")
    assert "vertex solves" in report["model_coding_skipped"]
    assert not any(layer["model_coded"] for layer in report["layers"]) and len(report["layers"]) == 3
