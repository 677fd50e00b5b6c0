"""``octawave.compress_sequence`` and sequence import in real bpy, on real and generated motion."""

import math
import os
import shutil

import bpy
import numpy as np
import pytest

from addon.blender import mesh_bridge
from addon.core.sequence_codec import ERROR_BOUND, decode_sequence
from addon.ui.properties import stored_report
from headless.commands.sequence import load_folder
from tests import shapes
from tests.blender.helpers import fingerprint, mesh_object

LAYERS = 6


@pytest.fixture
def cow(scene, data, tmp_path):
    """The first frames of the elastic cow as a mesh with one shape key per later frame."""
    folder = tmp_path / "frames"
    folder.mkdir()
    for k in range(1, LAYERS + 1):
        shutil.copy(data("sequences", "elastic-cow", f"{k}.obj"), folder / f"{k}.obj")
    obj, count = load_folder(str(folder))
    assert count == LAYERS
    assert bpy.ops.octawave.parameterize(add_shape_key=False) == {"FINISHED"}
    return obj


def key_layers(obj):
    return np.stack([mesh_bridge.shape_key_positions(b) for b in obj.data.shape_keys.key_blocks])


def evaluated_positions(obj, frame):
    bpy.context.scene.frame_set(frame)
    return mesh_bridge.mesh_arrays(obj, bpy.context.evaluated_depsgraph_get())[0]


def test_shape_keys_become_a_stream_and_keyed_frames_on_a_copy(cow, tmp_path):
    source = key_layers(cow)
    before = fingerprint()
    path = str(tmp_path / "cow.owv")
    assert bpy.ops.octawave.compress_sequence(filepath=path, target_psnr=60.0) == {"FINISHED"}
    report = stored_report(cow, "sequence")
    assert report["bytes"] == os.path.getsize(path) and report["layers_count"] == LAYERS
    assert report["psnr"] >= 60.0
    copy = bpy.data.objects[report["object"]]
    assert copy is not cow and [b.name for b in copy.data.shape_keys.key_blocks[1:]] == [
        f"OW Frame {k}" for k in range(LAYERS)]
    with open(path, "rb") as handle:
        decoded = decode_sequence(handle.read()).frames
    start = bpy.context.scene.frame_start
    step = report["step"]
    for k in range(LAYERS):  # frame start + k shows layer k, within the dead zone of the source
        shown = evaluated_positions(copy, start + k)
        np.testing.assert_allclose(shown, decoded[k], atol=1e-5)
        assert np.abs(shown - source[k]).max() <= ERROR_BOUND * step + 1e-5
    mesh = copy.data
    bpy.data.objects.remove(copy)
    bpy.data.meshes.remove(mesh)
    assert fingerprint() == before  # the source object is untouched


def test_bpvf_target_and_intra_mode(cow):
    assert bpy.ops.octawave.compress_sequence(target="BPVF", target_bpvf=20.0, mode="intra") == {"FINISHED"}
    report = stored_report(cow, "sequence")
    assert report["bpvf"] <= 20.0 and all(layer["intra"] for layer in report["layers"])


def test_writing_on_the_object_replaces_its_frame_keys_only(cow):
    for _ in range(2):  # intra: the keys are the point here, and its search is the shortest
        bpy.ops.octawave.compress_sequence(to_copy=False, target_psnr=50.0, mode="intra")
    names = [b.name for b in cow.data.shape_keys.key_blocks]
    assert names[:LAYERS] == ["Basis"] + [f"Frame {k}" for k in range(1, LAYERS)]
    assert names[LAYERS:] == [f"OW Frame {k}" for k in range(LAYERS)]


def test_an_animated_modifier_is_sampled_frame_by_frame(scene):
    V, F = shapes.icosphere(3)
    obj = mesh_object(V * np.array([1.0, 1.0, 2.0]), F, "Twister")
    bpy.ops.octawave.parameterize(add_shape_key=False)
    twist = obj.modifiers.new("Twist", "SIMPLE_DEFORM")
    twist.deform_method = "TWIST"
    for frame, angle in ((1, 0.0), (5, math.pi / 3)):
        twist.angle = angle
        twist.keyframe_insert("angle", frame=frame)
    expected = [evaluated_positions(obj, f) for f in range(1, 6)]
    assert bpy.ops.octawave.compress_sequence(source="ANIMATION", frame_first=1, frame_last=5,
                                              target_psnr=65.0) == {"FINISHED"}
    report = stored_report(obj, "sequence")
    copy = bpy.data.objects[report["object"]]
    assert len(copy.modifiers) == 0 and report["layers_count"] == 5
    for k, frame in enumerate(range(1, 6)):
        assert np.abs(evaluated_positions(copy, frame) - expected[k]).max() <= ERROR_BOUND * report["step"] + 1e-5


def test_changing_connectivity_is_refused_and_nothing_changes(scene):
    V, F = shapes.icosphere(2)
    obj = mesh_object(V, F, "Growing")
    bpy.ops.octawave.parameterize(add_shape_key=False)
    subdivide = obj.modifiers.new("Subdivide", "SUBSURF")
    for frame, levels in ((1, 0), (3, 1)):
        subdivide.levels = levels
        subdivide.keyframe_insert("levels", frame=frame)
    before = fingerprint()
    with pytest.raises(RuntimeError, match="connectivity changes"):
        bpy.ops.octawave.compress_sequence(source="ANIMATION", frame_first=1, frame_last=3)
    assert fingerprint() == before and bpy.context.scene.frame_current == 1


@pytest.mark.parametrize("settings, message", [
    (dict(), "no shape keys"),
    (dict(filepath="/tmp/out.obj"), "must be saved as .owv"),
    (dict(source="ANIMATION", to_copy=False), "write the keys to a copy"),
])
def test_bad_requests_are_refused_with_a_reason(scene, settings, message):
    V, F = shapes.icosphere(2)
    mesh_object(V, F)
    bpy.ops.octawave.parameterize(add_shape_key=False)
    before = fingerprint()
    with pytest.raises(RuntimeError, match=message):
        bpy.ops.octawave.compress_sequence(**settings)
    assert fingerprint() == before


def test_poll_asks_for_a_sphere_map(scene):
    V, F = shapes.icosphere(2)
    mesh_object(V, F)
    assert not bpy.ops.octawave.compress_sequence.poll()


def test_import_recreates_the_keyed_object(cow, tmp_path):
    path = str(tmp_path / "cow.owv")
    bpy.ops.octawave.compress_sequence(filepath=path, target_psnr=55.0, handle_percent=1.0)
    with open(path, "rb") as handle:
        decoded = decode_sequence(handle.read())
    assert bpy.ops.octawave.import_owv(filepath=path) == {"FINISHED"}
    imported = bpy.context.active_object
    assert imported.name == "cow" and len(imported.data.shape_keys.key_blocks) == LAYERS + 1
    scene = bpy.context.scene
    assert (scene.frame_start, scene.frame_end) == (decoded.header.frame_start,
                                                    decoded.header.frame_start + LAYERS - 1)
    for k in range(LAYERS):
        np.testing.assert_allclose(evaluated_positions(imported, scene.frame_start + k), decoded.frames[k], atol=1e-5)


def test_play_sequence_sets_the_timeline_to_the_layers(cow):
    assert not bpy.ops.octawave.play_sequence.poll()
    bpy.ops.octawave.compress_sequence(target_psnr=50.0, mode="intra")
    scene = bpy.context.scene
    scene.frame_start, scene.frame_end = 100, 300
    assert bpy.ops.octawave.play_sequence.poll()  # the source finds the copy it wrote
    assert bpy.ops.octawave.play_sequence() == {"FINISHED"}
    assert (scene.frame_start, scene.frame_end) == (1, LAYERS)


def test_rewriting_frame_keys_keeps_the_artists_key_animation(cow):
    own = cow.data.shape_keys.key_blocks["Frame 1"]
    own.value = 0.5
    own.keyframe_insert("value", frame=40)
    for _ in range(2):
        assert bpy.ops.octawave.compress_sequence(to_copy=False, target_psnr=45.0, mode="intra") == {"FINISHED"}
    from addon.operators.sequence import _fcurves

    paths = [f.data_path for f in _fcurves(cow.data.shape_keys.animation_data.action)]
    assert paths.count('key_blocks["Frame 1"].value') == 1
    assert sorted(p for p in paths if "OW Frame" in p) == sorted(f'key_blocks["OW Frame {k}"].value' for k in range(LAYERS))


def test_cactus_poses_are_handle_predicted_unless_turned_off(scene, data, tmp_path):
    """The cactus poses bend and turn (a variational edit of pose 0): handle prediction makes
    the stream smaller, and a handle share of 0 % turns it off."""
    folder = tmp_path / "frames"
    folder.mkdir()
    for k in (0, 4, 8, 12):
        shutil.copy(data("sequences", "cactus", f"cactus{k}.ply"), folder / f"cactus{k}.ply")
    obj, _ = load_folder(str(folder))
    assert bpy.ops.octawave.parameterize(add_shape_key=False) == {"FINISHED"}
    sizes = {}
    for percent in (1.0, 0.0):
        path = str(tmp_path / f"cactus-{percent:g}.owv")
        assert bpy.ops.octawave.compress_sequence(filepath=path, target_psnr=55.0, handle_percent=percent) == {"FINISHED"}
        report = stored_report(obj, "sequence")
        assert report["psnr"] >= 55.0
        sizes[percent] = report["bytes"] - report["mesh_bytes"]
        predicted = [layer["handle_predicted"] for layer in report["layers"]]
        assert any(predicted) == (percent > 0) and (report["handle_bytes"] > 0) == (percent > 0)
        with open(path, "rb") as handle:
            assert decode_sequence(handle.read()).frames.shape == (4, len(obj.data.vertices), 3)
    assert sizes[1.0] < 0.8 * sizes[0.0]
