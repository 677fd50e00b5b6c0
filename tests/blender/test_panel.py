"""Draw the sidebar panel with a real UI layout where bpy allows it."""

import bpy
import pytest

from addon.ui import panel
from tests import shapes
from tests.blender.helpers import mesh_object


class _Layout:
    """Stands in for ``UILayout`` where background bpy has no region to draw into; records calls."""

    def __init__(self, log):
        self.log = log
        self.enabled = True

    def __getattr__(self, name):
        def call(*args, **kwargs):
            self.log.append((name, args, kwargs))
            return _Layout(self.log) if name in ("box", "row", "column") else _Operator()
        return call


class _Operator:
    pass


def test_panel_draw_runs_every_step_with_reports(scene):
    obj = mesh_object(*shapes.icosphere(1))
    bpy.ops.octawave.validate()
    bpy.ops.octawave.parameterize()
    bpy.ops.octawave.bake_geometry_image(size="65")
    bpy.ops.octawave.compress(size="65", keep="5,20", measure_surface=False)
    from addon.blender import mesh_bridge

    V = mesh_bridge.vertex_positions(obj.data)
    mesh_bridge.set_vertex_group(obj, "OW Handles", [0, 1, 2])
    mesh_bridge.write_shape_key(obj, "Moved", V + 0.1)
    bpy.ops.octawave.deform(target_kind="SHAPE_KEY", target_name="Moved", layers=2)
    bpy.ops.octawave.compress_sequence(target_psnr=40.0)
    log = []
    fake = type("P", (), {"layout": _Layout(log)})()
    panel.OCTAWAVE_PT_main.draw(fake, bpy.context)
    labels = [kw.get("text", "") for name, args, kw in log if name == "label"]
    assert "1. Validate" in labels and "2. Parameterize" in labels
    assert any("flipped triangles" in t for t in labels)
    operators = [args[0] for name, args, kw in log if name == "operator"]
    assert operators == ["octawave.validate", "octawave.parameterize", "octawave.bake_geometry_image",
                         "octawave.compress", "octawave.deform", "octawave.compress_sequence",
                         "octawave.play_sequence"]
    assert any(t.startswith("20%:") for t in labels)
    assert any("round trip" in t for t in labels)
    assert any(t.startswith("Network:") for t in labels) and any("2 layers, 3 handles" in t for t in labels)
    assert any("bpvf" in t for t in labels) and any("KG error" in t for t in labels)
    assert obj.name in bpy.data.objects


def test_presets_set_the_settings_they_name(scene):
    from addon.ui.properties import PRESET_VALUES

    settings = bpy.context.scene.octawave
    for preset, values in PRESET_VALUES.items():
        settings.preset = preset
        for name, value in values.items():
            assert getattr(settings, name) == value, (preset, name)


def test_buttons_whose_settings_would_fail_are_greyed_out_with_the_reason(scene):
    from addon.blender import mesh_bridge

    obj = mesh_object(*shapes.icosphere(1))
    bpy.ops.octawave.parameterize(add_shape_key=False)
    mesh_bridge.set_vertex_group(obj, "OW Handles", [0, 1, 2])

    def draw():
        log = []
        panel.OCTAWAVE_PT_main.draw(type("P", (), {"layout": _Layout(log)})(), bpy.context)
        return [kw.get("text", "") for name, args, kw in log if name == "label"]

    labels = draw()
    assert "Choose the shape key the handles go to" in labels
    assert "The object has no shape keys besides its basis to compress" in labels
    V = mesh_bridge.vertex_positions(obj.data)
    mesh_bridge.write_shape_key(obj, "Basis", V)
    mesh_bridge.write_shape_key(obj, "Moved", V + 0.1)
    settings = bpy.context.scene.octawave
    settings.deform_target_name = "Moved"
    labels = draw()
    assert "Choose the shape key the handles go to" not in labels
    assert not any("shape keys besides its basis" in t for t in labels)
    settings.sequence_source = "DEFORM"
    assert "The object has no OW Deform shape keys (run Deform first)" in draw()
    with pytest.raises(RuntimeError, match="no OW Deform shape keys"):  # what the button would have met
        bpy.ops.octawave.compress_sequence(source="DEFORM")


def test_parameterize_and_compress_buttons_say_why_they_would_refuse(scene):
    mesh_object(*shapes.torus())
    bpy.ops.octawave.validate()

    def labels():
        log = []
        panel.OCTAWAVE_PT_main.draw(type("P", (), {"layout": _Layout(log)})(), bpy.context)
        return [kw.get("text", "") for name, args, kw in log if name == "label"]

    assert any(t.startswith("Validation refused it: genus 1") for t in labels())
    settings = bpy.context.scene.octawave
    settings.compress_keep = "20,5"
    assert any(t.startswith("Kept percentages must increase") for t in labels())
    settings.compress_keep = "2,5"
    assert not any(t.startswith("Kept percentages") for t in labels())
