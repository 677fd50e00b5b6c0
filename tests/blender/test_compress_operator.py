import os

import bpy
import numpy as np
import pytest

from addon.ui.properties import stored_report
from tests import shapes
from tests.blender.helpers import fingerprint, mesh_object


def parameterized(scale=(2.0, 1.0, 0.5)):
    V, F = shapes.icosphere(3)
    obj = mesh_object(V * np.array(scale), F)
    bpy.ops.octawave.parameterize(add_shape_key=False)
    return obj


def test_compress_writes_lod_keys_stream_and_report(scene, tmp_path):
    obj = parameterized()
    path = str(tmp_path / "ellipsoid.owv")
    assert bpy.ops.octawave.compress(filepath=path, size="65", keep="5,20,100", measure_surface=False) == {"FINISHED"}
    names = [k.name for k in obj.data.shape_keys.key_blocks]
    assert names == ["Basis", "OW LOD 5%", "OW LOD 20%", "OW LOD 100%"]
    assert all(k.value == 0.0 for k in obj.data.shape_keys.key_blocks[1:])
    report = stored_report(obj, "compression")
    assert [layer["bytes"] for layer in report["layers"]] == sorted(layer["bytes"] for layer in report["layers"])
    assert report["layers"][-1]["bytes"] == os.path.getsize(path) == report["stream_bytes"]
    psnr = [layer["psnr"] for layer in report["layers"]]
    assert psnr == sorted(psnr) and psnr[-1] > 40


def test_rerun_replaces_its_lod_keys_and_keeps_the_artists(scene):
    obj = parameterized()
    obj.shape_key_add(name="Basis")
    obj.shape_key_add(name="Smile")
    bpy.ops.octawave.compress(size="65", keep="5,20", measure_surface=False)
    bpy.ops.octawave.compress(size="65", keep="10", measure_surface=False)
    assert [k.name for k in obj.data.shape_keys.key_blocks] == ["Basis", "Smile", "OW LOD 10%"]


def test_import_of_a_self_contained_stream_recreates_the_mesh(scene, tmp_path):
    obj = parameterized()
    path = str(tmp_path / "e.owv")
    bpy.ops.octawave.compress(filepath=path, size="65", keep="5,100", self_contained=True, measure_surface=False)
    V = np.array([v.co[:] for v in obj.data.vertices])
    assert bpy.ops.octawave.import_owv(filepath=path) == {"FINISHED"}
    imported = bpy.context.active_object
    assert imported.name == "e" and len(imported.data.vertices) == len(V)
    W = np.array([v.co[:] for v in imported.data.vertices])
    assert np.sqrt(np.mean(np.sum((W - V) ** 2, axis=1))) < 0.02
    assert [k.name for k in imported.data.shape_keys.key_blocks][1:] == ["OW LOD 5%", "OW LOD 100%"]


def test_import_refuses_a_corrupted_stream_and_changes_nothing(scene, tmp_path):
    parameterized()
    path = tmp_path / "e.owv"
    bpy.ops.octawave.compress(filepath=str(path), size="65", keep="5", measure_surface=False)
    data = bytearray(path.read_bytes())
    data[len(data) // 2] ^= 0xFF
    path.write_bytes(bytes(data))
    before = fingerprint()
    with pytest.raises(RuntimeError, match="CRC"):
        bpy.ops.octawave.import_owv(filepath=str(path))
    assert fingerprint() == before


@pytest.mark.parametrize("settings, message", [({"keep": "20,5"}, "increase"), ({"filepath": "x.zip"}, ".owv"),
                                               ({"target_psnr": 200.0}, "out of reach")])
def test_bad_settings_are_refused_without_changes(scene, settings, message):
    parameterized()
    before = fingerprint()
    with pytest.raises(RuntimeError, match=message):
        bpy.ops.octawave.compress(size="65", measure_surface=False, **settings)
    assert fingerprint() == before


def test_owv_files_have_a_drop_handler_and_menu_entries(scene):
    handler = bpy.types.OCTAWAVE_FH_owv
    assert handler.bl_import_operator == "octawave.import_owv" and handler.bl_file_extensions == ".owv"
    for menu, name in ((bpy.types.TOPBAR_MT_file_import, "menu_import"), (bpy.types.TOPBAR_MT_file_export, "menu_export")):
        entries = menu._dyn_ui_initialize()
        assert any(f.__name__ == name and f.__module__.endswith("operators.compress") for f in entries), name


def test_show_layer_scrubs_through_the_lod_keys(scene):
    from addon.blender import mesh_bridge

    obj = mesh_object(*shapes.icosphere(2))
    bpy.ops.octawave.parameterize(add_shape_key=False)
    assert bpy.ops.octawave.compress(size="65", keep="5,20", measure_surface=False) == {"FINISHED"}
    blocks = obj.data.shape_keys.key_blocks
    for shown, expected in ((2, "OW LOD 20%"), (1, "OW LOD 5%"), (0, None)):
        obj.octawave.shown_layer = shown
        assert [b.name for b in blocks[1:] if b.value == 1.0] == ([expected] if expected else [])
        evaluated = mesh_bridge.mesh_arrays(obj, bpy.context.evaluated_depsgraph_get())[0]
        goal = mesh_bridge.shape_key_positions(blocks[expected]) if expected else mesh_bridge.vertex_positions(obj.data)
        np.testing.assert_allclose(evaluated, goal, atol=1e-6)
