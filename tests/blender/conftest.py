import pytest

bpy = pytest.importorskip("bpy")


@pytest.fixture(scope="session")
def addon_registered():
    """Register OctaWave from this source tree, unless an installed extension already is
    (inside a Blender binary the tests then exercise the installed copy)."""
    if hasattr(bpy.types, "OCTAWAVE_OT_validate"):
        yield
        return
    import addon

    addon.register()
    yield
    addon.unregister()


@pytest.fixture
def scene(addon_registered):
    """A fresh empty file around each test, so tests cannot leak state into each other."""
    bpy.ops.wm.read_homefile(use_empty=True)
    yield bpy.context.scene
    bpy.ops.wm.read_homefile(use_empty=True)
