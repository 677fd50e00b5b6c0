"""How to start the harness again in a new process, in whichever Blender this one runs in."""

import os
import sys

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def in_blender_binary():
    """True inside a Blender executable, False in the bpy module."""
    import bpy

    binary = bpy.app.binary_path
    return bool(binary) and os.path.basename(binary).lower().startswith("blender")


def harness_command():
    """argv prefix that runs ``headless`` in a fresh process: the bpy module's Python, or the
    Blender binary in background mode when this process is a Blender binary."""
    import bpy

    if in_blender_binary():
        return [bpy.app.binary_path, "-b", "--factory-startup", "--python-exit-code", "1",
                "--python", os.path.join(REPO, "headless", "run.py"), "--"]
    return [sys.executable, "-m", "headless"]
