"""``parameterize MESH --out SPHERE.obj``: the sphere map of a mesh, as an OBJ anyone can check."""

import os

from addon.core.mesh_files import write_obj

from .. import cli, scene
from ..errors import Refused


def add_parser(sub):
    parser = sub.add_parser("parameterize", help="map a mesh bijectively onto the unit sphere",
                            description="Run octawave.parameterize on MESH and write the unit-sphere positions "
                                        "in the input's vertex order, with the input's faces, to --out.")
    parser.add_argument("mesh", metavar="MESH")
    parser.add_argument("--out", "-o", required=True, metavar="SPHERE.obj", help="output OBJ of sphere positions")
    parser.add_argument("--method", choices=("trsp", "conformal"), default="trsp",
                        help="trust-region map (default) or the Tutte/stereographic baseline")
    parser.add_argument("--iterations", type=int, default=100,
                        help="most trust-region iterations; it stops earlier once converged (default 100)")
    cli.add_mesh_options(parser)
    return parser


def run(args):
    from addon.blender import mesh_bridge
    from addon.operators.parameterize import SPHERE_ATTRIBUTE
    from addon.ui.properties import stored_report

    if not args.out.lower().endswith(".obj"):
        raise Refused(f"--out must name an .obj file, not {args.out}")
    if args.iterations < 1:
        raise Refused(f"--iterations must be at least 1, not {args.iterations}")
    objects = scene.load_meshes(args.mesh)
    if len(objects) != 1:
        raise Refused(f"{os.path.basename(args.mesh)} holds {len(objects)} meshes; parameterize takes one")
    (obj,) = objects
    scene.run_operator("parameterize", method=args.method, iterations=args.iterations,
                       close_holes=args.close_holes, add_shape_key=False)
    S = mesh_bridge.read_point_vectors(obj.data, SPHERE_ATTRIBUTE)
    _, F = mesh_bridge.mesh_arrays(obj)
    os.makedirs(os.path.dirname(os.path.abspath(args.out)), exist_ok=True)
    write_obj(args.out, S, F, header=f"OctaWave sphere map ({args.method}) of {os.path.basename(args.mesh)}")
    report = stored_report(obj, "parameterization")
    print(f"{args.mesh}: {report['flips']} flips, {100 * report['within_4x']:.2f}% of triangles within 4x area, "
          f"angle distortion {report['angle_distortion_mean_deg']:.2f} deg (max {report['angle_distortion_max_deg']:.1f}), "
          f"{report['seconds']:.2f} s -> {args.out}")
    return {"command": "parameterize", "mesh": args.mesh, "out": args.out, "parameterization": report}
