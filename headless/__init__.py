"""Headless harness: the OctaWave operators from the command line.

``python -m headless <command> …`` with the ``bpy`` module, or
``blender -b --factory-startup --python-exit-code 1 --python headless/run.py -- <command> …``
with a Blender binary. Both call the same ``bpy.ops.octawave.*`` operators as the panel.
"""
