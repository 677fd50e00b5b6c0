"""How to start the harness again in a new process, in whichever Blender this one runs in."""

import os
import sys

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def in_blender_binary():
    """True inside a Blender executable, False in the bpy module (or a Python without bpy).

    A Blender executable has bpy loaded before any script runs, so a process without it
    loaded is no Blender executable, and this does not load it (about a second)."""
    bpy = sys.modules.get("bpy")
    if bpy is None:
        return False
    binary = bpy.app.binary_path
    return bool(binary) and os.path.basename(binary).lower().startswith("blender")


def python_command(script):
    """argv that runs the Python file ``script`` in a fresh process with this one's packages:
    this Python, or the Blender binary in background mode when this process is one (whose
    ``sys.executable`` is a bare Python without them)."""
    if in_blender_binary():
        import bpy

        return [bpy.app.binary_path, "-b", "--factory-startup", "--python-exit-code", "1", "--python", script, "--"]
    return [sys.executable, script]


def harness_command():
    """argv prefix that runs ``headless`` in a fresh process: the bpy module's Python, or the
    Blender binary in background mode when this process is a Blender binary."""
    if in_blender_binary():
        return python_command(os.path.join(REPO, "headless", "run.py"))
    return [sys.executable, "-m", "headless"]
