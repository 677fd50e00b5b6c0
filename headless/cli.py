"""Argument parsing and exit codes shared by every harness command."""

import argparse
import json
import os
import sys

from .errors import Refused

EXIT_OK, EXIT_ERROR, EXIT_REFUSED = 0, 1, 2


def _commands():
    from .commands import bake, batch, compress, decode, deform, demo, export, figures, info, parameterize, sequence

    return (info, parameterize, bake, compress, decode, deform, sequence, export, batch, demo, figures)


def build_parser():
    parser = argparse.ArgumentParser(
        prog="python -m headless",
        description="Run the OctaWave operators without a user interface.",
    )
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)
    for module in _commands():
        command = module.add_parser(sub)
        command.set_defaults(run=module.run, blender=getattr(module, "NEEDS_BLENDER", True))
    return parser


def add_mesh_options(parser):
    """Options every command that takes a mesh accepts."""
    parser.add_argument("--close-holes", action="store_true",
                        help="accept meshes whose only defect is boundary loops by closing them temporarily")
    add_report_option(parser)


def add_report_option(parser):
    parser.add_argument("--report", metavar="PATH", help="write a JSON report of the run to PATH")


def write_report(path, report):
    """Write ``report`` as JSON, atomically (a failed write leaves no half file)."""
    from addon.core.atomic_file import write_atomically

    if not path:
        return
    os.makedirs(os.path.dirname(os.path.abspath(path)), exist_ok=True)
    write_atomically(path, (json.dumps(report, indent=2, sort_keys=True) + "\n").encode())


def main(argv=None):
    parser = build_parser()
    args = parser.parse_args(sys.argv[1:] if argv is None else argv)
    from . import scene
    from addon.core.threads import thread_count

    try:
        thread_count()
    except ValueError as bad_setting:
        print(f"octawave {args.command}: refused: {bad_setting}", file=sys.stderr)
        return EXIT_REFUSED
    if args.blender:
        try:
            scene.ensure_addon()
        except ImportError as error:  # a Python without bpy, or without what the add-on needs
            print(f"octawave {args.command}: refused: this command needs Blender ({error}): run it in the .venv "
                  "that `make demo` sets up, or in Blender (blender -b --python headless/run.py -- …)", file=sys.stderr)
            return EXIT_REFUSED
    try:
        report = args.run(args)
    except Refused as refused:
        print(f"octawave {args.command}: refused: {refused}", file=sys.stderr)
        report = dict(refused.report, command=args.command, refused=str(refused))
        write_report(getattr(args, "report", None), report)
        return EXIT_REFUSED
    write_report(getattr(args, "report", None), report)
    return EXIT_OK
