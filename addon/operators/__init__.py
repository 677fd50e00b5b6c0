"""Operators (``bpy.ops.octawave.*``); each is thin and calls ``core`` through the bridge."""

from . import bake, compress, deform, parameterize, sequence, validate

_modules = (validate, parameterize, bake, compress, deform, sequence)


def register():
    for module in _modules:
        module.register()


def unregister():
    for module in reversed(_modules):
        module.unregister()
