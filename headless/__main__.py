import os
import sys

from .cli import main
from .launch import in_blender_binary

code = main()
if not in_blender_binary():
    # The bpy module (4.2 at least) segfaults while finalizing after some of Blender's own
    # add-ons ran (the glTF exporter), after the work is done and every file is closed:
    # leave without finalizing so the exit code is the command's.
    sys.stdout.flush()
    sys.stderr.flush()
    os._exit(code)
sys.exit(code)
