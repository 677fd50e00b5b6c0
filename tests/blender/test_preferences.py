"""The Preferences panel, its defaults for new scenes, the sphere-map cache it configures, and a
description on every property OctaWave registers."""

import importlib
import os
import tempfile

import bpy
import numpy as np
import pytest

from addon.blender import mesh_bridge
from addon.ui.properties import stored_report
from tests import shapes
from tests.blender.conftest import registered_package, registered_preferences
from tests.blender.helpers import mesh_object
from tests.blender.test_panel import _Layout


def preferences_module():
    return importlib.import_module(registered_package() + ".preferences")


@pytest.fixture
def cache(scene, tmp_path):
    """A fresh cache folder for one test (the session's is restored afterwards)."""
    prefs = registered_preferences()
    before = prefs.cache_directory, prefs.use_cache
    prefs.cache_directory, prefs.use_cache = str(tmp_path), True
    yield tmp_path
    prefs.cache_directory, prefs.use_cache = before


def sphere_of(obj):
    return mesh_bridge.read_point_vectors(obj.data, "octawave_sphere")


def test_the_same_surface_is_read_from_the_cache(cache):
    V, F = shapes.icosphere(3)
    first = mesh_object(V * [1.0, 0.6, 1.4], F, "First")
    assert bpy.ops.octawave.parameterize(add_shape_key=False) == {"FINISHED"}
    assert "cached" not in stored_report(first, "parameterization")
    assert len(list(cache.glob("sphere-*.npz"))) == 1
    second = mesh_object(V * [1.0, 0.6, 1.4], F, "Second")
    assert bpy.ops.octawave.parameterize(add_shape_key=False) == {"FINISHED"}
    report = stored_report(second, "parameterization")
    assert report["cached"] and report["flips"] == 0
    np.testing.assert_array_equal(sphere_of(first), sphere_of(second))
    assert bpy.ops.octawave.parameterize(add_shape_key=False, iterations=7) == {"FINISHED"}  # other settings
    assert "cached" not in stored_report(second, "parameterization")
    assert len(list(cache.glob("sphere-*.npz"))) == 2


def test_a_damaged_cache_entry_is_ignored_and_replaced(cache):
    V, F = shapes.icosphere(2)
    obj = mesh_object(V, F)
    assert bpy.ops.octawave.parameterize(add_shape_key=False) == {"FINISHED"}
    good = sphere_of(obj)
    (entry,) = cache.glob("sphere-*.npz")
    entry.write_bytes(b"PK\x03\x04 not really a zip")
    assert bpy.ops.octawave.parameterize(add_shape_key=False) == {"FINISHED"}
    assert "cached" not in stored_report(obj, "parameterization")
    np.testing.assert_allclose(sphere_of(obj), good, atol=1e-12)
    assert entry.stat().st_size > 100  # stored again


def test_without_the_cache_nothing_is_written_and_clear_empties_it(cache):
    prefs = registered_preferences()
    prefs.use_cache = False
    mesh_object(*shapes.icosphere(2))
    assert bpy.ops.octawave.parameterize(add_shape_key=False) == {"FINISHED"}
    assert list(cache.iterdir()) == []
    prefs.use_cache = True
    assert bpy.ops.octawave.parameterize(add_shape_key=False) == {"FINISHED"}
    assert len(list(cache.iterdir())) == 1
    assert bpy.ops.octawave.clear_cache() == {"FINISHED"}
    assert list(cache.iterdir()) == []


def test_an_unwritable_cache_does_not_fail_the_parameterization(cache):
    blocker = cache / "file"
    blocker.write_text("a file where the folder should be")
    registered_preferences().cache_directory = str(blocker / "cache")
    obj = mesh_object(*shapes.icosphere(2))
    assert bpy.ops.octawave.parameterize(add_shape_key=False) == {"FINISHED"}
    assert "cache_error" in stored_report(obj, "parameterization")


def test_cache_folder_falls_back_when_blender_has_no_extension_folder(scene):
    module = preferences_module()
    prefs = type("P", (), {"cache_directory": ""})()
    folder = module.cache_directory(prefs)
    if registered_package() == "addon":  # registered from source: not an extension
        assert folder == os.path.join(tempfile.gettempdir(), "octawave-cache")
    else:
        assert folder.endswith("cache") and registered_package().split(".")[-1] in folder


def test_new_scenes_take_the_preferred_defaults_once(scene):
    assert scene.octawave.initialized  # the file loaded with the preferences' defaults
    module = preferences_module()
    prefs = type("P", (), {"image_size": "513", "wavelet": "bior2.2"})()
    new = bpy.data.scenes.new("New")
    settings = new.octawave
    assert not settings.initialized
    module.apply_defaults(new, prefs)
    assert (settings.image_size, settings.compress_wavelet, settings.initialized) == ("513", "bior2.2", True)
    settings.image_size = "129"
    module.apply_defaults(new, prefs)  # the scene's own choice stays
    assert settings.image_size == "129"


def test_preferences_draw(scene):
    module = preferences_module()
    log = []
    prefs = type("P", (), {"image_size": "257", "wavelet": "bior4.4", "use_cache": True,
                           "cache_directory": str(tempfile.gettempdir())})()
    module.draw_preferences(_Layout(log), prefs)
    assert [args[1] for name, args, kw in log if name == "prop"] == ["image_size", "wavelet", "use_cache",
                                                                      "cache_directory"]
    assert any(name == "operator" and args[0] == "octawave.clear_cache" for name, args, kw in log)


def octawave_classes():
    package = registered_package()
    bases = (bpy.types.Operator, bpy.types.PropertyGroup, bpy.types.AddonPreferences)
    return [cls for base in bases for cls in base.__subclasses__() if cls.__module__.startswith(package + ".")
            and getattr(cls, "is_registered", False)]


def test_every_property_has_a_description(scene):
    classes = octawave_classes()
    assert {"OCTAWAVE_OT_parameterize", "OCTAWAVE_PG_settings", "OCTAWAVE_OT_compress_sequence",
            "OCTAWAVE_AP_preferences", "OCTAWAVE_OT_deform"} <= {c.__name__ for c in classes}
    declared = [(cls.__name__, name, prop.keywords) for cls in classes for klass in cls.__mro__
                for name, prop in vars(klass).get("__annotations__", {}).items() if hasattr(prop, "keywords")]
    assert len(declared) > 60
    missing = [f"{cls}.{name}" for cls, name, keywords in declared
               if "HIDDEN" not in keywords.get("options", ()) and not keywords.get("description", "").strip()]
    assert missing == []


def test_long_operators_offer_presets_and_undo(scene):
    classes = {cls.bl_idname: cls for cls in octawave_classes() if hasattr(cls, "bl_idname")}
    for name in ("parameterize", "bake_geometry_image", "compress", "deform", "compress_sequence"):
        assert {"REGISTER", "UNDO", "PRESET"} <= classes[f"octawave.{name}"].bl_options, name
