"""Panels, menus and property groups."""

from . import panel, properties  # noqa: F401  (properties is registered first by the package)


def register():
    panel.register()


def unregister():
    panel.unregister()
