"""Edit ▸ Preferences ▸ Add-ons ▸ OctaWave: defaults for new scenes and the sphere-map cache."""

import os
import tempfile
from types import SimpleNamespace

import bpy
from bpy.props import BoolProperty, EnumProperty, StringProperty

from .choices import WAVELETS
from .operators.bake import IMAGE_SIZES

PACKAGE = __package__  # "bl_ext.<repository>.octawave" when installed as an extension
DEFAULTS = SimpleNamespace(image_size="257", wavelet="bior4.4", use_cache=True, cache_directory="")


class OCTAWAVE_AP_preferences(bpy.types.AddonPreferences):
    bl_idname = PACKAGE

    image_size: EnumProperty(
        name="Default Image Size", items=IMAGE_SIZES, default=DEFAULTS.image_size,
        description="Geometry-image size that new scenes start with (each scene keeps its own in the panel)")
    wavelet: EnumProperty(
        name="Default Wavelet", items=WAVELETS, default=DEFAULTS.wavelet,
        description="Wavelet that new scenes compress with (each scene keeps its own in the panel)")
    use_cache: BoolProperty(
        name="Cache Sphere Maps", default=DEFAULTS.use_cache,
        description="Keep every sphere map on disk and reuse it when the same surface is parameterized again "
                    "with the same settings (a copy of a mesh, a re-run after undo)")
    cache_directory: StringProperty(
        name="Cache Folder", subtype="DIR_PATH", default=DEFAULTS.cache_directory,
        description="Where cached sphere maps go (empty: the extension's own user folder, or the system's "
                    "temporary folder when Blender has none for it)")

    def draw(self, context):
        draw_preferences(self.layout, self)


def draw_preferences(layout, preferences):
    """The preferences' layout (a plain function so tests can draw it into any panel)."""
    from .core.sphere_cache import SphereCache

    layout.use_property_split = True
    layout.prop(preferences, "image_size")
    layout.prop(preferences, "wavelet")
    layout.prop(preferences, "use_cache")
    column = layout.column()
    column.enabled = preferences.use_cache
    column.prop(preferences, "cache_directory")
    folder = cache_directory(preferences)
    cache = SphereCache(folder)
    column.label(text=f"{folder}: {len(cache.entries())} maps, {cache.size() / 2 ** 20:.1f} MiB", icon="FILE_FOLDER")
    column.operator("octawave.clear_cache", icon="TRASH")


def get(context):
    """The add-on's preferences, or the defaults when it was registered without the add-on
    system (the ``bpy`` module in scripts and tests)."""
    addon = context.preferences.addons.get(PACKAGE)
    return addon.preferences if addon is not None else DEFAULTS


def cache_directory(preferences):
    """The folder for cached sphere maps, following the preference and its fallbacks."""
    if preferences.cache_directory:
        return bpy.path.abspath(preferences.cache_directory)
    try:
        return bpy.utils.extension_path_user(PACKAGE, path="cache", create=True)
    except (AttributeError, ValueError, OSError):  # before 4.2, or not running as an extension
        return os.path.join(tempfile.gettempdir(), "octawave-cache")


class OCTAWAVE_OT_clear_cache(bpy.types.Operator):
    """Delete every cached sphere map (meshes are parameterized from scratch again)"""

    bl_idname = "octawave.clear_cache"
    bl_label = "Clear Sphere-Map Cache"
    bl_options = {"REGISTER"}

    def execute(self, context):
        from .core.sphere_cache import SphereCache

        folder = cache_directory(get(context))
        self.report({"INFO"}, f"removed {SphereCache(folder).clear()} cached sphere maps from {folder}")
        return {"FINISHED"}


def apply_defaults(scene, preferences):
    """Give a scene that never had OctaWave settings the preferred defaults."""
    settings = scene.octawave
    if not settings.initialized:
        settings.image_size = preferences.image_size
        settings.compress_wavelet = preferences.wavelet
        settings.initialized = True


@bpy.app.handlers.persistent
def _on_load(_):
    preferences = get(bpy.context)
    for scene in bpy.data.scenes:
        apply_defaults(scene, preferences)


classes = (OCTAWAVE_AP_preferences, OCTAWAVE_OT_clear_cache)
_register, _unregister = bpy.utils.register_classes_factory(classes)


def register():
    _register()
    bpy.app.handlers.load_post.append(_on_load)
    bpy.app.timers.register(lambda: _on_load(None), first_interval=0.1)  # the scenes open now


def unregister():
    bpy.app.handlers.load_post.remove(_on_load)
    _unregister()
