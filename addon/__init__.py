"""OctaWave: multi-layer wavelet compression of deforming meshes."""

from . import operators, ui

_modules = (ui.properties, operators, ui)


def register():
    for module in _modules:
        module.register()


def unregister():
    for module in reversed(_modules):
        module.unregister()
