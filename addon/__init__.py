"""OctaWave: multi-layer wavelet compression of deforming meshes."""

from . import operators, preferences, ui

_modules = (ui.properties, operators, preferences, ui)


def register():
    for module in _modules:
        module.register()


def unregister():
    for module in reversed(_modules):
        module.unregister()
