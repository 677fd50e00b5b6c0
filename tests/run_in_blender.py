"""Run the test suite inside a Blender binary: ``blender -b --python tests/run_in_blender.py -- [pytest args]``."""

import os
import sys

import bpy
import pytest

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, REPO)
os.chdir(REPO)
if hasattr(bpy.types, "OCTAWAVE_OT_validate"):
    print(f"{bpy.app.version_string}: OctaWave operators from {bpy.types.OCTAWAVE_OT_validate.__module__}", flush=True)
sys.exit(pytest.main(sys.argv[sys.argv.index("--") + 1:] if "--" in sys.argv else []))
