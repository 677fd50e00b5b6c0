"""Operators (``bpy.ops.octawave.*``); each is thin and calls ``core`` through the bridge."""

from . import parameterize, validate

_modules = (validate, parameterize)


def register():
    for module in _modules:
        module.register()


def unregister():
    for module in reversed(_modules):
        module.unregister()
