"""Entry point inside a Blender binary: ``blender -b --python headless/run.py -- <command> …``."""

import os
import sys

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

from headless.cli import main  # noqa: E402

argv = sys.argv[sys.argv.index("--") + 1:] if "--" in sys.argv else []
code = main(argv)
if code:
    sys.exit(code)  # Blender turns this into its process exit code with --python-exit-code
