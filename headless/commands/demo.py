"""``demo``: the pipeline on the bundled demo asset, Spot the cow."""

import os

from .. import cli, scene
from . import info

REPO = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
DEMO_MESH = os.path.join(REPO, "assets", "spot_low_resolution.obj")


def add_parser(sub):
    parser = sub.add_parser("demo", help="run the pipeline on the bundled demo mesh (Spot the cow)",
                            description="Run every available pipeline step on Spot the cow and write the "
                                        "results to --out.")
    parser.add_argument("--out", default=os.path.join(REPO, "out", "demo"), help="output folder (default: out/demo)")
    cli.add_report_option(parser)
    return parser


def run(args):
    os.makedirs(args.out, exist_ok=True)
    objects = scene.load_meshes(DEMO_MESH)
    validation = info.validate_loaded(objects, close_holes=False)[0]
    print(f"Spot the cow: {validation['vertices']} vertices, {validation['faces']} triangles, "
          f"{validation['verdict']}")
    report = {"command": "demo", "mesh": DEMO_MESH, "validation": validation}
    cli.write_report(args.report or os.path.join(args.out, "report.json"), report)
    print(f"report: {os.path.join(args.out, 'report.json')}")
    return report
