import importlib

import pytest

bpy = pytest.importorskip("bpy")


@pytest.fixture(scope="session")
def addon_registered(tmp_path_factory):
    """Register OctaWave from this source tree, unless an installed extension already is
    (inside a Blender binary the tests then exercise the installed copy). Either way its
    sphere-map cache goes to a folder of this test session."""
    if hasattr(bpy.types, "OCTAWAVE_OT_validate"):
        registered_preferences().cache_directory = str(tmp_path_factory.mktemp("sphere-cache"))
        yield
        return
    import addon

    addon.register()
    preferences = registered_preferences()
    preferences.cache_directory = str(tmp_path_factory.mktemp("sphere-cache"))
    yield
    addon.unregister()
    preferences.cache_directory = ""


def registered_package():
    """The package of the registered OctaWave: ``addon`` or ``bl_ext.<repo>.octawave``."""
    return bpy.types.OCTAWAVE_OT_validate.__module__.rsplit(".operators", 1)[0]


def registered_preferences():
    """The preferences the registered operators read (the add-on's, or its defaults)."""
    return importlib.import_module(registered_package() + ".preferences").get(bpy.context)


@pytest.fixture
def scene(addon_registered):
    """A fresh empty file around each test, so tests cannot leak state into each other."""
    bpy.ops.wm.read_homefile(use_empty=True)
    yield bpy.context.scene
    bpy.ops.wm.read_homefile(use_empty=True)
