"""``info MESH``: the validation report of a mesh file."""

from .. import cli, scene
from ..errors import Refused

FIELDS = (
    ("vertices", "vertices"), ("faces", "triangles"), ("edges", "edges"),
    ("components", "components"), ("boundary_loops", "boundary loops"),
    ("boundary_edges", "boundary edges"), ("non_manifold_edges", "non-manifold edges"),
    ("non_manifold_vertices", "non-manifold vertices"), ("unreferenced_vertices", "loose vertices"),
    ("inconsistent_edges", "inconsistently oriented edges"), ("zero_area_faces", "zero-area faces"),
    ("duplicate_faces", "duplicate faces"), ("non_finite_vertices", "non-finite vertices"),
    ("euler_characteristic", "Euler characteristic"), ("genus", "genus"),
)


def add_parser(sub):
    parser = sub.add_parser("info", help="validate a mesh and print its topology report",
                            description="Validate MESH (.obj .ply .stl .off .blend) and print its counts; "
                                        "exit 2 when OctaWave would refuse it.")
    parser.add_argument("mesh", metavar="MESH")
    cli.add_mesh_options(parser)
    return parser


def validate_loaded(objects, close_holes):
    """Run ``octawave.validate`` on the loaded objects; returns one report per object."""
    from addon.ui.properties import validation_report

    scene.run_operator("validate", close_holes=close_holes)
    return [dict(object=obj.name, **validation_report(obj)) for obj in objects]


def run(args):
    objects = scene.load_meshes(args.mesh)
    reports = validate_loaded(objects, args.close_holes)
    for report in reports:
        print(f"{args.mesh} [{report['object']}]: {report['verdict']}")
        for key, label in FIELDS:
            print(f"  {label:<30} {report[key]}")
    report = {"command": "info", "mesh": args.mesh, "objects": reports}
    refused = [r for r in reports if r["verdict"] == "refused"]
    if refused:
        raise Refused(f"{refused[0]['object']}: {refused[0]['reason']}", report)
    return report
