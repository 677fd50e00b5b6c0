"""Operators (``bpy.ops.octawave.*``); each is thin and calls ``core`` through the bridge."""

from . import bake, compress, parameterize, sequence, validate

_modules = (validate, parameterize, bake, compress, sequence)


def register():
    for module in _modules:
        module.register()


def unregister():
    for module in reversed(_modules):
        module.unregister()
