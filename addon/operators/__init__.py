"""Operators (``bpy.ops.octawave.*``); each is thin and calls ``core`` through the bridge."""

from . import bake, compress, parameterize, validate

_modules = (validate, parameterize, bake, compress)


def register():
    for module in _modules:
        module.register()


def unregister():
    for module in reversed(_modules):
        module.unregister()
