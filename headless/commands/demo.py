"""``demo``: the pipeline on the bundled demo asset, Spot the cow."""

import os

from addon.blender import mesh_bridge
from addon.core.mesh_files import write_obj
from addon.operators.parameterize import SPHERE_ATTRIBUTE
from addon.ui.properties import stored_report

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
    obj = objects[0]
    scene.run_operator("parameterize")
    sphere = stored_report(obj, "parameterization")
    sphere_path = os.path.join(args.out, "spot_sphere.obj")
    write_obj(sphere_path, mesh_bridge.read_point_vectors(obj.data, SPHERE_ATTRIBUTE), mesh_bridge.mesh_arrays(obj)[1])
    print(f"sphere map: {sphere['flips']} flipped triangles, {100 * sphere['within_4x']:.1f}% of triangles within "
          f"4x area, angle distortion {sphere['angle_distortion_mean_deg']:.1f} deg, {sphere['seconds']:.2f} s "
          f"-> {sphere_path}")
    report = {"command": "demo", "mesh": DEMO_MESH, "validation": validation, "parameterization": sphere}
    cli.write_report(args.report or os.path.join(args.out, "report.json"), report)
    print(f"report: {os.path.join(args.out, 'report.json')}")
    return report
