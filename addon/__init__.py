"""OctaWave: multi-layer wavelet compression of deforming meshes.

The Blender parts are imported by :func:`register`, not here, so that ``addon.core`` (the
codec, the parameterization, the metrics) imports without bpy: in a plain Python with numpy,
scipy, PyWavelets and threadpoolctl, and in the harness's commands that need no Blender.
"""


def _modules():
    from . import operators, preferences, ui

    return (ui.properties, operators, preferences, ui)


def register():
    for module in _modules():
        module.register()


def unregister():
    for module in reversed(_modules()):
        module.unregister()
